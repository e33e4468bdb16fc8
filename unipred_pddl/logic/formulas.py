"""First-order formulas over atoms: the language of preconditions, goals and axiom bodies.

A ``GroundAtom`` is a closed formula too (so nullary ``p()`` works everywhere).

``And(())`` is true and ``Or(())`` is false. Formulas are immutable and hashable.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from itertools import product

from .predicates import Atom, GroundAtom, Predicate
from .terms import Object, Term, TypeHierarchy, Variable


@dataclass(frozen=True, slots=True)
class Equals:
    left: Term
    right: Term


@dataclass(frozen=True, slots=True)
class IsOfType:
    """PDDL's use of a type name as a unary predicate, e.g. ``(typeA ?x)``."""

    term: Term
    type_name: str


@dataclass(frozen=True, slots=True)
class Not:
    body: Formula


@dataclass(frozen=True, slots=True)
class And:
    parts: tuple[Formula, ...] = ()


@dataclass(frozen=True, slots=True)
class Or:
    parts: tuple[Formula, ...] = ()


@dataclass(frozen=True, slots=True)
class Imply:
    antecedent: Formula
    consequent: Formula


@dataclass(frozen=True, slots=True)
class Forall:
    variables: tuple[Variable, ...]
    body: Formula


@dataclass(frozen=True, slots=True)
class Exists:
    variables: tuple[Variable, ...]
    body: Formula


Formula = Atom | GroundAtom | Equals | IsOfType | Not | And | Or | Imply | Forall | Exists
TRUE = And(())
FALSE = Or(())


def conjunction(parts: Iterable[Formula]) -> Formula:
    """An ``And`` with nested ands flattened; a single part is returned as it is."""
    flat: list[Formula] = []
    for p in parts:
        if isinstance(p, And):
            flat.extend(p.parts)
        else:
            flat.append(p)
    return flat[0] if len(flat) == 1 else And(tuple(flat))


def _terms_of(f: Formula) -> tuple[Term, ...]:
    if isinstance(f, Atom):
        return f.terms
    if isinstance(f, GroundAtom):
        return f.objects
    if isinstance(f, Equals):
        return (f.left, f.right)
    if isinstance(f, IsOfType):
        return (f.term,)
    return ()


def free_variables(f: Formula) -> frozenset[Variable]:
    if isinstance(f, (Atom, GroundAtom, Equals, IsOfType)):
        return frozenset(t for t in _terms_of(f) if isinstance(t, Variable))
    if isinstance(f, Not):
        return free_variables(f.body)
    if isinstance(f, (And, Or)):
        out: frozenset[Variable] = frozenset()
        for p in f.parts:
            out |= free_variables(p)
        return out
    if isinstance(f, Imply):
        return free_variables(f.antecedent) | free_variables(f.consequent)
    if isinstance(f, (Forall, Exists)):
        return free_variables(f.body) - frozenset(f.variables)
    raise TypeError(f"not a formula: {f!r}")


def substitute(f: Formula, mapping: Mapping[Variable, Term]) -> Formula:
    """Replace free variables; bound variables shadow the mapping."""
    if not mapping or isinstance(f, GroundAtom):
        return f

    def sub(t: Term) -> Term:
        return mapping.get(t, t) if isinstance(t, Variable) else t

    if isinstance(f, Atom):
        return Atom(f.predicate, tuple(sub(t) for t in f.terms))
    if isinstance(f, Equals):
        return Equals(sub(f.left), sub(f.right))
    if isinstance(f, IsOfType):
        return IsOfType(sub(f.term), f.type_name)
    if isinstance(f, Not):
        return Not(substitute(f.body, mapping))
    if isinstance(f, And):
        return And(tuple(substitute(p, mapping) for p in f.parts))
    if isinstance(f, Or):
        return Or(tuple(substitute(p, mapping) for p in f.parts))
    if isinstance(f, Imply):
        return Imply(substitute(f.antecedent, mapping), substitute(f.consequent, mapping))
    if isinstance(f, (Forall, Exists)):
        inner = {k: v for k, v in mapping.items() if k not in f.variables}
        return type(f)(f.variables, substitute(f.body, inner))
    raise TypeError(f"not a formula: {f!r}")


