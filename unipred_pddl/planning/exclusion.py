"""Excluding ground steps from a task: the failure memory of bilevel replanning.

``exclude_steps(task, steps, first_step_only=True)`` returns a task in which each listed ground
step (operator name, object names) cannot be the plan's first step (``first_step_only=False``:
any step), and everything else is exactly as before. For each operator with excluded groundings it
declares a static predicate ``excluded-<operator>`` over the operator's parameters (renamed when
the domain already has that name), lists the excluded groundings in the initial state, and adds to
the operator's precondition ``(not (excluded-<operator> ?params...))`` or, first step only,
``(or (not (at-start)) (not (excluded-<operator> ?params...)))``, where the 0-ary ``at-start`` holds
in the initial state and every operator deletes it. The result is plain PDDL, so the built-in
planner and Fast Downward read it alike, and a plan of the new task is a plan of the old one.

First step only is what replanning needs: a step that could not be refined from *this* state may
well be refinable, and needed, later in the plan (pick the other toy first, then this one).

Steps naming an unknown operator, the wrong number of objects or objects the task does not have
are ignored: they cannot be in any plan of the task anyway.

``exclude_in_local_states(task, failures)`` excludes a ground step at any position of the plan, but
only in states that look, around the step's own objects, like the one it failed in: its *local
state* is the truth value of every dynamic (basic or goal) atom whose arguments are all objects
of the step. A step whose refinement failed in some local state is forbidden wherever that local
state holds again, and allowed once one of those atoms changed (a satellite moved to the target
it should shoot, a toy was put down). The operator's precondition gets
``(not (as-failed-<operator>-<k> ?params...))``, a derived predicate defined by
``(and (failed-<operator>-<k> ?params...) <local literals over ?params>)`` with the static
``failed-<operator>-<k>`` true of the failed grounding only. An operator's precondition can speak
only of atoms over its parameters, so this is the one ground precondition the failure teaches. The
guard is an axiom rather than a negated conjunction in the precondition because Fast Downward's
translator splits a disjunctive precondition into one operator per disjunct: the negated
conjunctions of several failures of one operator would multiply.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace
from itertools import product

from unipred_pddl.logic import (
    And,
    Atom,
    Axiom,
    Domain,
    EffectClause,
    Formula,
    GroundAtom,
    Not,
    Object,
    Operator,
    Or,
    Predicate,
    PredicateKind,
    Task,
)

PREFIX = "excluded-"


def exclude_steps(task: Task, steps: Iterable[tuple[str, tuple[str, ...]]], first_step_only: bool = True) -> Task:
    """``task`` where no ground step of ``steps`` can come first (or, with ``first_step_only``
    False, at all); see the module docstring."""
    domain = task.domain
    objects: dict[str, Object] = {o.name: o for o in task.objects}
    by_op: dict[str, list[tuple[Object, ...]]] = {}
    for name, args in steps:
        if _operator_of(domain, objects, name, args) is None:
            continue
        grounding = tuple(objects[a] for a in args)
        if grounding not in by_op.setdefault(name, []):
            by_op[name].append(grounding)
    if not by_op:
        return task
    taken = {p.name for p in domain.predicates}
    new_predicates: list[Predicate] = []
    facts: set[GroundAtom] = set()
    start: Atom | None = None
    if first_step_only:
        start_pred = Predicate(_fresh("at-start", taken), (), PredicateKind.BASIC)
        taken.add(start_pred.name)
        new_predicates.append(start_pred)
        start = Atom(start_pred, ())
        facts.add(GroundAtom(start_pred, ()))
    operators: list[Operator] = []
    for op in domain.operators:
        groundings = by_op.get(op.name)
        if groundings:
            pred = Predicate(_fresh(PREFIX + op.name, taken), op.parameters, PredicateKind.STATIC)
            taken.add(pred.name)
            new_predicates.append(pred)
            facts.update(GroundAtom(pred, g) for g in groundings)
            guard: Formula = Not(Atom(pred, op.parameters))
            if start is not None:
                guard = Or((Not(start), guard))
            op = replace(op, precondition=And((op.precondition, guard)))
        if start is not None:
            op = replace(op, effects=(*op.effects, EffectClause(delete=(start,))))
        operators.append(op)
    requirements = domain.requirements
    needs = (":disjunctive-preconditions", ":negative-preconditions") if first_step_only \
        else (":negative-preconditions",)
    if ":adl" not in requirements:
        requirements = (*requirements, *(r for r in needs if r not in requirements))
    new_domain = replace(domain, requirements=requirements, predicates=(*domain.predicates, *new_predicates),
                         operators=tuple(operators))
    return Task(new_domain, replace(task.problem, init=task.problem.init | facts))


def exclude_in_local_states(task: Task, failures: Iterable[tuple[str, tuple[str, ...], frozenset[tuple[str, ...]]]]
                            ) -> Task:
    """``task`` where each failure ``(operator, objects, atoms)`` (``atoms``: the keys of the
    atoms true where the step failed) forbids that ground step wherever the step's local state is
    as it was there; see the module docstring."""
    domain = task.domain
    objects: dict[str, Object] = {o.name: o for o in task.objects}
    dynamic = [p for p in domain.predicates if p.kind in (PredicateKind.BASIC, PredicateKind.GOAL)]
    taken = {p.name for p in domain.predicates}
    guards: dict[str, list[Formula]] = {}
    axioms: list[Axiom] = []
    new_predicates: list[Predicate] = []
    facts: set[GroundAtom] = set()
    seen: set[tuple[str, tuple[str, ...], tuple[Formula, ...]]] = set()
    for name, args, holding in failures:
        op = _operator_of(domain, objects, name, args)
        if op is None:
            continue
        literals = tuple(_local_literals(domain, op, args, objects, dynamic, holding))
        if (name, args, literals) in seen:
            continue
        seen.add((name, args, literals))
        k = len(guards.get(name, [])) + 1
        pred = Predicate(_fresh(f"failed-{op.name}-{k}", taken), op.parameters, PredicateKind.STATIC)
        taken.add(pred.name)
        like = Predicate(_fresh(f"as-failed-{op.name}-{k}", taken), op.parameters, PredicateKind.DERIVED)
        taken.add(like.name)
        new_predicates += [pred, like]
        facts.add(GroundAtom(pred, tuple(objects[a] for a in args)))
        axioms.append(Axiom(Atom(like, op.parameters), And((Atom(pred, op.parameters), *literals))))
        guards.setdefault(name, []).append(Not(Atom(like, op.parameters)))
    if not guards:
        return task
    operators = tuple(replace(op, precondition=And((op.precondition, *guards[op.name]))) if op.name in guards
                      else op for op in domain.operators)
    needs = [":derived-predicates", *((":negative-preconditions",) if ":adl" not in domain.requirements else ())]
    requirements = (*domain.requirements, *(r for r in needs if r not in domain.requirements))
    new_domain = replace(domain, requirements=requirements, predicates=(*domain.predicates, *new_predicates),
                         operators=operators, axioms=(*domain.axioms, *axioms))
    return Task(new_domain, replace(task.problem, init=task.problem.init | facts))


def _operator_of(domain: Domain, objects: dict[str, Object], name: str, args: tuple[str, ...]) -> Operator | None:
    """The operator a ground step names, or None when no step of the task can be it (an unknown
    operator, the wrong number of objects, objects the task does not have)."""
    if not domain.has_operator(name):
        return None
    op = domain.operator(name)
    return op if len(args) == len(op.parameters) and all(a in objects for a in args) else None


def _local_literals(domain: Domain, op: Operator, args: tuple[str, ...], objects: dict[str, Object],
                    dynamic: list[Predicate], holding: frozenset[tuple[str, ...]]) -> list[Formula]:
    """The literals over ``op``'s parameters that give, for the grounding ``args``, the truth of
    every dynamic atom over the step's objects in ``holding``'s state (one literal per atom)."""
    hierarchy = domain.hierarchy
    first = {a: i for i, a in reversed(list(enumerate(args)))}  # an object repeated: its first parameter
    names = list(first)
    out: list[Formula] = []
    for pred in dynamic:
        for combo in product(names, repeat=pred.arity):
            fits = all(hierarchy.object_has_type(objects[o], v.types) for o, v in zip(combo, pred.parameters,
                                                                                      strict=True))
            if not fits:
                continue
            atom = Atom(pred, tuple(op.parameters[first[o]] for o in combo))
            out.append(atom if (pred.name, *combo) in holding else Not(atom))
    return out


def _fresh(name: str, taken: set[str]) -> str:
    if name not in taken:
        return name
    i = 2
    while f"{name}-{i}" in taken:
        i += 1
    return f"{name}-{i}"
