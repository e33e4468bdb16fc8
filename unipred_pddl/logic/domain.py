"""Domains, problems and tasks (a domain paired with a problem)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

from .axioms import Axiom, stratify
from .formulas import TRUE, Formula, Universe
from .operators import Function, FunctionTerm, Operator
from .predicates import GroundAtom, Predicate, PredicateKind
from .terms import Object, Type, TypeHierarchy


@dataclass(frozen=True)
class Domain:
    name: str
    requirements: tuple[str, ...] = ()
    types: tuple[Type, ...] = ()
    constants: tuple[Object, ...] = ()
    predicates: tuple[Predicate, ...] = ()
    functions: tuple[Function, ...] = ()
    operators: tuple[Operator, ...] = ()
    axioms: tuple[Axiom, ...] = ()

    @cached_property
    def hierarchy(self) -> TypeHierarchy:
        return TypeHierarchy(self.types)

    @cached_property
    def _predicates_by_name(self) -> dict[str, Predicate]:
        return {p.name: p for p in self.predicates}

    @cached_property
    def _operators_by_name(self) -> dict[str, Operator]:
        return {o.name: o for o in self.operators}

    def predicate(self, name: str) -> Predicate:
        return self._predicates_by_name[name]

    def operator(self, name: str) -> Operator:
        return self._operators_by_name[name]

    def has_predicate(self, name: str) -> bool:
        return name in self._predicates_by_name

    def has_operator(self, name: str) -> bool:
        return name in self._operators_by_name

    def predicates_of_kind(self, *kinds: PredicateKind) -> tuple[Predicate, ...]:
        return tuple(p for p in self.predicates if p.kind in kinds)

    @cached_property
    def strata(self) -> list[list[Predicate]]:
        """Derived predicates by stratum; raises ``UnstratifiableAxiomsError``."""
        return stratify(self.axioms)

    @property
    def uses_action_costs(self) -> bool:
        return any(op.cost is not None for op in self.operators)


@dataclass(frozen=True)
class Problem:
    name: str
    domain_name: str
    objects: tuple[Object, ...] = ()
    init: frozenset[GroundAtom] = frozenset()
    goal: Formula = TRUE
    numeric_init: tuple[tuple[FunctionTerm, float], ...] = ()
    metric: tuple[str, FunctionTerm] | None = None  # e.g. ("minimize", FunctionTerm("total-cost"))
    requirements: tuple[str, ...] = field(default=())

    @cached_property
    def numeric_values(self) -> Mapping[FunctionTerm, float]:
        return dict(self.numeric_init)


@dataclass(frozen=True)
class Task:
    """A domain and one of its problems: what planners and validators take."""

    domain: Domain
    problem: Problem

    @cached_property
    def objects(self) -> tuple[Object, ...]:
        """Domain constants then problem objects; a problem object redeclaring a constant wins
        on type and is listed once (Fast Downward accepts such redeclarations)."""
        merged: dict[str, Object] = {c.name: c for c in self.domain.constants}
        for o in self.problem.objects:
            merged[o.name] = o
        return tuple(merged.values())

    @cached_property
    def universe(self) -> Universe:
        return Universe(self.objects, self.domain.hierarchy)

    @property
    def init(self) -> frozenset[GroundAtom]:
        return self.problem.init

    @property
    def goal(self) -> Formula:
        return self.problem.goal
