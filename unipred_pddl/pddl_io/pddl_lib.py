"""Conversion between the symbolic core and the objects of the ``pddl`` library (``pddl`` 0.5.1).

    to_pddl_lib(domain) -> pddl.core.Domain;            from_pddl_lib(lib_domain) -> Domain
    problem_to_pddl_lib(problem, domain=None) -> pddl.core.Problem
    problem_from_pddl_lib(lib_problem, domain) -> Problem
    pddl_lib_normal_form(domain_or_problem)       # what a round trip through the library gives back

Everything both sides can express converts: requirements, a type hierarchy with one parent per type,
constants, predicates (``either`` parameter types included), ``:derived`` axioms, actions with
``not``/``and``/``or``/``imply``/``exists``/``forall``/``=`` preconditions, ``forall``/``when``
effects and ``(increase (total-cost) ...)`` costs; problems with objects, initial facts, function
values, goal and metric. What one side cannot express raises ``PDDLLibUnsupported`` naming the
construct: towards the library a type with several parents, an ``either``-typed constant or object,
a type used as a predicate, a requirement or name the library rejects; from the library numeric
conditions and effects other than action costs, ``oneof``, object fluents.

Conventions. Names come from the library lowercased, as our reader reads files (PDDL is
case-insensitive; the library's names compare case-insensitively). Type ``object`` is the
library's "no type tag". Variable occurrences carry the type tags the library's own parser gives
them (action parameters typed, in axiom bodies also the head and quantified variables), so a
domain the library parsed converts back equal under its ``==``, up to what the core does not keep:
the order of effect literals (adds and deletes are kept apart). An empty precondition or effect
becomes ``(and)`` (the library's own checks fail on a missing one). Predicate kinds come out as
the reader assigns them (``derived`` for axiom heads, ``basic`` when an effect changes the
predicate, ``static`` otherwise); requirements are the declared ones.

Round trips. The library keeps constants, predicates, actions, derived predicates, objects and
quantified variables in sets, and its ``and``/``or`` flatten nested conjunctions, drop repeated parts
and unwrap a single part. So ``from_pddl_lib(to_pddl_lib(d)) == pddl_lib_normal_form(d)``: the
domain with those declarations sorted by name (axioms by head, then body; an axiom given twice kept
once), quantified variables and the types of an ``either`` sorted, and its conjunctions and
disjunctions simplified the library's way. On the benchmark set (benchmarks/pddl) 101 of the 104
pairs our reader reads convert and come back so (the other 3 declare numeric functions without
``:numeric-fluents``, which the library refuses), and all 62 pairs the library parses convert to the
core and back; tests/pddl_io/test_pddl_lib.py keeps both counts from dropping.

``pddl`` is imported inside the functions: importing this module (``unipred plan`` does, through
``unipred_pddl.pddl_io``) does not load it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from functools import cache
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any, TypeVar

from ..errors import UnipredError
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
    Variable,
    sort_atoms,
)
from ..logic.operators import Cost
from .writer import formula_sx

if TYPE_CHECKING:
    import pddl.core

__all__ = [
    "PDDLLibUnsupported", "from_pddl_lib", "pddl_lib_normal_form", "problem_from_pddl_lib",
    "problem_to_pddl_lib", "to_pddl_lib",
]

_T = TypeVar("_T")


class PDDLLibUnsupported(UnipredError, ValueError):
    """A construct that the ``pddl`` library (converting to it) or the symbolic core (converting
    from it) cannot express; the message names the construct and where it is."""


@cache
def _lib() -> SimpleNamespace:
    """The ``pddl`` classes, imported on first use (an optional dependency: the ``pddl`` extra)."""
    try:
        import pddl  # noqa: F401
    except ModuleNotFoundError as e:
        raise ModuleNotFoundError("the pddl library is not installed (interop with it needs "
                                  "`pip install unipred-pddl[pddl]`)", name=e.name) from None
    from pddl.action import Action
    from pddl.core import Domain as LibDomain
    from pddl.core import Problem as LibProblem
    from pddl.exceptions import PDDLError as LibError
    from pddl.logic import base, effects, functions, predicates, terms
    from pddl.requirements import Requirements

    return SimpleNamespace(
        Action=Action, Domain=LibDomain, Problem=LibProblem, Error=LibError, Requirements=Requirements,
        And=base.And, Or=base.Or, Not=base.Not, Imply=base.Imply, OneOf=base.OneOf,
        ForallCondition=base.ForallCondition, ExistsCondition=base.ExistsCondition,
        Predicate=predicates.Predicate, DerivedPredicate=predicates.DerivedPredicate,
        EqualTo=predicates.EqualTo, Constant=terms.Constant, Variable=terms.Variable,
        When=effects.When, Forall=effects.Forall,
        NumericFunction=functions.NumericFunction, NumericValue=functions.NumericValue,
        FunctionEqualTo=functions.EqualTo, Increase=functions.Increase, Metric=functions.Metric,
        FunctionExpression=functions.FunctionExpression, BinaryFunction=functions.BinaryFunction,
    )


def _library_call(where: str, fn: Callable[..., _T], *args: Any, **kwargs: Any) -> _T:
    """``fn(*args, **kwargs)`` (a library constructor), with what the library refuses (its
    validation, its name syntax) reported as ``PDDLLibUnsupported`` saying where."""
    try:
        return fn(*args, **kwargs)
    except PDDLLibUnsupported:
        raise
    except (_lib().Error, ValueError, AssertionError) as e:
        raise PDDLLibUnsupported(f"{where}: the pddl library rejects it: {e}") from e


# -- to the library --------------------------------------------------------------------------------------------

def _tags(types: tuple[str, ...]) -> list[str]:
    return [] if types == (OBJECT_TYPE,) else list(types)


def _single_tag(obj: Object, what: str) -> str | None:
    if len(obj.types) > 1:
        raise PDDLLibUnsupported(f"{what} {obj.name!r} has type (either {' '.join(obj.types)}): the pddl "
                                 "library gives a constant or object one type")
    return None if obj.types == (OBJECT_TYPE,) else obj.types[0]


class _ToLib:
    """Builds library objects; ``where`` names the part being converted, for messages."""

    def __init__(self) -> None:
        self.L = _lib()
        self.where = ""

    def var(self, v: Variable) -> Any:
        return _library_call(f"{self.where}: variable {v.name}", self.L.Variable, v.name[1:], _tags(v.types))

    def term(self, t: Term, typed: dict[str, Any]) -> Any:
        if isinstance(t, Variable):
            got = typed.get(t.name)
            return got if got is not None else _library_call(f"{self.where}: variable {t.name}",
                                                             self.L.Variable, t.name[1:])
        return _library_call(f"{self.where}: constant {t.name!r}", self.L.Constant, t.name)

    def atom(self, name: str, terms: Iterable[Term], typed: dict[str, Any]) -> Any:
        args = [self.term(t, typed) for t in terms]
        return _library_call(f"{self.where}: predicate {name!r}", self.L.Predicate, name, *args)

    def formula(self, f: Formula, typed: dict[str, Any], quantified_typed: bool) -> Any:
        """``quantified_typed``: occurrences of quantified variables carry their types (the parser
        does so in axiom bodies, not in actions or goals)."""
        L = self.L
        if isinstance(f, Atom):
            return self.atom(f.predicate.name, f.terms, typed)
        if isinstance(f, GroundAtom):
            return self.atom(f.predicate.name, f.objects, typed)
        if isinstance(f, Equals):
            return L.EqualTo(self.term(f.left, typed), self.term(f.right, typed))
        if isinstance(f, IsOfType):
            raise PDDLLibUnsupported(f"{self.where}: the type {f.type_name!r} used as a predicate "
                                     f"({f.type_name} {f.term.name}) has no counterpart in the pddl library")
        if isinstance(f, Not):
            return L.Not(self.formula(f.body, typed, quantified_typed))
        if isinstance(f, And):
            return L.And(*(self.formula(p, typed, quantified_typed) for p in f.parts))
        if isinstance(f, Or):
            return L.Or(*(self.formula(p, typed, quantified_typed) for p in f.parts))
        if isinstance(f, Imply):
            return L.Imply(self.formula(f.antecedent, typed, quantified_typed),
                           self.formula(f.consequent, typed, quantified_typed))
        if isinstance(f, (Forall, Exists)):
            vs = [self.var(v) for v in f.variables]
            inner = dict(typed)
            if quantified_typed:
                inner.update((v.name, lv) for v, lv in zip(f.variables, vs, strict=True))
            body = self.formula(f.body, inner, quantified_typed)
            cls = L.ForallCondition if isinstance(f, Forall) else L.ExistsCondition
            return cls(cond=body, variables=vs)
        raise TypeError(f"not a formula: {f!r}")

    def effect(self, op: Operator, typed: dict[str, Any]) -> Any:
        L = self.L
        items: list[Any] = []
        for e in op.effects:
            lits = [self.atom(a.predicate.name, a.terms, typed) for a in e.add]
            lits += [L.Not(self.atom(a.predicate.name, a.terms, typed)) for a in e.delete]
            if not lits:
                continue
            if e.is_unconditional:
                items.extend(lits)
                continue
            body = lits[0] if len(lits) == 1 else L.And(*lits)
            if e.condition != TRUE:
                body = L.When(self.formula(e.condition, typed, False), body)
            if e.variables:
                body = L.Forall(effect=body, variables=[self.var(v) for v in e.variables])
            items.append(body)
        if op.cost is not None:
            items.append(L.Increase(L.NumericFunction("total-cost"), self.cost(op.cost, typed)))
        return items[0] if len(items) == 1 else L.And(*items)  # no effect: (and)

    def cost(self, cost: Cost, typed: dict[str, Any]) -> Any:
        if isinstance(cost, FunctionTerm):
            return self.function_term(cost, typed)
        return self.L.NumericValue(cost)

    def function_term(self, ft: FunctionTerm, typed: dict[str, Any]) -> Any:
        args = [self.term(t, typed) for t in ft.terms]
        return _library_call(f"{self.where}: function {ft.name!r}", self.L.NumericFunction, ft.name, *args)

    def requirements(self, reqs: Iterable[str]) -> set[Any]:
        known = {f":{r.value}": r for r in self.L.Requirements}
        out = set()
        for r in reqs:
            if r not in known:
                raise PDDLLibUnsupported(f"{self.where}: requirement {r} is not one the pddl library knows "
                                         f"({' '.join(sorted(known))})")
            out.add(known[r])
        return out


def to_pddl_lib(domain: Domain) -> pddl.core.Domain:
    """``domain`` as a ``pddl.core.Domain``; raises ``PDDLLibUnsupported`` for what the library cannot
    express (see the module docstring)."""
    c = _ToLib()
    L = c.L
    c.where = f"domain {domain.name!r}"
    reqs = c.requirements(domain.requirements)
    types: dict[str, str | None] = {}
    for t in domain.types:
        if t.name == OBJECT_TYPE:
            continue
        if len(t.parents) > 1:
            raise PDDLLibUnsupported(f"{c.where}: type {t.name!r} has several parents "
                                     f"({' '.join(t.parents)}); the pddl library gives a type one parent")
        types[t.name] = None if t.parents in ((), (OBJECT_TYPE,)) else t.parents[0]
    constants = [_library_call(f"{c.where}: constant {k.name!r}", L.Constant, k.name, _single_tag(k, "constant"))
                 for k in domain.constants]
    predicates = []
    for p in domain.predicates:
        c.where = f"domain {domain.name!r}, predicate {p.name!r}"
        predicates.append(c.atom(p.name, p.parameters, {v.name: c.var(v) for v in p.parameters}))
    functions = {}
    for f in domain.functions:
        c.where = f"domain {domain.name!r}, function {f.name!r}"
        functions[c.function_term(FunctionTerm(f.name, f.parameters),
                                  {v.name: c.var(v) for v in f.parameters})] = "number"
    derived = []
    for ax in domain.axioms:
        c.where = f"domain {domain.name!r}, axiom for {ax.predicate.name!r}"
        head = {v.name: c.var(v) for v in ax.head_variables}
        derived.append(L.DerivedPredicate(c.atom(ax.predicate.name, ax.head_variables, head),
                                          c.formula(ax.body, head, True)))
    actions = []
    for op in domain.operators:
        c.where = f"domain {domain.name!r}, action {op.name!r}"
        params = [c.var(v) for v in op.parameters]
        typed = {v.name: lv for v, lv in zip(op.parameters, params, strict=True)}
        pre = c.formula(op.precondition, typed, False)  # TRUE is (and): the library cannot check None
        eff = c.effect(op, typed)
        actions.append(_library_call(c.where, L.Action, op.name, params, precondition=pre, effect=eff))
    return _library_call(f"domain {domain.name!r}", L.Domain, domain.name, requirements=reqs, types=types,
                         constants=constants, predicates=predicates, derived_predicates=derived,
                         functions=functions, actions=actions)


def problem_to_pddl_lib(problem: Problem, domain: Domain | None = None) -> pddl.core.Problem:
    """``problem`` as a ``pddl.core.Problem``. With ``domain``, the problem names that domain (as
    ``write_problem`` does); the library object holds only the domain's name either way."""
    c = _ToLib()
    L = c.L
    c.where = f"problem {problem.name!r}"
    reqs = c.requirements(problem.requirements)
    objects = [_library_call(f"{c.where}: object {o.name!r}", L.Constant, o.name, _single_tag(o, "object"))
               for o in problem.objects]
    init: list[Any] = [c.atom(a.predicate.name, a.objects, {}) for a in sort_atoms(problem.init)]
    init += [L.FunctionEqualTo(c.function_term(ft, {}), L.NumericValue(v)) for ft, v in problem.numeric_init]
    c.where = f"problem {problem.name!r}, goal"
    goal = c.formula(problem.goal, {}, False)
    metric = None
    if problem.metric is not None:
        c.where = f"problem {problem.name!r}, metric"
        direction, ft = problem.metric
        expression = c.function_term(ft, {})
        metric = _library_call(c.where, L.Metric, expression, direction)
    domain_name = domain.name if domain is not None else problem.domain_name
    return _library_call(f"problem {problem.name!r}", L.Problem, problem.name, domain_name=domain_name,
                         requirements=reqs or None, objects=objects, init=init, goal=goal, metric=metric)


