"""Inlining derived predicates into the formulas that use them.

For planners without axioms (unified-planning 1.3.0 has none), a derived atom is replaced by
the disjunction of its axiom bodies, with head variables substituted and the extra body
variables existentially quantified (renamed apart so they cannot capture outer variables).
Only non-recursive axioms can be inlined; recursive ones raise ``RecursiveAxiomsError``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace
from itertools import count

from ..errors import InputError
from .axioms import Axiom
from .domain import Domain, Problem
from .formulas import (
    And,
    Equals,
    Exists,
    Forall,
    Formula,
    Imply,
    IsOfType,
    Not,
    Or,
    substitute,
)
from .predicates import Atom, GroundAtom, Predicate
from .terms import Term, Variable


class RecursiveAxiomsError(InputError, ValueError):
    """Recursive derived predicates, which have no finite inlined form: the domain needs a planner
    with axiom support."""

    def __init__(self, cycle: list[str]) -> None:
        self.cycle = cycle
        super().__init__(
            "recursive derived predicates cannot be inlined: " + " -> ".join(cycle)
            + " (use a planner with axiom support: the built-in planners or Fast Downward)"
        )


def inline_derived(formula: Formula, axioms: Iterable[Axiom]) -> Formula:
    by_pred: dict[Predicate, list[Axiom]] = {}
    for ax in axioms:
        by_pred.setdefault(ax.predicate, []).append(ax)
    fresh = count()
    return _inline(formula, by_pred, (), fresh)


def _inline(f: Formula, by_pred: Mapping[Predicate, list[Axiom]], stack: tuple[str, ...],
            fresh: count) -> Formula:
    if isinstance(f, GroundAtom):
        f = Atom(f.predicate, f.objects)
    if isinstance(f, Atom):
        axs = by_pred.get(f.predicate)
        if not axs:
            return f
        if f.predicate.name in stack:
            raise RecursiveAxiomsError([*stack[stack.index(f.predicate.name):], f.predicate.name])
        inner_stack = (*stack, f.predicate.name)
        options: list[Formula] = []
        for ax in axs:
            mapping: dict[Variable, Term] = dict(zip(ax.head_variables, f.terms, strict=True))
            extra = ax.free_body_variables
            renamed = tuple(Variable(f"{v.name}_{next(fresh)}", v.types) for v in extra)
            mapping.update(zip(extra, renamed, strict=True))
            body = _rename_bound(ax.body, fresh)
            body = substitute(body, mapping)
            body = _inline(body, by_pred, inner_stack, fresh)
            options.append(Exists(renamed, body) if renamed else body)
        return options[0] if len(options) == 1 else Or(tuple(options))
    if isinstance(f, (Equals, IsOfType)):
        return f
    if isinstance(f, Not):
        return Not(_inline(f.body, by_pred, stack, fresh))
    if isinstance(f, And):
        return And(tuple(_inline(p, by_pred, stack, fresh) for p in f.parts))
    if isinstance(f, Or):
        return Or(tuple(_inline(p, by_pred, stack, fresh) for p in f.parts))
    if isinstance(f, Imply):
        return Imply(_inline(f.antecedent, by_pred, stack, fresh),
                     _inline(f.consequent, by_pred, stack, fresh))
    if isinstance(f, (Forall, Exists)):
        return type(f)(f.variables, _inline(f.body, by_pred, stack, fresh))
    raise TypeError(f"not a formula: {f!r}")


def _rename_bound(f: Formula, fresh: count) -> Formula:
    """Give quantified variables fresh names, so an inlined body cannot capture outer ones."""
    if isinstance(f, (Forall, Exists)):
        new = tuple(Variable(f"{v.name}_{next(fresh)}", v.types) for v in f.variables)
        body = substitute(f.body, dict(zip(f.variables, new, strict=True)))
        return type(f)(new, _rename_bound(body, fresh))
    if isinstance(f, Not):
        return Not(_rename_bound(f.body, fresh))
    if isinstance(f, (And, Or)):
        return type(f)(tuple(_rename_bound(p, fresh) for p in f.parts))
    if isinstance(f, Imply):
        return Imply(_rename_bound(f.antecedent, fresh), _rename_bound(f.consequent, fresh))
    return f


def check_not_recursive(axioms: Iterable[Axiom]) -> None:
    """Raise ``RecursiveAxiomsError`` (naming the cycle) if any derived predicate depends on itself,
    whether or not an operator or goal uses it."""
    axioms = tuple(axioms)
    for ax in axioms:
        inline_derived(Atom(ax.predicate, ax.head_variables), axioms)


def domain_without_axioms(domain: Domain) -> Domain:
    """``domain`` with its derived predicates compiled away: every derived atom in a precondition or
    effect condition replaced by its inlined definition (:func:`inline_derived`), the axioms and the
    derived predicates dropped, and ``:derived-predicates`` removed from the requirements (the
    writer adds the finer ones the inlined formulas need, e.g. ``:existential-preconditions``).
    Recursive axioms raise ``RecursiveAxiomsError``. The result has the same plans as ``domain``."""
    if not domain.axioms:
        return domain
    check_not_recursive(domain.axioms)
    derived = {ax.predicate for ax in domain.axioms}

    def inlined(f: Formula) -> Formula:
        return inline_derived(f, domain.axioms)

    operators = tuple(
        replace(op, precondition=inlined(op.precondition),
                effects=tuple(replace(e, condition=inlined(e.condition)) for e in op.effects))
        for op in domain.operators)
    return replace(domain, operators=operators, axioms=(),
                   predicates=tuple(p for p in domain.predicates if p not in derived),
                   requirements=tuple(r for r in domain.requirements if r != ":derived-predicates"))


def problem_without_axioms(problem: Problem, domain: Domain) -> Problem:
    """``problem`` for :func:`domain_without_axioms` of ``domain``: the goal inlined and any derived
    atoms left out of the initial state (they are defined, not stated)."""
    if not domain.axioms:
        return problem
    derived = {ax.predicate for ax in domain.axioms}
    return replace(problem, goal=inline_derived(problem.goal, domain.axioms),
                   init=frozenset(a for a in problem.init if a.predicate not in derived))
