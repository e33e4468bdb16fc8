"""What the domain and problem translators share: located errors and warnings, and readers for
the small forms (names, numbers, typed lists, ``:key value`` fields, the ``(define ...)`` header)."""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Sequence

from ..logic import (
    OBJECT_TYPE,
    Variable,
)
from .errors import PDDLError, alternatives, quote
from .sexpr import Expr, SList, Token

MAX_DEPTH = 200  # formula nesting; deeper input is rejected with a located error
NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


class PDDLWarning(UserWarning):
    """Input that Fast Downward accepts but that is not strictly valid PDDL (located, like
    ``PDDLError``; shown by ``warnings`` at the PDDL file and line)."""

    def __init__(self, message: str, file: str = "<string>", line: int = 1, column: int = 1) -> None:
        self.message, self.file, self.line, self.column = message, file, line, column
        super().__init__(message, file, line, column)

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}: warning: {self.message}"


def position(x: Expr | None, fallback: SList | None = None) -> tuple[int, int]:
    if x is None:
        if fallback is None:
            return 1, 1
        return fallback.end_line, fallback.end_column
    return (x.line or 1), (x.column or 1)


def show(x: Expr | None) -> str:
    if x is None:
        return "')'"
    if isinstance(x, SList):
        return "'('" if x else "'()'"
    return quote(x)


class Reader:
    """State shared by the domain and problem translators: file name and error helpers."""

    def __init__(self, filename: str) -> None:
        self.filename = filename
        self._warned: set[str] = set()

    # -- errors and warnings -------------------------------------------------------------
    def error(self, at: Expr | None, message: str, expected: tuple[str, ...] = (),
              within: SList | None = None) -> PDDLError:
        line, col = position(at, within)
        return PDDLError(message, self.filename, line, col, expected)

    def expected(self, at: Expr | None, expected: tuple[str, ...], within: SList | None = None,
                 what: str | None = None) -> PDDLError:
        got = "end of list ')'" if at is None else show(at)
        hint = ""
        if isinstance(at, Token) and at.startswith(":") and at not in expected and within is not None \
                and within and within[0] != at and not (isinstance(within[0], Token) and within[0] == ":action"):
            hint = f" (is a ')' missing before {quote(at)}?)"
        return self.error(at, f"expected {what or alternatives(expected)}, got {got}{hint}", expected, within)

    def warn(self, at: Expr | None, message: str) -> None:
        if message in self._warned:
            return
        self._warned.add(message)
        line, col = position(at)
        warnings.warn_explicit(PDDLWarning(message, self.filename, line, col), PDDLWarning, self.filename,
                               line, module="unipred_pddl.pddl_io")

    # -- small readers -------------------------------------------------------------------
    def slist(self, x: Expr | None, what: str, within: SList) -> SList:
        if not isinstance(x, SList):
            raise self.expected(x, (), within, what=what)
        return x

    def name(self, x: Expr | None, what: str, within: SList) -> str:
        if not isinstance(x, Token) or x.startswith(("?", ":")) or x == "-" or has_control(x):
            raise self.expected(x, (), within, what=what)
        return str(x)

    def keyword(self, x: Expr | None, options: tuple[str, ...], within: SList) -> str:
        if not isinstance(x, Token) or x not in options:
            raise self.expected(x, options, within)
        return str(x)

    def number(self, x: Expr | None, within: SList) -> int | float:
        if not isinstance(x, Token) or not NUMBER.fullmatch(x):
            raise self.expected(x, (), within, what="a number")
        try:
            return int(x)
        except ValueError:
            return float(x)

    def typed_list(self, items: Sequence[Expr], what: str, within: SList,
                   resolve_type: Callable[[Token], str],
                   check: Callable[[Expr, SList], str]) -> list[tuple[Expr, str, tuple[str, ...]]]:
        """``a b - t c - (either u v) d`` as (node, name, types); untyped names are objects."""
        out: list[tuple[Expr, str, tuple[str, ...]]] = []
        pending: list[tuple[Expr, str]] = []
        i = 0
        while i < len(items):
            it = items[i]
            if isinstance(it, Token) and it == "-":
                if not pending:
                    raise self.error(it, f"expected {what} before '-'")
                nxt = items[i + 1] if i + 1 < len(items) else None
                types = self.type_ref(nxt, within, resolve_type)
                out.extend((n, s, types) for n, s in pending)
                pending = []
                i += 2
                continue
            pending.append((it, check(it, within)))
            i += 1
        out.extend((n, s, (OBJECT_TYPE,)) for n, s in pending)
        return out

    def type_ref(self, x: Expr | None, within: SList,
                 resolve_type: Callable[[Token], str]) -> tuple[str, ...]:
        if isinstance(x, Token) and not x.startswith(("?", ":")) and x != "-" and not has_control(x):
            return (resolve_type(x),)
        if isinstance(x, SList) and x and x[0] == "either":
            if len(x) < 2:
                raise self.expected(None, (), x, what="a type name after 'either'")
            names: list[str] = []
            for t in x[1:]:
                if not isinstance(t, Token) or t.startswith(("?", ":")) or has_control(t):
                    raise self.expected(t, (), x, what="a type name")
                names.append(resolve_type(t))
            return tuple(dict.fromkeys(names))
        raise self.expected(x, (), within, what="a type name or '(either ...)' after '-'")

    def variable_name(self, x: Expr, within: SList) -> str:
        if not isinstance(x, Token) or not x.startswith("?") or len(x) < 2 or has_control(x):
            raise self.expected(x, (), within, what="a variable '?name'")
        return str(x)

    def object_name(self, x: Expr, within: SList) -> str:
        return self.name(x, "an object name", within)

    def variables(self, x: SList, resolve_type: Callable[[Token], str], unique: str = "") -> tuple[Variable, ...]:
        """A typed variable list; with ``unique`` (what the variables are, for the message) a name
        given twice is an error located at its second occurrence."""
        got = self.typed_list(x, "a variable", x, resolve_type, self.variable_name)
        if unique:
            first: dict[str, Expr] = {}
            for node, name, _ in got:
                if name in first:
                    at = first[name]
                    raise self.error(node, f"{unique} {name} is declared twice in this list "
                                           f"(first at {at.line}:{at.column})")
                first[name] = node
        return tuple(Variable(name, types) for _, name, types in got)

    def keyed_fields(self, items: Sequence[Expr], keys: tuple[str, ...], within: SList,
                     start: int) -> dict[str, tuple[Token, Expr | None]]:
        """``:key value`` pairs in any order, each key at most once."""
        out: dict[str, tuple[Token, Expr | None]] = {}
        i = start
        while i < len(items):
            k = items[i]
            remaining = tuple(key for key in keys if key not in out)
            if not isinstance(k, Token) or k not in remaining:
                if isinstance(k, Token) and k in keys:
                    raise self.error(k, f"{quote(k)} given twice")
                raise self.expected(k, remaining, within)
            value = items[i + 1] if i + 1 < len(items) else None
            if value is None:
                raise self.expected(None, (), within, what=f"a value after {quote(k)}")
            out[str(k)] = (k, value)
            i += 2
        return out


