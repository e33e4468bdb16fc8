"""Predicates and atoms.

A predicate's ``kind`` says where its truth comes from:

- ``static``: never changed by any operator (given; e.g. type-like relations);
- ``goal``: given with a classifier and used in goals (the method receives these);
- ``basic``: a dynamic predicate changed by operator effects (in learning: an invented,
  classifier-grounded predicate);
- ``derived``: defined by axioms over other predicates, recomputed in every state.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

from .terms import Object, Term, Variable


class PredicateKind(StrEnum):
    STATIC = "static"
    GOAL = "goal"
    BASIC = "basic"
    DERIVED = "derived"


@dataclass(frozen=True, slots=True)
class Predicate:
    name: str
    parameters: tuple[Variable, ...] = ()
    kind: PredicateKind = PredicateKind.BASIC

    @property
    def arity(self) -> int:
        return len(self.parameters)

    @property
    def types(self) -> tuple[tuple[str, ...], ...]:
        return tuple(v.types for v in self.parameters)

    @property
    def is_derived(self) -> bool:
        return self.kind is PredicateKind.DERIVED

    def with_kind(self, kind: PredicateKind) -> Predicate:
        return Predicate(self.name, self.parameters, kind)

    def __call__(self, *terms: Term) -> Atom | GroundAtom:
        """``p(a, b)`` builds a ground atom when all terms are objects, else a lifted atom
        (a nullary ``p()`` gives a ground atom; ``Atom(p, ())`` is its lifted form)."""
        if len(terms) == 1 and isinstance(terms[0], (list, tuple)):
            terms = tuple(terms[0])
        objects = tuple(t for t in terms if isinstance(t, Object))
        if len(objects) == len(terms):
            return GroundAtom(self, objects)
        return Atom(self, tuple(terms))

    def __str__(self) -> str:
        return self.name

    def __repr__(self) -> str:
        args = " ".join(repr(v) for v in self.parameters)
        return f"Predicate({self.name} {args}; {self.kind.value})"


@dataclass(frozen=True, slots=True)
class Atom:
    """A lifted atom: a predicate over variables and/or constants (also a formula)."""

    predicate: Predicate
    terms: tuple[Term, ...]

    def __post_init__(self) -> None:
        if len(self.terms) != self.predicate.arity:
            raise ValueError(
                f"{self.predicate.name} takes {self.predicate.arity} arguments, got {len(self.terms)}"
            )

    def ground(self, binding: dict[Variable, Object]) -> GroundAtom:
        return GroundAtom(
            self.predicate,
            tuple(binding[t] if isinstance(t, Variable) else t for t in self.terms),
        )

    def __str__(self) -> str:
        return "(" + " ".join([self.predicate.name, *(t.name for t in self.terms)]) + ")"


@dataclass(frozen=True, slots=True, order=False)
class GroundAtom:
    predicate: Predicate
    objects: tuple[Object, ...]

    def __post_init__(self) -> None:
        if len(self.objects) != self.predicate.arity:
            raise ValueError(
                f"{self.predicate.name} takes {self.predicate.arity} arguments, got {len(self.objects)}"
            )

    @property
    def key(self) -> tuple[str, ...]:
        """Name-only identity, e.g. for sorting and for matching atoms across domains."""
        return (self.predicate.name, *(o.name for o in self.objects))

    def lift(self, mapping: dict[Object, Variable]) -> Atom:
        return Atom(self.predicate, tuple(mapping.get(o, o) for o in self.objects))

    def __lt__(self, other: GroundAtom) -> bool:
        return self.key < other.key

    def __str__(self) -> str:
        return "(" + " ".join(self.key) + ")"


def sort_atoms(atoms: Sequence[GroundAtom] | set[GroundAtom] | frozenset[GroundAtom]) -> list[GroundAtom]:
    return sorted(atoms, key=lambda a: a.key)