# -- from the library ------------------------------------------------------------------------------------------

def _name(x: object) -> str:
    return str(x).lower()


def _types_of(tags: Iterable[object]) -> tuple[str, ...]:
    names = sorted({_name(t) for t in tags})
    return tuple(names) if names else (OBJECT_TYPE,)


def _variable(v: Any) -> Variable:
    return Variable("?" + _name(v.name), _types_of(v.type_tags))


def _object(k: Any) -> Object:
    return Object(_name(k.name), _types_of(k.type_tags))


def _sorted_variables(vs: Iterable[Any]) -> tuple[Variable, ...]:
    return tuple(sorted((_variable(v) for v in vs), key=lambda v: v.name))


def _effect_literals(e: Any, L: SimpleNamespace) -> Iterator[Any]:
    """Every literal an effect asserts or retracts (for predicate kinds)."""
    if isinstance(e, L.And):
        for p in e.operands:
            yield from _effect_literals(p, L)
    elif isinstance(e, L.Forall | L.When):
        yield from _effect_literals(e.effect, L)
    elif isinstance(e, L.Not):
        yield e.argument
    elif isinstance(e, L.Predicate):
        yield e


_Clauses = dict[tuple[tuple[Variable, ...], Formula], tuple[dict[Atom, None], dict[Atom, None]]]


