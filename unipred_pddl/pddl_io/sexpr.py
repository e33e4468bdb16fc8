"""Lenient PDDL front end: a lark LALR grammar for s-expressions with positions.

PDDL is an s-expression language; keeping the grammar at that level (lists and symbols,
``;`` comments anywhere) makes the front end accept everything Fast Downward's own lexer
accepts and leaves the meaning of keywords to the translator, which can then say *what* was
expected where. Everything is lowercased, as Fast Downward does, so ``DEFINE`` and ``:INIT``
read like ``define`` and ``:init``.

As in Fast Downward's lexer, ``?`` always starts a new symbol: ``(aircraft?a)`` (zenotravel)
reads as ``(aircraft ?a)``.

Lists are built by an inline transformer (no parse tree), which keeps reading fast.
"""

from __future__ import annotations

import re

from lark import Lark, Token, Transformer, UnexpectedInput
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedToken

from .errors import PDDLError, quote

_GRAMMAR = r"""
start: _expr*
_expr: list | SYMBOL
list: LPAR _expr* RPAR
LPAR: "("
RPAR: ")"
SYMBOL: /\??[^\s();?]+|\?/
COMMENT: /;[^\n]*/
WS: /\s+/
%ignore WS
%ignore COMMENT
"""


class SList(list):  # type: ignore[type-arg]
    """A parenthesised list of ``Token`` and ``SList`` items, with the position of its ``(``."""

    __slots__ = ("column", "end_column", "end_line", "line")

    line: int
    column: int
    end_line: int
    end_column: int


Expr = Token | SList


class _Build(Transformer):  # type: ignore[type-arg]
    def list(self, children: list[Token | SList]) -> SList:
        lpar, rpar = children[0], children[-1]
        out = SList(children[1:-1])
        out.line, out.column = lpar.line, lpar.column
        out.end_line, out.end_column = rpar.line, rpar.column
        return out

    def start(self, children: list[Expr]) -> list[Expr]:
        return children


_PARSER = Lark(_GRAMMAR, parser="lalr", lexer="basic", transformer=_Build(), propagate_positions=False)

_PAREN_OR_COMMENT = re.compile(r"[()]|;[^\n]*")


def _unclosed_paren(text: str) -> tuple[int, int]:
    """Line and column of the innermost ``(`` that is never closed (error path only)."""
    stack: list[int] = []
    for m in _PAREN_OR_COMMENT.finditer(text):
        c = m.group()
        if c == "(":
            stack.append(m.start())
        elif c == ")" and stack:
            stack.pop()
    pos = stack[-1] if stack else len(text)
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


def parse_sexprs(text: str, filename: str = "<string>") -> list[Expr]:
    """All top-level expressions of ``text``, lowercased. Raises ``PDDLError`` when the
    parentheses do not balance."""
    if text.startswith("\ufeff"):
        text = " " + text[1:]
    try:
        return _PARSER.parse(text.lower())  # type: ignore[return-value]
    except (UnexpectedEOF, UnexpectedToken) as e:
        tok = getattr(e, "token", None)
        if tok is not None and tok.type == "RPAR":
            raise PDDLError(
                "unbalanced parentheses: this ')' has no matching '('", filename, tok.line, tok.column
            ) from None
        line, col = _unclosed_paren(text)
        raise PDDLError(
            "unbalanced parentheses: this '(' is never closed (the file ends first)",
            filename, line, col, expected=(")",),
        ) from None
    except UnexpectedCharacters as e:  # cannot happen with this grammar, kept for safety
        raise PDDLError(f"unexpected character {quote(e.char)}", filename, e.line, e.column) from None
    except UnexpectedInput as e:
        raise PDDLError("cannot read this input", filename, getattr(e, "line", 1) or 1,
                        getattr(e, "column", 1) or 1) from None
