"""Lenient PDDL front end: s-expressions with positions.

PDDL is an s-expression language; keeping the grammar at that level (lists and symbols,
``;`` comments anywhere) makes the front end accept everything Fast Downward's own lexer
accepts and leaves the meaning of keywords to the translator, which can then say *what* was
expected where. Everything is lowercased, as Fast Downward does, so ``DEFINE`` and ``:INIT``
read like ``define`` and ``:init``.

As in Fast Downward's lexer, ``?`` always starts a new symbol: ``(aircraft?a)`` (zenotravel)
reads as ``(aircraft ?a)``.

The language is defined by the lark LALR grammar ``_GRAMMAR`` below. Reading uses an
equivalent single-regex scanner instead: importing lark alone costs ~60 ms, more than reading,
grounding and solving a small task together, and ``unipred plan`` is timed against Fast
Downward end to end. ``parse_sexprs_lark`` runs the grammar itself; a property test checks
that both give the same lists, symbols and positions (and the same errors) on the benchmark
files and on mutated ones.
"""

from __future__ import annotations

import builtins
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, NoReturn

from .errors import PDDLError, quote


class Token(str):
    """A symbol with its 1-based position; the subset of ``lark.Token`` the translator uses."""

    type: str
    line: int
    column: int
    end_line: int
    end_column: int

    def __new__(cls, type_: str, value: str, line: int = 1, column: int = 1,
                end_line: int | None = None, end_column: int | None = None) -> Token:
        self = super().__new__(cls, value)
        self.type = type_
        self.line, self.column = line, column
        self.end_line = line if end_line is None else end_line
        self.end_column = column + len(value) if end_column is None else end_column
        return self

    def __reduce__(self) -> Any:
        return (Token, (self.type, str(self), self.line, self.column, self.end_line, self.end_column))


_GRAMMAR = r"""
start: (list | SYMBOL)*
list: LPAR (list | SYMBOL)* RPAR
LPAR: "("
RPAR: ")"
SYMBOL: /\??[^\s();?]+|\?/
COMMENT: /;[^\n]*/
WS: /\s+/
%ignore WS
%ignore COMMENT
"""


class SList(list["Token | SList"]):
    """A parenthesised list of ``Token`` and ``SList`` items, with the position of its ``(``."""

    __slots__ = ("column", "end_column", "end_line", "line")

    line: int
    column: int
    end_line: int
    end_column: int


Expr = Token | SList


def _cache_file() -> str | bool:
    """Where lark may keep its grammar analysis. The cache is a pickle, so it lives in the
    user's own cache directory, never in the shared temp dir (lark's default), where another
    user could plant one. No usable directory: no cache. lark checks a hash of grammar and
    options in the file and rebuilds a stale or broken one silently."""
    import lark

    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = os.path.join(base, "unipred_pddl")
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
    except OSError:
        return False
    if not os.access(folder, os.W_OK):
        return False
    return os.path.join(folder, f"sexpr-grammar-lark-{lark.__version__}.cache")


_LARK: Any = None


def _lark_parser() -> Any:
    global _LARK
    if _LARK is None:
        from lark import Lark, Transformer

        def tok(t: Any) -> Token:
            return Token(t.type, str(t), t.line, t.column, t.end_line, t.end_column)

        class _Build(Transformer):
            def list(self, children: builtins.list[Any]) -> SList:  # the grammar rule's name
                lpar, rpar = children[0], children[-1]
                out = SList(tok(c) if not isinstance(c, SList) else c for c in children[1:-1])
                out.line, out.column = lpar.line, lpar.column
                out.end_line, out.end_column = rpar.line, rpar.column
                return out

            def start(self, children: builtins.list[Any]) -> builtins.list[Expr]:
                return [tok(c) if not isinstance(c, SList) else c for c in children]

        _LARK = Lark(_GRAMMAR, parser="lalr", lexer="basic", transformer=_Build(),
                     propagate_positions=False, cache=_cache_file())
    return _LARK


_PAREN_OR_COMMENT = re.compile(r"[()]|;[^\n]*")
_OPEN_RUN, _CLOSE_RUN = re.compile(r"\(+"), re.compile(r"\)+")
_COMMENT = re.compile(r";[^\n]*")

# The error paths below are linear in the text, whatever it holds: they walk the parentheses in
# runs (a run of k equal parentheses is one step, so a megabyte of '(' is a few steps) found with
# ``str.find`` (memchr speed, so a megabyte-long word costs microseconds), and look at the text
# between two runs at most once.


