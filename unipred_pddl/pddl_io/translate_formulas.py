"""Formulas and terms: the language of preconditions, goals, effect conditions and axiom bodies."""

from __future__ import annotations

from collections.abc import Callable

from ..logic import (
    OBJECT_TYPE,
    TRUE,
    And,
    Domain,
    Equals,
    Exists,
    Forall,
    Formula,
    GroundAtom,
    Imply,
    IsOfType,
    Not,
    Object,
    Or,
    Predicate,
    Term,
    Variable,
)
from .errors import did_you_mean, quote
from .sexpr import Expr, SList, Token
from .translate_base import MAX_DEPTH, Reader, has_control

_NUMERIC_COMPARISONS = frozenset({"<", ">", "<=", ">="})


class TypeCheck:
    """Whether an object may be the argument of a predicate: one of its types is (a subtype of)
    one of the parameter's types (``either`` is a disjunction on both sides, the lenient reading).

    Used for the problem's ``:init`` and ``:goal``, where VAL rejects a wrongly typed atom ("type
    problem") while Fast Downward ignores predicate argument types altogether and so turns such an
    initial fact into a fact no action ever reads, and such a goal into an unreachable one: a
    silent "unsolvable" for what is a slip in the problem file."""

    def __init__(self, domain: Domain) -> None:
        self.hierarchy = domain.hierarchy

    def fits(self, obj: Object, types: tuple[str, ...]) -> bool:
        return OBJECT_TYPE in types or self.hierarchy.object_has_type(obj, types)


class Formulas:
    """Formula and term translation against a fixed vocabulary."""

    def __init__(self, r: Reader, predicates: dict[str, Predicate], type_names: set[str],
                 objects: dict[str, Object], resolve_type: Callable[[Token], str],
                 free_variables_ok: bool = False, typed: TypeCheck | None = None) -> None:
        self.r = r
        self.typed = typed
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
        terms = tuple(self.term(a, scope, x) for a in args)
        if self.typed is not None:
            for i, (node, t, param) in enumerate(zip(args, terms, pred.parameters, strict=True)):
                if isinstance(t, Object) and not self.typed.fits(t, param.types):
                    wanted = " or ".join(quote(ty) for ty in param.types)
                    has = " and ".join(quote(ty) for ty in t.types)
                    raise self.r.error(node, f"wrong type: {quote(t.name)} is {has}, but argument {i + 1} of "
                                             f"{quote(pred.name)} must be {wanted}", param.types)
        return terms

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
            variables = self.r.variables(vs, self.resolve_type, unique="variable")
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
        if h.startswith(("?", ":")) or has_control(h) or h == "-":
            raise self.r.expected(head, (), x, what="a predicate name or 'and', 'or', 'not', 'imply', "
                                                    "'exists', 'forall', '='")
        raise self.r.error(head, f"unknown predicate {quote(h)}: not declared in ':predicates'"
                                 f"{did_you_mean(h, self.predicates)}")

    def _arity(self, x: SList, n: int) -> None:
        if len(x) - 1 != n:
            at = x[n + 1] if len(x) > n + 1 else None
            raise self.r.expected(at, (), x, what=f"{n} argument{'s' if n > 1 else ''} to {quote(x[0])}"
                                  if at is None else "')'")
