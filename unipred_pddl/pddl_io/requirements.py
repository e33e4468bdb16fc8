"""Which PDDL requirements a domain needs, from what it uses (for warnings and for writing)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from ..logic import (
    OBJECT_TYPE,
    And,
    Atom,
    Domain,
    Equals,
    Exists,
    Forall,
    Formula,
    GroundAtom,
    Imply,
    IsOfType,
    Not,
    Or,
    Problem,
)

KNOWN = frozenset({
    ":strips", ":typing", ":negative-preconditions", ":disjunctive-preconditions", ":equality",
    ":existential-preconditions", ":universal-preconditions", ":quantified-preconditions",
    ":conditional-effects", ":fluents", ":numeric-fluents", ":object-fluents", ":adl",
    ":durative-actions", ":duration-inequalities", ":continuous-effects", ":derived-predicates",
    ":timed-initial-literals", ":preferences", ":constraints", ":action-costs",
})

# What a requirement implies (PDDL 3.1 BNF); closure is taken by ``implied``.
_IMPLIES: dict[str, tuple[str, ...]] = {
    ":adl": (":strips", ":typing", ":negative-preconditions", ":disjunctive-preconditions",
             ":equality", ":quantified-preconditions", ":conditional-effects"),
    ":quantified-preconditions": (":existential-preconditions", ":universal-preconditions"),
    ":fluents": (":numeric-fluents", ":object-fluents"),
}


def implied(declared: Iterable[str]) -> frozenset[str]:
    """``declared`` and everything it implies."""
    out: set[str] = set()
    todo = list(declared)
    while todo:
        r = todo.pop()
        if r not in out:
            out.add(r)
            todo.extend(_IMPLIES.get(r, ()))
    return frozenset(out)


def _walk(f: Formula) -> Iterator[Formula]:
    yield f
    if isinstance(f, Not):
        yield from _walk(f.body)
    elif isinstance(f, (And, Or)):
        for p in f.parts:
            yield from _walk(p)
    elif isinstance(f, Imply):
        yield from _walk(f.antecedent)
        yield from _walk(f.consequent)
    elif isinstance(f, (Forall, Exists)):
        yield from _walk(f.body)


def formula_needs(f: Formula) -> set[str]:
    """Fine-grained requirements of one formula (no ``:adl`` shorthand)."""
    out: set[str] = set()
    for g in _walk(f):
        if isinstance(g, Not):
            out.add(":negative-preconditions")
        elif isinstance(g, (Or, Imply)):
            out.add(":disjunctive-preconditions")
        elif isinstance(g, Exists):
            out.add(":existential-preconditions")
        elif isinstance(g, Forall):
            out.add(":universal-preconditions")
        elif isinstance(g, Equals):
            out.add(":equality")
        elif isinstance(g, IsOfType):
            out.add(":typing")
        elif isinstance(g, (Atom, GroundAtom)):
            pass
    return out


def domain_needs(domain: Domain) -> set[str]:
    """Fine-grained requirements the domain uses: always ``:strips``, plus what its
    declarations, formulas and effects need."""
    out = {":strips"}
    declared = [c.types for c in domain.constants]
    declared += [v.types for p in domain.predicates for v in p.parameters]
    declared += [v.types for o in domain.operators for v in o.parameters]
    typed = bool(domain.types) or any(t != OBJECT_TYPE for ts in declared for t in ts)
    if typed:
        out.add(":typing")
    for op in domain.operators:
        out |= formula_needs(op.precondition)
        for e in op.effects:
            if e.variables or e.condition != And(()):
                out.add(":conditional-effects")
            out |= formula_needs(e.condition)
        if op.cost is not None:
            out.add(":action-costs")
    for ax in domain.axioms:
        out.add(":derived-predicates")
        out |= formula_needs(ax.body)
    if domain.functions:
        out.add(":action-costs")
    return out


def problem_needs(problem: Problem) -> set[str]:
    out = formula_needs(problem.goal)
    if problem.numeric_init or problem.metric is not None:
        out.add(":action-costs")
    return out