class _FromLib:
    """Builds core objects against a vocabulary: predicates, functions and objects by name."""

    def __init__(self, predicates: dict[str, Predicate], objects: dict[str, Object],
                 functions: dict[str, Function]) -> None:
        self.L = _lib()
        self.predicates, self.objects, self.functions = predicates, objects, functions
        self.where = ""

    def fail(self, what: str) -> PDDLLibUnsupported:
        return PDDLLibUnsupported(f"{self.where}: {what}")

    def term(self, t: Any, scope: dict[str, Variable], free_ok: bool) -> Term:
        if isinstance(t, self.L.Variable):
            name = "?" + _name(t.name)
            v = scope.get(name)
            if v is None:
                if not free_ok:
                    raise self.fail(f"undeclared variable {name}: neither a parameter nor quantified")
                v = scope[name] = Variable(name, (OBJECT_TYPE,))  # free in an axiom body: existential
            return v
        o = self.objects.get(_name(t.name))
        if o is None:
            raise self.fail(f"unknown object {_name(t.name)!r}: not a declared constant or object")
        return o

    def predicate(self, p: Any) -> Predicate:
        pred = self.predicates.get(_name(p.name))
        if pred is None:
            raise self.fail(f"unknown predicate {_name(p.name)!r}")
        if pred.arity != len(p.terms):
            raise self.fail(f"predicate {pred.name!r} takes {pred.arity} arguments, got {len(p.terms)}")
        return pred

    def formula(self, f: Any, scope: dict[str, Variable], free_ok: bool = False) -> Formula:
        L = self.L
        if isinstance(f, L.Predicate):
            pred = self.predicate(f)
            terms = tuple(self.term(t, scope, free_ok) for t in f.terms)
            return pred(*terms) if terms else GroundAtom(pred, ())
        if isinstance(f, L.EqualTo):
            return Equals(self.term(f.left, scope, free_ok), self.term(f.right, scope, free_ok))
        if isinstance(f, L.Not):
            return Not(self.formula(f.argument, scope, free_ok))
        if isinstance(f, L.And | L.Or):
            parts = tuple(self.formula(p, scope, free_ok) for p in f.operands)
            return And(parts) if isinstance(f, L.And) else Or(parts)
        if isinstance(f, L.Imply):
            if len(f.operands) != 2:
                raise self.fail(f"'imply' with {len(f.operands)} operands")
            return Imply(self.formula(f.operands[0], scope, free_ok), self.formula(f.operands[1], scope, free_ok))
        if isinstance(f, L.ForallCondition | L.ExistsCondition):
            vs = _sorted_variables(f.variables)
            inner = dict(scope)
            inner.update((v.name, v) for v in vs)
            body = self.formula(f.condition, inner, free_ok)
            return Forall(vs, body) if isinstance(f, L.ForallCondition) else Exists(vs, body)
        if isinstance(f, L.OneOf):
            raise self.fail("'oneof' (non-deterministic) is not supported")
        if isinstance(f, L.FunctionExpression):
            raise self.fail(f"numeric fluents are not supported (only action costs): {f}")
        raise self.fail(f"{type(f).__name__} {f} has no counterpart in the symbolic core")

    def effect(self, e: Any, scope: dict[str, Variable], variables: tuple[Variable, ...], cond: Formula,
               clauses: _Clauses, costs: list[Cost]) -> None:
        """The reader's normal form: one clause per (forall variables, when condition)."""
        L = self.L
        if e is None or (isinstance(e, L.Or) and not e.operands):  # no effect; '()' reads as (or)
            return
        if isinstance(e, L.And):
            for p in e.operands:
                self.effect(p, scope, variables, cond, clauses, costs)
            return
        if isinstance(e, L.Forall):
            vs = _sorted_variables(e.variables)
            inner = dict(scope)
            inner.update((v.name, v) for v in vs)
            self.effect(e.effect, inner, (*variables, *vs), cond, clauses, costs)
            return
        if isinstance(e, L.When):
            c = self.formula(e.condition, scope)
            self.effect(e.effect, scope, variables, c if cond == TRUE else And((cond, c)), clauses, costs)
            return
        if isinstance(e, L.Increase) and isinstance(e.operands[0], L.NumericFunction) \
                and _name(e.operands[0].name) == "total-cost" and not e.operands[0].terms:
            if variables or cond != TRUE:
                raise self.fail("action costs inside 'forall' or 'when' are not supported")
            costs.append(self.cost(e.operands[1], scope))
            return
        if isinstance(e, L.BinaryFunction):
            raise self.fail(f"numeric fluents are not supported (only '(increase (total-cost) ...)' action "
                            f"costs): {e}")
        if isinstance(e, L.OneOf):
            raise self.fail("'oneof' (non-deterministic effects) is not supported")
        negated = isinstance(e, L.Not)
        target = e.argument if negated else e
        if not isinstance(target, L.Predicate):
            raise self.fail(f"{target} is not an effect literal")
        pred = self.predicate(target)
        if pred.kind is PredicateKind.DERIVED:
            raise self.fail(f"derived predicate {pred.name!r} cannot be changed by an action effect")
        atom = Atom(pred, tuple(self.term(t, scope, False) for t in target.terms))
        add, dele = clauses.setdefault((variables, cond), ({}, {}))
        (dele if negated else add)[atom] = None

    def cost(self, value: Any, scope: dict[str, Variable]) -> Cost:
        L = self.L
        if isinstance(value, L.NumericValue):
            if value.value < 0:
                raise self.fail("action costs must not be negative")
            return value.value
        if isinstance(value, L.NumericFunction):
            return self.function_term(value, scope)
        raise self.fail(f"only a number or a function term is supported as an action cost, got {value}")

    def function_term(self, f: Any, scope: dict[str, Variable]) -> FunctionTerm:
        name = _name(f.name)
        fn = self.functions.get(name)
        if fn is None:
            raise self.fail(f"unknown function {name!r}")
        if len(fn.parameters) != len(f.terms):
            raise self.fail(f"function {name!r} takes {len(fn.parameters)} arguments, got {len(f.terms)}")
        return FunctionTerm(name, tuple(self.term(t, scope, False) for t in f.terms))

    def operator(self, a: Any) -> Operator:
        params = tuple(_variable(v) for v in a.parameters)
        scope = {v.name: v for v in params}
        pre = TRUE if a.precondition is None else self.formula(a.precondition, scope)
        clauses: _Clauses = {}
        costs: list[Cost] = []
        self.effect(a.effect, scope, (), TRUE, clauses, costs)
        effects = tuple(EffectClause(tuple(add), tuple(dele), cond, vs)
                        for (vs, cond), (add, dele) in clauses.items() if add or dele)
        cost: Cost | None = None
        if len(costs) == 1:
            cost = costs[0]
        elif costs:
            numbers = [x for x in costs if isinstance(x, int | float)]
            if len(numbers) != len(costs):
                raise self.fail("only one '(increase (total-cost) ...)' per action is supported when the "
                                "cost is a function term")
            cost = sum(numbers)
        return Operator(_name(a.name), params, pre, effects, cost)