def _paren_runs(text: str) -> Iterator[tuple[int, str, int]]:
    """(offset, ``(`` or ``)``, length) of every run of equal parentheses outside comments, in order.

    The next ``(``, ``)`` and ``;`` are remembered and searched again only once passed, so each
    character is scanned at most once per kind."""
    n = len(text)
    find = text.find
    next_open = next_close = next_comment = -1
    pos = 0
    while True:
        if next_open < pos:
            next_open = find("(", pos) % (n + 1)  # not found (-1) becomes n
        if next_close < pos:
            next_close = find(")", pos) % (n + 1)
        if next_comment < pos:
            next_comment = find(";", pos) % (n + 1)
        if next_comment < next_open and next_comment < next_close:
            pos = find("\n", next_comment) % (n + 1)
            if pos == n:
                return
            continue
        if next_open < next_close:
            at, ch, run = next_open, "(", _OPEN_RUN.match(text, next_open)
        elif next_close < n:
            at, ch, run = next_close, ")", _CLOSE_RUN.match(text, next_close)
        else:
            return
        pos = run.end() if run else at + 1  # the match cannot fail: text[at] == ch
        yield at, ch, pos - at


def _line_col(text: str, pos: int) -> tuple[int, int]:
    return text.count("\n", 0, pos) + 1, pos - (text.rfind("\n", 0, pos) + 1) + 1


def _unclosed_paren(text: str) -> tuple[int, int, int | None]:
    """Where a ``)`` is most likely missing (error path only): line, column of the ``(`` to
    blame and the line before which it should have been closed, if indentation tells.

    The ``(`` still open at the end of the file is often the outermost one, which says little;
    so we also look for the first ``(`` that starts a line no deeper indented than an open
    line-starting ancestor (``(:action b`` inside action ``a``), and blame the innermost list
    open at that point.

    Linear: each stack entry (a run of open ``(``) carries the deepest indentation of a
    line-starting list open up to it, so "is some open ancestor indented at least as deep" is
    one comparison; whether a ``(`` starts its line is decided from the text between it and the
    previous run of parentheses alone (the previous run, if on the same line, is not blank).
    """
    stack: list[list[int]] = []  # [offset of the run's first '(', how many still open, deepest indentation or -1]
    prev_end = 0  # where the previous run of parentheses ended
    for at, ch, length in _paren_runs(text):
        k = length
        if ch == "(":
            reach = stack[-1][2] if stack else -1
            newline = text.rfind("\n", prev_end, at)
            line_start = newline + 1 if newline >= 0 or prev_end == 0 else -1  # -1: after a run on this line
            if line_start >= 0 and not text[line_start:at].strip():
                indent = len(text[line_start:at].expandtabs(8))
                if stack and reach >= indent:
                    line, col = _line_col(text, stack[-1][0] + stack[-1][1] - 1)
                    return line, col, _line_col(text, at)[0]
                reach = max(reach, indent)
            stack.append([at, k, reach])
        else:
            while k and stack:
                top = stack[-1]
                if top[1] <= k:
                    k -= top[1]
                    stack.pop()
                else:
                    top[1] -= k
                    k = 0
        prev_end = at + length
    at = stack[-1][0] + stack[-1][1] - 1 if stack else len(text)
    line, col = _line_col(text, at)
    return line, col, None


def _premature_end(text: str) -> tuple[int, int] | None:
    """The ``)`` that closes the first top-level list when more lists follow it (error path)."""
    depth = 0
    close: int | None = None
    for at, ch, k in _paren_runs(text):
        if ch == "(":
            if depth == 0 and close is not None:
                return _line_col(text, close)
            depth += k
        else:
            if k > depth:
                return None
            depth -= k
            if depth == 0 and close is None:
                close = at + k - 1
    return None


def _first_unmatched_close(text: str) -> int | None:
    """Offset of the first ``)`` that closes nothing, if any (error path)."""
    depth = 0
    for at, ch, k in _paren_runs(text):
        if ch == "(":
            depth += k
        elif k > depth:
            return at + depth
        else:
            depth -= k
    return None


def _balanced_counts(text: str) -> bool:
    """Whether ``text`` has as many ``(`` as ``)`` outside comments (C-speed string methods only).
    When it has not, reading must fail, and the error is found without building any list."""
    code = _COMMENT.sub("", text) if ";" in text else text
    return code.count("(") == code.count(")")


_SCAN = re.compile(r"(\()|(\))|(;[^\n]*)|(\??[^\s();?]+|\?)|(\s+)")


def _prepare(text: str) -> str:
    return (" " + text[1:] if text.startswith("\ufeff") else text).lower()


def parse_sexprs(text: str, filename: str = "<string>") -> list[Expr]:
    """All top-level expressions of ``text``, lowercased. Raises ``PDDLError`` when the
    parentheses do not balance."""
    original = text
    text = _prepare(text)
    if not _balanced_counts(text):
        _unbalanced(original, text, filename)
    top: list[Expr] = []
    stack: list[SList] = []
    line, line_start = 1, 0
    for m in _SCAN.finditer(text):
        kind = m.lastindex
        if kind == 5:  # whitespace: keep line bookkeeping
            ws = m.group()
            n = ws.count("\n")
            if n:
                line += n
                line_start = m.start() + ws.rfind("\n") + 1
            continue
        if kind == 3:  # comment
            continue
        col = m.start() - line_start + 1
        if kind == 1:
            lst = SList()
            lst.line, lst.column = line, col
            stack.append(lst)
        elif kind == 2:
            if not stack:
                _unmatched_close(original, filename, line, col)
            lst = stack.pop()
            lst.end_line, lst.end_column = line, col
            (stack[-1] if stack else top).append(lst)
        else:
            word = m.group()
            (stack[-1] if stack else top).append(Token("SYMBOL", word, line, col, line, col + len(word)))
    if stack:
        _unclosed(original, filename)
    return top


