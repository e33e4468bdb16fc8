"""Operators (PDDL actions): typed parameters, a precondition formula, effect clauses, a cost."""

from __future__ import annotations

from dataclasses import dataclass

from .formulas import TRUE, Formula
from .predicates import Atom
from .terms import Term, Variable


@dataclass(frozen=True, slots=True)
class FunctionTerm:
    """A numeric fluent term such as ``(road-length ?from ?to)`` or ``(total-cost)``."""

    name: str
    terms: tuple[Term, ...] = ()

    def __str__(self) -> str:
        return "(" + " ".join([self.name, *(t.name for t in self.terms)]) + ")"


@dataclass(frozen=True, slots=True)
class Function:
    """A declared numeric function (only static ones and ``total-cost`` are planned with)."""

    name: str
    parameters: tuple[Variable, ...] = ()


Cost = int | float | FunctionTerm


@dataclass(frozen=True, slots=True)
class EffectClause:
    """``forall variables: when condition: delete, then add``.

    Every PDDL effect normalises into a tuple of clauses; a plain effect is the clause with no
    variables and a true condition. Deletes apply before adds, so an atom both deleted and
    added ends up true (PDDL semantics).
    """

    add: tuple[Atom, ...] = ()
    delete: tuple[Atom, ...] = ()
    condition: Formula = TRUE
    variables: tuple[Variable, ...] = ()

    @property
    def is_unconditional(self) -> bool:
        return not self.variables and self.condition == TRUE


@dataclass(frozen=True, slots=True)
class Operator:
    name: str
    parameters: tuple[Variable, ...] = ()
    precondition: Formula = TRUE
    effects: tuple[EffectClause, ...] = ()
    cost: Cost | None = None

    @property
    def add_atoms(self) -> tuple[Atom, ...]:
        return tuple(a for e in self.effects for a in e.add)

    @property
    def delete_atoms(self) -> tuple[Atom, ...]:
        return tuple(a for e in self.effects for a in e.delete)

    @property
    def is_strips_like(self) -> bool:
        return all(e.is_unconditional for e in self.effects)

    def __str__(self) -> str:
        return f"{self.name}({', '.join(v.name for v in self.parameters)})"