_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def has_control(s: str) -> bool:
    """Whether ``s`` holds a control character (one regex search: a per-character Python loop
    took seconds on a multi-megabyte token)."""
    return _CONTROL.search(s) is not None


def single_top(reader: Reader, exprs: list[Expr], kind: str, text: str) -> SList:
    """The one ``(define (kind NAME) ...)`` expression of a file."""
    if not exprs:
        line = text.count("\n") + 1 if text.strip() else 1
        raise PDDLError(f"expected '(define ({kind} NAME) ...)', got end of file", reader.filename, line, 1,
                        ("(define",))
    top = exprs[0]
    if not isinstance(top, SList) or not top or top[0] != "define":
        at = top[0] if isinstance(top, SList) and top else top
        raise reader.expected(at, (), top if isinstance(top, SList) else None,
                              what=f"'(define ({kind} NAME) ...)'")
    if len(exprs) > 1:
        end = f" at {top.end_line}:{top.end_column} (is that ')' one too many?)" if isinstance(top, SList) else ""
        raise reader.error(exprs[1], f"unexpected {show(exprs[1])} after the end of the {kind} definition{end}")
    return top


def read_header(reader: Reader, top: SList, kind: str) -> tuple[str, SList]:
    head = top[1] if len(top) > 1 else None
    if not isinstance(head, SList) or not head or head[0] != kind:
        if isinstance(head, SList) and head and head[0] in ("domain", "problem"):
            other = "problem" if kind == "domain" else "domain"
            raise reader.error(head[0], f"expected '({kind} NAME)', got '({head[0]} ...)': "
                                        f"is this a {other} file?", (f"({kind}",))
        raise reader.expected(head, (), top, what=f"'({kind} NAME)'")
    if len(head) != 2:
        raise reader.expected(head[2] if len(head) > 2 else None, (), head,
                              what=f"')' after the {kind} name" if len(head) > 2 else f"a {kind} name")
    return reader.name(head[1], f"a {kind} name", head), head


def rest_of(x: SList) -> SList:
    out = SList(x[1:])
    out.line, out.column, out.end_line, out.end_column = x.line, x.column, x.end_line, x.end_column
    return out