def _unbalanced(original: str, prepared: str, filename: str) -> NoReturn:
    """The error ``parse_sexprs`` would raise at the end of its scan, found by the run walk: the
    first ``)`` that closes nothing, else the ``(`` left open."""
    at = _first_unmatched_close(prepared)
    if at is not None:
        _unmatched_close(original, filename, *_line_col(prepared, at))
    _unclosed(original, filename)


def _unmatched_close(text: str, filename: str, line: int, col: int) -> NoReturn:
    early = _premature_end(text)
    if early is not None:
        raise PDDLError("unbalanced parentheses: the first top-level list ends at this ')' but "
                        "more follows (is this ')' one too many?)", filename, *early) from None
    raise PDDLError("unbalanced parentheses: this ')' has no matching '('", filename, line, col) from None


def _unclosed(text: str, filename: str) -> NoReturn:
    line, col, before = _unclosed_paren(text)
    hint = f"a ')' is probably missing before line {before}" if before else "the file ends first"
    raise PDDLError(f"unbalanced parentheses: this '(' is never closed ({hint})",
                    filename, line, col, expected=(")",)) from None


def parse_sexprs_lark(text: str, filename: str = "<string>") -> list[Expr]:
    """The same as ``parse_sexprs``, by the lark grammar itself (the reference; slower start-up)."""
    from lark import UnexpectedInput
    from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedToken

    original = text
    try:
        return _lark_parser().parse(_prepare(text))
    except (UnexpectedEOF, UnexpectedToken) as e:
        tok = getattr(e, "token", None)
        if tok is not None and tok.type == "RPAR":
            _unmatched_close(original, filename, tok.line, tok.column)
        _unclosed(original, filename)
        raise AssertionError("unreachable") from None
    except UnexpectedCharacters as e:  # cannot happen with this grammar, kept for safety
        raise PDDLError(f"unexpected character {quote(e.char)}", filename, e.line, e.column) from None
    except UnexpectedInput as e:
        raise PDDLError("cannot read this input", filename, getattr(e, "line", 1) or 1,
                        getattr(e, "column", 1) or 1) from None


@dataclass(frozen=True)
class LenientScan:
    """What ``scan_lenient`` read, and what it repaired to read it."""

    exprs: list[Expr]
    stray_closes: tuple[tuple[int, int], ...]  # (line, column) of every ')' without a '(' (skipped)
    dropped: str  # the unfinished element cut off at the end of the text ('' when none)
    dropped_at: tuple[int, int] | None  # (line, column) where that element began
    closed_from: tuple[int, int]  # lists that end here or later were closed after the end of the text

    def closed_at_end(self, x: SList) -> bool:
        """Whether ``x`` was left open by the text (and closed by the repair)."""
        return (x.end_line, x.end_column) >= self.closed_from


def scan_lenient(text: str, filename: str = "<string>") -> LenientScan:
    """``parse_sexprs`` for text whose parentheses need not balance, such as PDDL in an LLM's
    answer: a ``)`` without ``(`` is skipped; at the end of a cut-off text, the lists opened after
    its last ``)`` (a half-written atom or action, which would otherwise read as a wrong one) are
    dropped and the lists still open are closed.

    One iterative pass over the parentheses finds the repairs; they blank characters out, cut the
    tail and append ``)`` on a line of their own, so every position is the one in ``text`` and
    ``parse_sexprs`` then reads the result without error.
    """
    stray: list[int] = []
    opened: list[int] = []  # offsets of the '(' still open
    last_close = -1
    for m in _PAREN_OR_COMMENT.finditer(text):
        c = m.group()
        if c == "(":
            opened.append(m.start())
        elif c == ")":
            last_close = m.start()
            if opened:
                opened.pop()
            else:
                stray.append(m.start())
    cut = len(text)
    unfinished = [i for i, at in enumerate(opened) if at > last_close] if last_close >= 0 else []
    if unfinished:
        cut = opened[unfinished[0]]
        del opened[unfinished[0]:]
    pieces: list[str] = []
    prev = 0
    for at in stray:
        pieces += [text[prev:at], " "]
        prev = at + 1
    pieces.append(text[prev:cut])
    kept = "".join(pieces)
    closed_from = (kept.count("\n") + 2, 1)
    exprs = parse_sexprs(kept + "\n" + ")" * len(opened) if opened else kept, filename)
    return LenientScan(exprs, tuple(_line_col(text, at) for at in stray), text[cut:],
                       _line_col(text, cut) if cut < len(text) else None, closed_from)