def _axiom_key(ax: Axiom) -> tuple[str, str]:
    def flat(x: Any) -> str:
        return x if isinstance(x, str) else "(" + " ".join(flat(y) for y in x) + ")"

    return ax.predicate.name, flat(formula_sx(ax.body))


def from_pddl_lib(domain: pddl.core.Domain) -> Domain:
    """A ``pddl.core.Domain`` as a core ``Domain`` (declarations that the library keeps in sets come
    sorted by name); raises ``PDDLLibUnsupported`` for what the core cannot express."""
    L = _lib()
    name = _name(domain.name)
    where = f"domain {name!r}"
    types: list[Type] = []
    for t, parent in domain.types.items():
        if _name(t) != OBJECT_TYPE:
            types.append(Type(_name(t), (_name(parent),) if parent else (OBJECT_TYPE,)))
    constants = {o.name: o for o in sorted((_object(k) for k in domain.constants), key=lambda o: o.name)}
    functions: dict[str, Function] = {}
    for f, value_type in domain.functions.items():
        fname = _name(f.name)
        if value_type is not None and _name(value_type) != "number":
            raise PDDLLibUnsupported(f"{where}: object fluents are not supported: function {fname!r} has "
                                     f"type {_name(value_type)!r}")
        functions[fname] = Function(fname, tuple(_variable(v) for v in f.terms))
    derived = {_name(dp.predicate.name) for dp in domain.derived_predicates}
    changed = {_name(lit.name) for a in domain.actions for lit in _effect_literals(a.effect, L)}

    def kind(pname: str) -> PredicateKind:
        return (PredicateKind.DERIVED if pname in derived else
                PredicateKind.BASIC if pname in changed else PredicateKind.STATIC)

    predicates: dict[str, Predicate] = {}
    declared = sorted(domain.predicates, key=lambda p: _name(p.name))
    undeclared = [dp.predicate for dp in domain.derived_predicates if dp.predicate.name not in
                  {p.name for p in domain.predicates}]
    for p in (*declared, *sorted(undeclared, key=lambda p: _name(p.name))):
        pname = _name(p.name)
        if pname not in predicates:
            predicates[pname] = Predicate(pname, tuple(_variable(v) for v in p.terms), kind(pname))
    conv = _FromLib(predicates, constants, functions)
    axioms = []
    for dp in domain.derived_predicates:
        pred = predicates[_name(dp.predicate.name)]
        conv.where = f"{where}, axiom for {pred.name!r}"
        head = tuple(_variable(v) for v in dp.predicate.terms)
        body = conv.formula(dp.condition, {v.name: v for v in head}, free_ok=True)
        try:
            axioms.append(Axiom(Atom(pred, head), body))
        except ValueError as e:
            raise conv.fail(str(e)) from None
    operators = []
    for a in sorted(domain.actions, key=lambda a: _name(a.name)):
        conv.where = f"{where}, action {_name(a.name)!r}"
        operators.append(conv.operator(a))
    reqs = tuple(sorted(f":{r.value}" for r in domain.requirements))
    return Domain(name, reqs, tuple(types), tuple(constants.values()), tuple(predicates.values()),
                  tuple(functions.values()), tuple(operators), tuple(sorted(axioms, key=_axiom_key)))