def atoms_with_polarity(f: Formula, positive: bool = True) -> Iterator[tuple[Atom, bool]]:
    """Every atom occurrence with its polarity (False under an odd number of negations)."""
    if isinstance(f, Atom):
        yield f, positive
    elif isinstance(f, GroundAtom):
        yield Atom(f.predicate, f.objects), positive
    elif isinstance(f, Not):
        yield from atoms_with_polarity(f.body, not positive)
    elif isinstance(f, (And, Or)):
        for p in f.parts:
            yield from atoms_with_polarity(p, positive)
    elif isinstance(f, Imply):
        yield from atoms_with_polarity(f.antecedent, not positive)
        yield from atoms_with_polarity(f.consequent, positive)
    elif isinstance(f, (Forall, Exists)):
        yield from atoms_with_polarity(f.body, positive)


def predicates_in(f: Formula) -> frozenset[Predicate]:
    return frozenset(a.predicate for a, _ in atoms_with_polarity(f))


def to_nnf(f: Formula, negate: bool = False) -> Formula:
    """Negation normal form: ``Not`` only directly above atoms, equalities and type tests."""
    if isinstance(f, (Atom, GroundAtom, Equals, IsOfType)):
        return Not(f) if negate else f
    if isinstance(f, Not):
        return to_nnf(f.body, not negate)
    if isinstance(f, And):
        parts = tuple(to_nnf(p, negate) for p in f.parts)
        return Or(parts) if negate else And(parts)
    if isinstance(f, Or):
        parts = tuple(to_nnf(p, negate) for p in f.parts)
        return And(parts) if negate else Or(parts)
    if isinstance(f, Imply):
        return to_nnf(Or((Not(f.antecedent), f.consequent)), negate)
    if isinstance(f, Forall):
        body = to_nnf(f.body, negate)
        return Exists(f.variables, body) if negate else Forall(f.variables, body)
    if isinstance(f, Exists):
        body = to_nnf(f.body, negate)
        return Forall(f.variables, body) if negate else Exists(f.variables, body)
    raise TypeError(f"not a formula: {f!r}")


class Universe:
    """The objects of a task by type, for quantifier and parameter enumeration."""

    def __init__(self, objects: Iterable[Object], hierarchy: TypeHierarchy) -> None:
        self.objects = tuple(dict.fromkeys(objects))
        self.hierarchy = hierarchy
        self._by_types: dict[tuple[str, ...], tuple[Object, ...]] = {}

    def of_types(self, types: tuple[str, ...]) -> tuple[Object, ...]:
        got = self._by_types.get(types)
        if got is None:
            got = tuple(o for o in self.objects if self.hierarchy.object_has_type(o, types))
            self._by_types[types] = got
        return got

    def bindings(self, variables: tuple[Variable, ...]) -> Iterator[dict[Variable, Object]]:
        domains = [self.of_types(v.types) for v in variables]
        for combo in product(*domains):
            yield dict(zip(variables, combo, strict=True))


def evaluate(
    f: Formula,
    holds: Callable[[GroundAtom], bool] | frozenset[GroundAtom] | set[GroundAtom],
    universe: Universe,
    binding: Mapping[Variable, Object] | None = None,
) -> bool:
    """Reference (lifted) evaluation of ``f`` in a state; used by validation and tests.

    ``holds`` is either the set of true atoms or a membership function.
    """
    test = holds.__contains__ if isinstance(holds, (set, frozenset)) else holds
    env: dict[Variable, Object] = dict(binding or {})

    def val(t: Term) -> Object:
        if isinstance(t, Variable):
            try:
                return env[t]
            except KeyError:
                raise ValueError(f"unbound variable {t.name}") from None
        return t

    def ev(g: Formula) -> bool:
        if isinstance(g, Atom):
            return test(GroundAtom(g.predicate, tuple(val(t) for t in g.terms)))
        if isinstance(g, GroundAtom):
            return test(g)
        if isinstance(g, Equals):
            return val(g.left) == val(g.right)
        if isinstance(g, IsOfType):
            return universe.hierarchy.object_has_type(val(g.term), (g.type_name,))
        if isinstance(g, Not):
            return not ev(g.body)
        if isinstance(g, And):
            return all(ev(p) for p in g.parts)
        if isinstance(g, Or):
            return any(ev(p) for p in g.parts)
        if isinstance(g, Imply):
            return (not ev(g.antecedent)) or ev(g.consequent)
        if isinstance(g, (Forall, Exists)):
            want_all = isinstance(g, Forall)
            saved = {v: env[v] for v in g.variables if v in env}
            try:
                for b in universe.bindings(g.variables):
                    env.update(b)
                    if ev(g.body) != want_all:
                        return not want_all
                return want_all
            finally:
                for v in g.variables:
                    env.pop(v, None)
                env.update(saved)
        raise TypeError(f"not a formula: {g!r}")

    return ev(f)
