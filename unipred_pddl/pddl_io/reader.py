"""Translate PDDL s-expressions into the symbolic core (``unipred_pddl.logic``).

Leniency follows Fast Downward: missing or implied requirements, undeclared types (read as
subtypes of ``object``), problem objects that redeclare domain constants, a problem without
``:init`` and a domain-name mismatch only produce a ``PDDLWarning``. What the core cannot
represent (numeric fluents other than action costs, durative actions, object fluents) is a
located ``PDDLError`` that says so.

Normal forms, chosen so that ``read(write(x)) == x``:

- formulas keep the structure written (no flattening); an atom is a ``GroundAtom`` when all its
  arguments are constants, else an ``Atom`` (as ``Predicate.__call__`` does); effect atoms are
  always ``Atom``;
- an effect becomes one ``EffectClause`` per distinct (``forall`` variables, ``when``
  condition), in order of first appearance; nested ``forall``s concatenate their variables,
  nested ``when``s conjoin as ``And((outer, inner))``;
- requirements are the declared ones plus the fine-grained ones the domain uses, sorted;
- predicate kinds: ``derived`` for axiom heads, ``basic`` when some effect changes it,
  ``static`` otherwise.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Sequence
from typing import TypeVar

from lark import Token

from ..logic import (
    OBJECT_TYPE,
    TRUE,
    And,
    Atom,
    Axiom,
    Domain,
    EffectClause,
    Equals,
    Exists,
    Forall,
    Formula,
    Function,
    FunctionTerm,
    GroundAtom,
    Imply,
    IsOfType,
    Not,
    Object,
    Operator,
    Or,
    Predicate,
    PredicateKind,
    Problem,
    Term,
    Type,
    TypeHierarchy,
    Variable,
)
from ..logic.operators import Cost
from .errors import PDDLError, alternatives, did_you_mean, quote
from .requirements import KNOWN, domain_needs, implied
from .sexpr import Expr, SList, parse_sexprs

_T = TypeVar("_T")
_Clauses = dict[tuple[tuple[Variable, ...], Formula], tuple[dict[Atom, None], dict[Atom, None]]]
MAX_DEPTH = 200  # formula nesting; deeper input is rejected with a located error


class PDDLWarning(UserWarning):
    """Input that Fast Downward accepts but that is not strictly valid PDDL (located, like
    ``PDDLError``; shown by ``warnings`` at the PDDL file and line)."""

    def __init__(self, message: str, file: str = "<string>", line: int = 1, column: int = 1) -> None:
        self.message, self.file, self.line, self.column = message, file, line, column
        super().__init__(message, file, line, column)

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}: warning: {self.message}"


_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_DOMAIN_SECTIONS = (":requirements", ":types", ":constants", ":predicates", ":functions", ":derived",
                    ":action")
_PROBLEM_SECTIONS = (":domain", ":requirements", ":objects", ":init", ":goal", ":metric")
_NUMERIC_COMPARISONS = frozenset({"<", ">", "<=", ">="})
_NUMERIC_EFFECTS = frozenset({"increase", "decrease", "assign", "scale-up", "scale-down"})
_UNSUPPORTED_SECTIONS = {
    ":durative-action": "durative actions are not supported",
    ":process": "processes (PDDL+) are not supported",
    ":event": "events (PDDL+) are not supported",
    ":constraints": "constraints (PDDL 3) are not supported",
}


def _pos(x: Expr | None, fallback: SList | None = None) -> tuple[int, int]:
    if x is None:
        if fallback is None:
            return 1, 1
        return fallback.end_line, fallback.end_column
    return (x.line or 1), (x.column or 1)


def _show(x: Expr | None) -> str:
    if x is None:
        return "')'"
    if isinstance(x, SList):
        return "'('" if x else "'()'"
    return quote(x)


class _Reader:
    """State shared by the domain and problem translators: file name and error helpers."""

    def __init__(self, filename: str) -> None:
        self.filename = filename
        self._warned: set[str] = set()

    # -- errors and warnings -------------------------------------------------------------
    def error(self, at: Expr | None, message: str, expected: tuple[str, ...] = (),
              within: SList | None = None) -> PDDLError:
        line, col = _pos(at, within)
        return PDDLError(message, self.filename, line, col, expected)

    def expected(self, at: Expr | None, expected: tuple[str, ...], within: SList | None = None,
                 what: str | None = None) -> PDDLError:
        got = "end of list ')'" if at is None else _show(at)
        hint = ""
        if isinstance(at, Token) and at.startswith(":") and at not in expected and within is not None \
                and within and within[0] != at and not (isinstance(within[0], Token) and within[0] == ":action"):
            hint = f" (is a ')' missing before {quote(at)}?)"
        return self.error(at, f"expected {what or alternatives(expected)}, got {got}{hint}", expected, within)

    def warn(self, at: Expr | None, message: str) -> None:
        if message in self._warned:
            return
        self._warned.add(message)
        line, col = _pos(at)
        warnings.warn_explicit(PDDLWarning(message, self.filename, line, col), PDDLWarning, self.filename,
                               line, module="unipred_pddl.pddl_io")

    # -- small readers -------------------------------------------------------------------
    def slist(self, x: Expr | None, what: str, within: SList) -> SList:
        if not isinstance(x, SList):
            raise self.expected(x, (), within, what=what)
        return x

    def name(self, x: Expr | None, what: str, within: SList) -> str:
        if not isinstance(x, Token) or x.startswith(("?", ":")) or x == "-" or _has_control(x):
            raise self.expected(x, (), within, what=what)
        return str(x)

    def keyword(self, x: Expr | None, options: tuple[str, ...], within: SList) -> str:
        if not isinstance(x, Token) or x not in options:
            raise self.expected(x, options, within)
        return str(x)

    def number(self, x: Expr | None, within: SList) -> int | float:
        if not isinstance(x, Token) or not _NUMBER.fullmatch(x):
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
        if isinstance(x, Token) and not x.startswith(("?", ":")) and x != "-" and not _has_control(x):
            return (resolve_type(x),)
        if isinstance(x, SList) and x and x[0] == "either":
            if len(x) < 2:
                raise self.expected(None, (), x, what="a type name after 'either'")
            names: list[str] = []
            for t in x[1:]:
                if not isinstance(t, Token) or t.startswith(("?", ":")) or _has_control(t):
                    raise self.expected(t, (), x, what="a type name")
                names.append(resolve_type(t))
            return tuple(dict.fromkeys(names))
        raise self.expected(x, (), within, what="a type name or '(either ...)' after '-'")

    def variable_name(self, x: Expr, within: SList) -> str:
        if not isinstance(x, Token) or not x.startswith("?") or len(x) < 2 or _has_control(x):
            raise self.expected(x, (), within, what="a variable '?name'")
        return str(x)

    def object_name(self, x: Expr, within: SList) -> str:
        return self.name(x, "an object name", within)

    def variables(self, x: SList, resolve_type: Callable[[Token], str]) -> tuple[Variable, ...]:
        got = self.typed_list(x, "a variable", x, resolve_type, self.variable_name)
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


def _has_control(s: str) -> bool:
    return any(ord(c) < 32 or ord(c) == 127 for c in s)


def _single_top(reader: _Reader, exprs: list[Expr], kind: str, text: str) -> SList:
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
        raise reader.error(exprs[1], f"unexpected {_show(exprs[1])} after the end of the {kind} definition{end}")
    return top


def _header(reader: _Reader, top: SList, kind: str) -> tuple[str, SList]:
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


# ---------------------------------------------------------------------------------------------
# Formulas (shared by domain and problem)


class _Formulas:
    """Formula and term translation against a fixed vocabulary."""

    def __init__(self, r: _Reader, predicates: dict[str, Predicate], type_names: set[str],
                 objects: dict[str, Object], resolve_type: Callable[[Token], str],
                 free_variables_ok: bool = False) -> None:
        self.r = r
        self.resolve_type = resolve_type
        self.predicates = predicates
        self.type_names = type_names
        self.objects = objects
        self.free_variables_ok = free_variables_ok

    def term(self, x: Expr, scope: dict[str, Variable], within: SList) -> Term:
        if isinstance(x, SList):
            raise self.r.error(x, "numeric fluents are not supported (only action costs): "
                                  "a function term cannot be used as an argument here")
        if x.startswith("?"):
            v = scope.get(str(x))
            if v is None:
                if not self.free_variables_ok:
                    raise self.r.error(x, f"undeclared variable {quote(x)}: it is neither a parameter "
                                          f"nor bound by 'forall'/'exists'{did_you_mean(str(x), scope)}")
                name = self.r.variable_name(x, within)
                v = scope[name] = Variable(name, (OBJECT_TYPE,))
            return v
        name = self.r.object_name(x, within)
        o = self.objects.get(name)
        if o is None:
            raise self.r.error(x, f"unknown object {quote(name)}: not a declared constant or object"
                                  f"{did_you_mean(name, self.objects)}")
        return o

    def atom_args(self, x: SList, pred: Predicate, scope: dict[str, Variable]) -> tuple[Term, ...]:
        args = x[1:]
        if len(args) != pred.arity:
            raise self.r.error(x[0], f"predicate {quote(pred.name)} takes {pred.arity} argument"
                                     f"{'' if pred.arity == 1 else 's'}, got {len(args)}")
        return tuple(self.term(a, scope, x) for a in args)

    def formula(self, x: Expr | None, scope: dict[str, Variable], within: SList, depth: int = 0) -> Formula:
        if not isinstance(x, SList):
            raise self.r.expected(x, (), within, what="a formula '(...)'")
        if depth > MAX_DEPTH:
            raise self.r.error(x, f"formula nested deeper than {MAX_DEPTH} levels")
        if not x:
            return TRUE  # Fast Downward reads '()' as the empty conjunction
        head = x[0]
        if not isinstance(head, Token):
            raise self.r.expected(head, (), x, what="a predicate name or 'and', 'or', 'not', 'imply', "
                                                    "'exists', 'forall', '='")
        h = str(head)
        d = depth + 1
        if h == "and" or h == "or":
            parts = tuple(self.formula(p, scope, x, d) for p in x[1:])
            return And(parts) if h == "and" else Or(parts)
        if h == "not":
            self._arity(x, 1)
            return Not(self.formula(x[1], scope, x, d))
        if h == "imply":
            self._arity(x, 2)
            return Imply(self.formula(x[1], scope, x, d), self.formula(x[2], scope, x, d))
        if h == "exists" or h == "forall":
            self._arity(x, 2)
            vs = self.r.slist(x[1], "a variable list '(?x - type ...)'", x)
            variables = self.r.variables(vs, self.resolve_type)
            inner = dict(scope)
            inner.update((v.name, v) for v in variables)
            body = self.formula(x[2], inner, x, d)
            return Exists(variables, body) if h == "exists" else Forall(variables, body)
        if h == "=":
            self._arity(x, 2)
            if isinstance(x[1], SList) or isinstance(x[2], SList):
                raise self.r.error(x, "numeric fluents are not supported (only action costs): "
                                      "'=' compares function values here")
            return Equals(self.term(x[1], scope, x), self.term(x[2], scope, x))
        if h in _NUMERIC_COMPARISONS:
            raise self.r.error(head, f"numeric fluents are not supported (only action costs): {quote(h)}")
        pred = self.predicates.get(h)
        if pred is not None:
            terms = self.atom_args(x, pred, scope)
            return pred(*terms) if terms else GroundAtom(pred, ())
        if h in self.type_names:
            if len(x) != 2:
                raise self.r.error(head, f"type {quote(h)} used as a predicate takes 1 argument, "
                                         f"got {len(x) - 1}")
            return IsOfType(self.term(x[1], scope, x), h)
        if h.startswith(("?", ":")) or _has_control(h) or h == "-":
            raise self.r.expected(head, (), x, what="a predicate name or 'and', 'or', 'not', 'imply', "
                                                    "'exists', 'forall', '='")
        raise self.r.error(head, f"unknown predicate {quote(h)}: not declared in ':predicates'"
                                 f"{did_you_mean(h, self.predicates)}")

    def _arity(self, x: SList, n: int) -> None:
        if len(x) - 1 != n:
            at = x[n + 1] if len(x) > n + 1 else None
            raise self.r.expected(at, (), x, what=f"{n} argument{'s' if n > 1 else ''} to {quote(x[0])}"
                                  if at is None else "')'")


# ---------------------------------------------------------------------------------------------
# Domain


def _effect_heads(x: Expr, out: set[str], depth: int = 0) -> None:
    """Predicate names an effect changes (a forgiving pre-scan; errors come later)."""
    if not isinstance(x, SList) or not x or not isinstance(x[0], Token) or depth > MAX_DEPTH:
        return
    h = x[0]
    if h == "and":
        for p in x[1:]:
            _effect_heads(p, out, depth + 1)
    elif h == "not" and len(x) == 2 and isinstance(x[1], SList) and x[1] and isinstance(x[1][0], Token):
        out.add(str(x[1][0]))
    elif h == "forall" and len(x) == 3:
        _effect_heads(x[2], out, depth + 1)
    elif h == "when" and len(x) == 3:
        _effect_heads(x[2], out, depth + 1)
    elif h not in _NUMERIC_EFFECTS:
        out.add(str(h))


class _DomainReader(_Reader):
    def read(self, text: str) -> Domain:
        exprs = parse_sexprs(text, self.filename)
        top = _single_top(self, exprs, "domain", text)
        name, _ = _header(self, top, "domain")
        sections: dict[str, list[SList]] = {}
        for s in top[2:]:
            if not isinstance(s, SList) or not s:
                raise self.expected(s, _DOMAIN_SECTIONS, top)
            key = s[0]
            if isinstance(key, Token) and key in _UNSUPPORTED_SECTIONS:
                raise self.error(key, _UNSUPPORTED_SECTIONS[key])
            if not isinstance(key, Token) or key not in _DOMAIN_SECTIONS:
                raise self.expected(key, _DOMAIN_SECTIONS, s)
            sections.setdefault(str(key), []).append(s)

        declared_reqs = self._requirements(sections.get(":requirements", []))
        self.types: dict[str, list[str]] = {}
        self.undeclared: dict[str, None] = {}
        self._types(sections.get(":types", []))
        self.constants = self._constants(sections.get(":constants", []))
        decls = self._predicate_decls(sections.get(":predicates", []))
        self.functions = self._functions(sections.get(":functions", []))

        derived = {str(s[1][0]) for s in sections.get(":derived", [])
                   if len(s) > 1 and isinstance(s[1], SList) and s[1] and isinstance(s[1][0], Token)}
        changed: set[str] = set()
        for s in sections.get(":action", []):
            for i in range(2, len(s) - 1):
                if s[i] == ":effect":
                    _effect_heads(s[i + 1], changed)
        self.predicates: dict[str, Predicate] = {}
        for pname, (_, params) in decls.items():
            kind = (PredicateKind.DERIVED if pname in derived else
                    PredicateKind.BASIC if pname in changed else PredicateKind.STATIC)
            self.predicates[pname] = Predicate(pname, params, kind)

        for s in sections.get(":derived", []):  # undeclared axiom heads, before any body uses them
            head = s[1] if len(s) > 1 else None
            if isinstance(head, SList) and head and isinstance(head[0], Token) and head[0] not in self.predicates:
                pname = self.name(head[0], "a derived predicate name", head)
                self.warn(head, f"derived predicate {quote(pname)} is not declared in ':predicates'")
                self.predicates[pname] = Predicate(pname, self.variables(_rest(head), self.resolve_type),
                                                   PredicateKind.DERIVED)
        axioms = tuple(ax for s in sections.get(":derived", []) for ax in self._axiom(s))
        operators: list[Operator] = []
        seen_ops: set[str] = set()
        for s in sections.get(":action", []):
            op = self._action(s)
            if op.name in seen_ops:
                raise self.error(s[1], f"action {quote(op.name)} is declared twice")
            seen_ops.add(op.name)
            operators.append(op)

        types = [Type(t, tuple(ps)) for t, ps in self.types.items()]
        types += [Type(t) for t in self.undeclared if t not in self.types]
        hier_types = tuple(types)
        try:
            TypeHierarchy(hier_types)
        except ValueError as e:
            at = sections[":types"][0] if ":types" in sections else top
            raise self.error(at, str(e)) from None
        domain = Domain(name, (), hier_types, tuple(self.constants.values()), tuple(self.predicates.values()),
                        tuple(self.functions.values()), tuple(operators), axioms)
        needs = domain_needs(domain)
        have = implied(declared_reqs)
        missing = sorted(needs - have - {":strips"})
        if missing:
            at = sections[":requirements"][0] if ":requirements" in sections else top
            self.warn(at, "the domain uses but does not declare " + " ".join(missing))
        reqs = tuple(sorted(set(declared_reqs) | needs))
        return Domain(name, reqs, hier_types, domain.constants, domain.predicates, domain.functions,
                      domain.operators, domain.axioms)

    # -- declarations --------------------------------------------------------------------
    def _requirements(self, sections: list[SList]) -> list[str]:
        out: list[str] = []
        for s in sections:
            for r in s[1:]:
                if not isinstance(r, Token) or not r.startswith(":") or _has_control(r):
                    raise self.expected(r, (), s, what="a requirement ':name'")
                if r not in KNOWN:
                    self.warn(r, f"unknown requirement {quote(r)} (ignored)")
                out.append(str(r))
        return list(dict.fromkeys(out))

    def resolve_type(self, tok: Token) -> str:
        """A type used in a declaration; undeclared ones become subtypes of ``object``."""
        name = str(tok)
        if name != OBJECT_TYPE and name not in self.types and name not in self.undeclared:
            self.warn(tok, f"type {quote(name)} is not declared in ':types'; read as a subtype of 'object'")
            self.undeclared[name] = None
        return name

    def _types(self, sections: list[SList]) -> None:
        names_first: list[tuple[Expr, str, tuple[str, ...]]] = []
        for s in sections:
            # parents are resolved after all names are known (forward references are fine)
            names_first += self.typed_list(s[1:], "a type name", s, lambda t: str(t), self._type_name)
        for _, n, _ in names_first:
            if n != OBJECT_TYPE:
                self.types.setdefault(n, [])
        for node, n, parents in names_first:
            if n == OBJECT_TYPE:
                continue
            for p in parents:
                if p == n:
                    raise self.error(node, f"type {quote(n)} is declared as its own subtype")
                if p != OBJECT_TYPE and p not in self.types:
                    self.resolve_type(Token("SYMBOL", p, line=node.line, column=node.column))
                if p not in self.types[n]:
                    self.types[n].append(p)
        for ps in self.types.values():
            if not ps:
                ps.append(OBJECT_TYPE)
            elif len(ps) > 1 and OBJECT_TYPE in ps:
                ps.remove(OBJECT_TYPE)

    def _type_name(self, x: Expr, within: SList) -> str:
        return self.name(x, "a type name", within)

    def _constants(self, sections: list[SList]) -> dict[str, Object]:
        out: dict[str, Object] = {}
        for s in sections:
            for node, n, types in self.typed_list(s[1:], "a constant name", s, self.resolve_type,
                                                  self.object_name):
                if n in out:
                    if out[n].types != types:
                        raise self.error(node, f"constant {quote(n)} is declared twice with different types")
                    continue
                out[n] = Object(n, types)
        return out

    def _predicate_decls(self, sections: list[SList]) -> dict[str, tuple[SList, tuple[Variable, ...]]]:
        out: dict[str, tuple[SList, tuple[Variable, ...]]] = {}
        for s in sections:
            for p in s[1:]:
                p = self.slist(p, "a predicate declaration '(name ?x - type ...)'", s)
                pname = self.name(p[0] if p else None, "a predicate name", p)
                if pname in ("and", "or", "not", "imply", "exists", "forall", "=", "when"):
                    raise self.error(p[0], f"{quote(pname)} cannot be declared as a predicate")
                params = self.variables(_rest(p), self.resolve_type)
                if pname in out:
                    if len(out[pname][1]) != len(params):
                        raise self.error(p, f"predicate {quote(pname)} is declared twice "
                                            "with different arity")
                    self.warn(p, f"predicate {quote(pname)} is declared twice")
                    continue
                out[pname] = (p, params)
        return out

    def _functions(self, sections: list[SList]) -> dict[str, Function]:
        out: dict[str, Function] = {}
        for s in sections:
            items = s[1:]
            i = 0
            while i < len(items):
                f = self.slist(items[i], "a function declaration '(name ?x - type ...)'", s)
                fname = self.name(f[0] if f else None, "a function name", f)
                params = self.variables(_rest(f), self.resolve_type)
                i += 1
                if i < len(items) and items[i] == "-":
                    t = items[i + 1] if i + 1 < len(items) else None
                    if not isinstance(t, Token):
                        raise self.expected(t, ("number",), s)
                    if t != "number":
                        raise self.error(t, f"object fluents are not supported: function {quote(fname)} "
                                            f"has type {quote(t)} (only '- number' functions, "
                                            "for action costs)")
                    i += 2
                out.setdefault(fname, Function(fname, params))
        return out

    # -- axioms and actions --------------------------------------------------------------
    def _formulas(self, free_ok: bool = False) -> _Formulas:
        names = set(self.types) | set(self.undeclared) | {OBJECT_TYPE}
        return _Formulas(self, self.predicates, names, self.constants, self.resolve_type, free_ok)

    def _axiom(self, s: SList) -> list[Axiom]:
        if len(s) != 3:
            at = s[3] if len(s) > 3 else None
            raise self.expected(at, (), s, what="'(:derived (name ?x ...) formula)'" if at is None else "')'")
        head = self.slist(s[1], "an axiom head '(name ?x - type ...)'", s)
        pname = self.name(head[0] if head else None, "a derived predicate name", head)
        params = self.variables(_rest(head), self.resolve_type)
        pred = self.predicates[pname]  # declared, or added from the head before the bodies are read
        if len(params) != pred.arity:
            raise self.error(head[0], f"predicate {quote(pname)} takes {pred.arity} arguments, "
                                      f"got {len(params)}")
        # A repeated head variable (FD accepts it) becomes a fresh one equal to the first.
        head_vars: list[Variable] = []
        equalities: list[Formula] = []
        taken = {v.name for v in params}
        for v in params:
            if v in head_vars or any(h.name == v.name for h in head_vars):
                k = 2
                while f"{v.name}_{k}" in taken:
                    k += 1
                fresh = Variable(f"{v.name}_{k}", v.types)
                taken.add(fresh.name)
                self.warn(head, f"variable {v.name} repeats in the head of {quote(pname)}; "
                                f"read as {fresh.name} with (= {v.name} {fresh.name})")
                equalities.append(Equals(next(h for h in head_vars if h.name == v.name), fresh))
                head_vars.append(fresh)
            else:
                head_vars.append(v)
        scope = {v.name: v for v in head_vars}
        body = self._formulas(free_ok=True).formula(s[2], scope, s)
        if equalities:
            body = And((*equalities, body))
        return [Axiom(Atom(pred, tuple(head_vars)), body)]

    def _action(self, s: SList) -> Operator:
        name = self.name(s[1] if len(s) > 1 else None, "an action name", s)
        fields = self.keyed_fields(s, (":parameters", ":precondition", ":effect"), s, 2)
        params: tuple[Variable, ...] = ()
        if ":parameters" in fields:
            params = self.variables(self.slist(fields[":parameters"][1], "a parameter list '(?x - type ...)'",
                                               s), self.resolve_type)
        scope = {v.name: v for v in params}
        forms = self._formulas()
        pre: Formula = TRUE
        if ":precondition" in fields:
            pre = forms.formula(fields[":precondition"][1], scope, s)
        clauses: _Clauses = {}
        costs: list[tuple[Expr, Cost]] = []
        if ":effect" in fields:
            self._effect(fields[":effect"][1], s, forms, scope, (), TRUE, clauses, costs, 0)
        effects = tuple(EffectClause(tuple(add), tuple(dele), cond, vs)
                        for (vs, cond), (add, dele) in clauses.items() if add or dele)
        cost: Cost | None = None
        if costs:
            if len(costs) == 1:
                cost = costs[0][1]
            elif all(isinstance(c, (int, float)) for _, c in costs):
                cost = sum(c for _, c in costs)  # type: ignore[misc]
            else:
                raise self.error(costs[1][0], "only one '(increase (total-cost) ...)' per action is "
                                              "supported when the cost is a function term")
        return Operator(name, params, pre, effects, cost)

    def _effect(self, x: Expr | None, within: SList, forms: _Formulas, scope: dict[str, Variable],
                variables: tuple[Variable, ...], cond: Formula,
                clauses: _Clauses, costs: list[tuple[Expr, Cost]], depth: int) -> None:
        if not isinstance(x, SList):
            raise self.expected(x, (), within, what="an effect '(...)'")
        if depth > MAX_DEPTH:
            raise self.error(x, f"effect nested deeper than {MAX_DEPTH} levels")
        if not x:
            return
        head = x[0]
        if not isinstance(head, Token):
            raise self.expected(head, (), x,
                                what="an effect: a predicate name or 'and', 'not', 'forall', 'when'")
        h = str(head)
        if h == "and":
            for p in x[1:]:
                self._effect(p, x, forms, scope, variables, cond, clauses, costs, depth + 1)
            return
        if h == "forall":
            forms._arity(x, 2)
            vs = self.variables(self.slist(x[1], "a variable list '(?x - type ...)'", x), self.resolve_type)
            inner = dict(scope)
            inner.update((v.name, v) for v in vs)
            self._effect(x[2], x, forms, inner, (*variables, *vs), cond, clauses, costs, depth + 1)
            return
        if h == "when":
            forms._arity(x, 2)
            c = forms.formula(x[1], scope, x, depth + 1)
            self._effect(x[2], x, forms, scope, variables, c if cond == TRUE else And((cond, c)), clauses,
                         costs, depth + 1)
            return
        if h in _NUMERIC_EFFECTS:
            self._numeric_effect(x, forms, scope, bool(variables) or cond != TRUE, costs)
            return
        negated = h == "not"
        target = x
        if negated:
            forms._arity(x, 1)
            target = self.slist(x[1], "an atom '(name ...)' after 'not'", x)
        atom = self._effect_atom(target, forms, scope)
        add, dele = clauses.setdefault((variables, cond), ({}, {}))
        (dele if negated else add)[atom] = None

    def _effect_atom(self, x: SList, forms: _Formulas, scope: dict[str, Variable]) -> Atom:
        if not x or not isinstance(x[0], Token):
            raise self.expected(x[0] if x else None, (), x, what="a predicate name")
        h = str(x[0])
        pred = self.predicates.get(h)
        if pred is None:
            if h in forms.type_names:
                raise self.error(x[0], f"an effect cannot change the type {quote(h)}")
            if h == "=":
                raise self.error(x[0], "an effect cannot assert an equality")
            if h in ("or", "imply", "exists"):
                raise self.error(x[0], f"{quote(h)} is not allowed in an effect",
                                 ("and", "not", "forall", "when"))
            raise self.error(x[0], f"unknown predicate {quote(h)}: not declared in ':predicates'"
                                   f"{did_you_mean(h, self.predicates)}")
        if pred.kind is PredicateKind.DERIVED:
            raise self.error(x[0], f"derived predicate {quote(h)} cannot be changed by an action effect")
        return Atom(pred, forms.atom_args(x, pred, scope))

    def _numeric_effect(self, x: SList, forms: _Formulas, scope: dict[str, Variable], nested: bool,
                        costs: list[tuple[Expr, Cost]]) -> None:
        forms._arity(x, 2)
        target, value = x[1], x[2]
        if not (x[0] == "increase" and isinstance(target, SList) and len(target) == 1
                and target[0] == "total-cost"):
            raise self.error(x[0], "numeric fluents are not supported (only '(increase (total-cost) ...)' "
                                   "action costs)")
        if nested:
            raise self.error(x[0], "action costs inside 'forall' or 'when' are not supported")
        cost: Cost
        if isinstance(value, SList):
            if not value or not isinstance(value[0], Token):
                raise self.expected(value[0] if value else None, (), value, what="a function name")
            fname = str(value[0])
            fn = self.functions.get(fname)
            if fn is None:
                raise self.error(value[0], f"unknown function {quote(fname)}: not declared in ':functions'"
                                           f"{did_you_mean(fname, self.functions)}")
            if len(value) - 1 != len(fn.parameters):
                raise self.error(value[0], f"function {quote(fname)} takes {len(fn.parameters)} arguments, "
                                           f"got {len(value) - 1}")
            cost = FunctionTerm(fname, tuple(forms.term(a, scope, value) for a in value[1:]))
        else:
            cost = self.number(value, x)
            if cost < 0:
                raise self.error(value, "action costs must not be negative")
        costs.append((x[0], cost))


def _rest(x: SList) -> SList:
    out = SList(x[1:])
    out.line, out.column, out.end_line, out.end_column = x.line, x.column, x.end_line, x.end_column
    return out


# ---------------------------------------------------------------------------------------------
# Problem


class _ProblemReader(_Reader):
    def read(self, text: str, domain: Domain) -> Problem:
        exprs = parse_sexprs(text, self.filename)
        top = _single_top(self, exprs, "problem", text)
        name, _ = _header(self, top, "problem")
        sections: dict[str, SList] = {}
        for s in top[2:]:
            if not isinstance(s, SList) or not s:
                raise self.expected(s, _PROBLEM_SECTIONS, top)
            key = s[0]
            if not isinstance(key, Token) or key not in _PROBLEM_SECTIONS:
                raise self.expected(key, _PROBLEM_SECTIONS, s)
            if key in sections:
                if key not in (":objects", ":init", ":requirements"):
                    raise self.error(key, f"{quote(key)} given twice")
                merged = SList([*sections[str(key)], *s[1:]])  # repeated sections add up
                first = sections[str(key)]
                merged.line, merged.column, merged.end_line, merged.end_column = (
                    first.line, first.column, s.end_line, s.end_column)
                s = merged
            sections[str(key)] = s
        if ":domain" not in sections:
            raise self.error(top, "the problem has no '(:domain NAME)'", ("(:domain",))
        dsec = sections[":domain"]
        if len(dsec) != 2:
            raise self.expected(dsec[2] if len(dsec) > 2 else None, (), dsec,
                                what="')' after the domain name" if len(dsec) > 2 else "a domain name")
        domain_name = self.name(dsec[1], "a domain name", dsec)
        if domain_name != domain.name:
            self.warn(dsec[1], f"the problem is for domain {quote(domain_name)} but the domain is "
                               f"{quote(domain.name)}")
        reqs: list[str] = []
        if ":requirements" in sections:
            s = sections[":requirements"]
            for r in s[1:]:
                if not isinstance(r, Token) or not r.startswith(":") or _has_control(r):
                    raise self.expected(r, (), s, what="a requirement ':name'")
                reqs.append(str(r))
        type_names = {t.name for t in domain.types} | {OBJECT_TYPE}

        def resolve_type(tok: Token) -> str:
            if str(tok) not in type_names:
                self.warn(tok, f"type {quote(tok)} is not declared in the domain; "
                               "read as a subtype of 'object'")
            return str(tok)

        objects: dict[str, Object] = {}
        constants = {c.name: c for c in domain.constants}
        if ":objects" in sections:
            s = sections[":objects"]
            for node, n, types in self.typed_list(s[1:], "an object name", s, resolve_type, self.object_name):
                if n in objects:
                    if objects[n].types != types:
                        raise self.error(node, f"object {quote(n)} is declared twice with different types")
                    continue
                c = constants.get(n)
                if c is not None and c.types != types:
                    # The domain's formulas already hold the constant; one identity for the name
                    # keeps ground atoms of the domain and of the problem comparable.
                    self.warn(node, f"object {quote(n)} redeclares the domain constant of type "
                                    f"{'|'.join(c.types)} as {'|'.join(types)}; the constant's type is kept")
                    continue
                objects[n] = Object(n, types)
        lookup = dict(constants)
        lookup.update(objects)
        preds = {p.name: p for p in domain.predicates}
        forms = _Formulas(self, preds, type_names, lookup, resolve_type)

        init: set[GroundAtom] = set()
        numeric: list[tuple[FunctionTerm, int | float]] = []
        if ":init" in sections:
            s = sections[":init"]
            functions = {"total-cost": Function("total-cost")}  # FD accepts it undeclared
            functions.update((f.name, f) for f in domain.functions)
            for a in s[1:]:
                self._init_entry(a, s, forms, preds, functions, init, numeric)
        else:
            self.warn(top, "the problem has no ':init' section; the initial state is empty")
        if ":goal" not in sections:
            raise self.error(top, "the problem has no '(:goal ...)'", ("(:goal",))
        g = sections[":goal"]
        if len(g) != 2:
            raise self.expected(g[2] if len(g) > 2 else None, (), g,
                                what="')' after the goal formula" if len(g) > 2 else "a goal formula")
        goal = forms.formula(g[1], {}, g)
        metric: tuple[str, FunctionTerm] | None = None
        if ":metric" in sections:
            m = sections[":metric"]
            if len(m) != 3:
                raise self.expected(m[3] if len(m) > 3 else None, (), m,
                                    what="'(:metric minimize|maximize (function ...))'")
            direction = self.keyword(m[1], ("minimize", "maximize"), m)
            expr = m[2]
            if not isinstance(expr, SList) or not expr or not isinstance(expr[0], Token) or \
                    not all(isinstance(t, Token) for t in expr):
                raise self.error(expr, "only a single function term such as '(total-cost)' is supported "
                                       "as a metric")
            metric = (direction, FunctionTerm(str(expr[0]), tuple(forms.term(t, {}, expr) for t in expr[1:])))
        return Problem(name, domain_name, tuple(objects.values()), frozenset(init), goal, tuple(numeric),
                       metric, tuple(sorted(dict.fromkeys(reqs))))

    def _init_entry(self, a: Expr, s: SList, forms: _Formulas, preds: dict[str, Predicate],
                    functions: dict[str, Function], init: set[GroundAtom],
                    numeric: list[tuple[FunctionTerm, int | float]]) -> None:
        a = self.slist(a, "an initial fact '(name ...)'", s)
        if not a or not isinstance(a[0], Token):
            raise self.expected(a[0] if a else None, (), a, what="a predicate name")
        h = str(a[0])
        if h == "=" and len(a) == 3 and isinstance(a[1], SList):
            f = a[1]
            if not f or not isinstance(f[0], Token) or f[0] not in functions:
                raise self.error(f[0] if f else f, f"unknown function {quote(f[0]) if f else '()'}: "
                                                   "not declared in ':functions'")
            fn = functions[str(f[0])]
            if len(f) - 1 != len(fn.parameters):
                raise self.error(f[0], f"function {quote(fn.name)} takes {len(fn.parameters)} arguments, "
                                       f"got {len(f) - 1}")
            objs = tuple(forms.term(t, {}, f) for t in f[1:])
            numeric.append((FunctionTerm(fn.name, objs), self.number(a[2], a)))
            return
        if h == "not":
            return  # closed world: negative initial facts say nothing new
        if h == "at" and "at" not in preds:
            raise self.error(a[0], "timed initial literals are not supported")
        pred = preds.get(h)
        if pred is None:
            raise self.error(a[0], f"unknown predicate {quote(h)}: "
                                   f"not declared in the domain's ':predicates'{did_you_mean(h, preds)}")
        objs = forms.atom_args(a, pred, {})
        if pred.kind is PredicateKind.DERIVED:
            self.warn(a[0], f"initial facts of derived predicate {quote(h)} are ignored "
                            "(derived atoms are computed from the axioms)")
            return
        init.add(GroundAtom(pred, objs))  # type: ignore[arg-type]


def read_domain_text(text: str, filename: str) -> Domain:
    return _guard(lambda: _DomainReader(filename).read(text), filename)


def read_problem_text(text: str, domain: Domain, filename: str) -> Problem:
    return _guard(lambda: _ProblemReader(filename).read(text, domain), filename)


def _guard(fn: Callable[[], _T], filename: str) -> _T:
    """Anything but a ``PDDLError`` escaping the translator is a bug; still, report it located."""
    try:
        return fn()
    except PDDLError:
        raise
    except RecursionError:
        raise PDDLError("input nested too deeply", filename, 1, 1) from None
    except (ValueError, KeyError, TypeError, IndexError, AttributeError) as e:
        # a bug of ours, not of the input; still reported the documented way
        raise PDDLError(f"cannot read this file ({type(e).__name__}: {e})", filename, 1, 1) from None