def problem_from_pddl_lib(problem: pddl.core.Problem, domain: Domain) -> Problem:
    """A ``pddl.core.Problem`` as a core ``Problem`` over ``domain`` (predicates, constants and
    functions are resolved against it, as ``parse_problem`` does); objects come sorted by name."""
    L = _lib()
    if not isinstance(domain, Domain):
        raise TypeError(f"problem_from_pddl_lib needs the problem's Domain, got {type(domain).__name__}")
    name = _name(problem.name)
    constants = {c.name: c for c in domain.constants}
    objects: dict[str, Object] = {}
    for o in sorted((_object(k) for k in problem.objects), key=lambda o: o.name):
        c = constants.get(o.name)
        if c is None or c.types == o.types:  # a redeclared constant keeps the constant's type (as the reader)
            objects[o.name] = o
    lookup = dict(constants)
    lookup.update(objects)
    functions = {"total-cost": Function("total-cost")}
    functions.update((f.name, f) for f in domain.functions)
    conv = _FromLib({p.name: p for p in domain.predicates}, lookup, functions)
    conv.where = f"problem {name!r}, init"
    init: set[GroundAtom] = set()
    numeric: list[tuple[FunctionTerm, int | float]] = []
    for fact in problem.init:
        if isinstance(fact, L.Not):
            continue  # closed world
        if isinstance(fact, L.FunctionEqualTo) and isinstance(fact.operands[0], L.NumericFunction) \
                and isinstance(fact.operands[1], L.NumericValue):
            numeric.append((conv.function_term(fact.operands[0], {}), fact.operands[1].value))
            continue
        if not isinstance(fact, L.Predicate):
            raise conv.fail(f"{fact} is not an initial fact the symbolic core can hold")
        atom = conv.formula(fact, {})
        assert isinstance(atom, GroundAtom)
        if atom.predicate.kind is not PredicateKind.DERIVED:  # derived atoms come from the axioms
            init.add(atom)
    numeric.sort(key=lambda nv: (nv[0].name, *(t.name for t in nv[0].terms)))
    conv.where = f"problem {name!r}, goal"
    goal = conv.formula(problem.goal, {})
    metric: tuple[str, FunctionTerm] | None = None
    if problem.metric is not None:
        conv.where = f"problem {name!r}, metric"
        expr = problem.metric.expression
        if not isinstance(expr, L.NumericFunction):
            raise conv.fail(f"only a single function term such as '(total-cost)' is supported as a metric, "
                            f"got {expr}")
        metric = (str(problem.metric.optimization), conv.function_term(expr, {}))
    reqs = tuple(sorted(f":{r.value}" for r in problem.requirements))
    return Problem(name, _name(problem.domain_name), tuple(objects.values()), frozenset(init), goal,
                   tuple(numeric), metric, reqs)


# -- the normal form of a round trip ---------------------------------------------------------------------------

def _sorted_types(types: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(sorted(types)) if len(types) > 1 else types


class _Normal:
    """Rewrites core objects the way a round trip through the library does."""

    def __init__(self, predicates: dict[str, Predicate], objects: dict[str, Object]) -> None:
        self.predicates, self.objects = predicates, objects

    def var(self, v: Variable) -> Variable:
        return Variable(v.name, _sorted_types(v.types))

    def term(self, t: Term) -> Term:
        return self.var(t) if isinstance(t, Variable) else self.objects.get(t.name, t)

    def formula(self, f: Formula) -> Formula:
        if isinstance(f, Atom | GroundAtom):
            terms = tuple(self.term(t) for t in (f.terms if isinstance(f, Atom) else f.objects))
            pred = self.predicates.get(f.predicate.name, f.predicate)
            return pred(*terms) if terms else GroundAtom(pred, ())
        if isinstance(f, Equals):
            return Equals(self.term(f.left), self.term(f.right))
        if isinstance(f, IsOfType):
            return IsOfType(self.term(f.term), f.type_name)
        if isinstance(f, Not):
            return Not(self.formula(f.body))
        if isinstance(f, And | Or):
            cls = type(f)
            flat: dict[Formula, None] = {}
            for p in f.parts:
                q = self.formula(p)
                for r in (q.parts if isinstance(q, cls) else (q,)):
                    flat.setdefault(r, None)
            parts = tuple(flat)
            return parts[0] if len(parts) == 1 else cls(parts)
        if isinstance(f, Imply):
            return Imply(self.formula(f.antecedent), self.formula(f.consequent))
        if isinstance(f, Forall | Exists):
            vs = tuple(sorted((self.var(v) for v in f.variables), key=lambda v: v.name))
            return type(f)(vs, self.formula(f.body))
        raise TypeError(f"not a formula: {f!r}")

    def atom(self, a: Atom) -> Atom:
        return Atom(self.predicates.get(a.predicate.name, a.predicate), tuple(self.term(t) for t in a.terms))

    def operator(self, op: Operator) -> Operator:
        clauses: _Clauses = {}
        for e in op.effects:
            vs = tuple(sorted((self.var(v) for v in e.variables), key=lambda v: v.name))
            add, dele = clauses.setdefault((vs, self.formula(e.condition)), ({}, {}))
            add.update((self.atom(a), None) for a in e.add)
            dele.update((self.atom(a), None) for a in e.delete)
        effects = tuple(EffectClause(tuple(add), tuple(dele), cond, vs)
                        for (vs, cond), (add, dele) in clauses.items() if add or dele)
        cost = op.cost
        if isinstance(cost, FunctionTerm):
            cost = FunctionTerm(cost.name, tuple(self.term(t) for t in cost.terms))
        return Operator(op.name, tuple(self.var(v) for v in op.parameters), self.formula(op.precondition),
                        effects, cost)


def _normal_domain(d: Domain) -> Domain:
    derived = {ax.predicate.name for ax in d.axioms}
    changed = {a.predicate.name for op in d.operators for a in (*op.add_atoms, *op.delete_atoms)}
    predicates: dict[str, Predicate] = {}
    for p in sorted(d.predicates, key=lambda p: p.name):
        k = (PredicateKind.DERIVED if p.name in derived else
             PredicateKind.BASIC if p.name in changed else PredicateKind.STATIC)
        predicates[p.name] = Predicate(p.name, tuple(Variable(v.name, _sorted_types(v.types))
                                                     for v in p.parameters), k)
    objects = {c.name: Object(c.name, _sorted_types(c.types)) for c in sorted(d.constants, key=lambda c: c.name)}
    n = _Normal(predicates, objects)
    # the library keeps derived predicates in a set: an axiom given twice is kept once
    axioms = sorted(dict.fromkeys(Axiom(n.atom(ax.head), n.formula(ax.body)) for ax in d.axioms), key=_axiom_key)
    functions = tuple(Function(f.name, tuple(n.var(v) for v in f.parameters)) for f in d.functions)
    operators = tuple(sorted((n.operator(op) for op in d.operators), key=lambda o: o.name))
    types = tuple(Type(t.name, t.parents) for t in d.types if t.name != OBJECT_TYPE)
    return Domain(d.name, d.requirements, types, tuple(objects.values()), tuple(predicates.values()), functions,
                  operators, tuple(axioms))


def _normal_problem(p: Problem) -> Problem:
    objects = {o.name: Object(o.name, _sorted_types(o.types)) for o in sorted(p.objects, key=lambda o: o.name)}
    n = _Normal({}, {})
    numeric = sorted(((FunctionTerm(ft.name, tuple(n.term(t) for t in ft.terms)), v) for ft, v in p.numeric_init),
                     key=lambda nv: (nv[0].name, *(t.name for t in nv[0].terms)))
    return Problem(p.name, p.domain_name, tuple(objects.values()), p.init, n.formula(p.goal), tuple(numeric),
                   p.metric, tuple(sorted(p.requirements)))


def pddl_lib_normal_form(x: Domain | Problem) -> Domain | Problem:
    """``x`` as a round trip through the library returns it (see the module docstring): for a domain
    ``from_pddl_lib(to_pddl_lib(x))``, for a problem ``problem_from_pddl_lib(problem_to_pddl_lib(x),
    domain)`` with the domain ``x`` was read against. Semantics are unchanged."""
    if isinstance(x, Domain):
        return _normal_domain(x)
    if isinstance(x, Problem):
        return _normal_problem(x)
    raise TypeError(f"pddl_lib_normal_form takes a Domain or a Problem, got {type(x).__name__}")
