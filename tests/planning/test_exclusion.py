"""exclude_steps: a ground step excluded from the first step (or from the whole plan);
exclude_in_local_states: a ground step excluded wherever the atoms over its objects are as they
were where it failed. Both are read alike by the built-in planner and Fast Downward, and every plan
of the new task is a plan of the old one."""

from __future__ import annotations

from pathlib import Path

import pytest

from unipred_pddl.pddl_io import read_task
from unipred_pddl.pddl_io.bench import find_benchmarks
from unipred_pddl.planning import plan
from unipred_pddl.planning.exclusion import exclude_in_local_states, exclude_steps
from unipred_pddl.planning.fd import solve_task
from unipred_pddl.planning.validate import validate_plan

BLOCKS = find_benchmarks() / "strips" / "blocks"


@pytest.fixture(scope="module")
def task():
    return read_task(BLOCKS / "domain.pddl", BLOCKS / "probBLOCKS-4-0.pddl")


def _steps(result) -> list[tuple[str, tuple[str, ...]]]:
    return [(s.operator, tuple(s.objects)) for s in result.plan]


def _applicable_first_steps(task) -> list[tuple[str, tuple[str, ...]]]:
    from unipred_pddl.planning import ground

    gt = ground(task)
    return [(op.name, op.objects) for op in gt.operators if op.applicable(gt.init)]


def test_an_excluded_first_step_is_not_first_and_the_plan_is_valid_for_the_original(task) -> None:
    first = _steps(plan(task))[0]
    excluded = exclude_steps(task, [first])
    for steps in (_steps(plan(excluded)), [(n, tuple(o)) for n, o in solve_task(excluded, timeout=30).plan]):
        assert steps[0] != first
        assert validate_plan(task, steps).valid


def test_excluding_every_first_step_leaves_no_plan_but_later_uses_stay_allowed(task) -> None:
    firsts = _applicable_first_steps(task)
    assert plan(exclude_steps(task, firsts)).status == "unsolvable"
    assert not solve_task(exclude_steps(task, firsts), timeout=30).solved
    # excluded from the first step only: the original plan's first step may still come later
    first = _steps(plan(task))[0]
    later = _steps(plan(exclude_steps(task, [first])))
    assert validate_plan(task, later).valid


def test_excluded_everywhere_the_step_never_appears(task) -> None:
    original = _steps(plan(task))
    planned = 0
    for step in original:
        res = plan(exclude_steps(task, [step], first_step_only=False))
        if res.status == "unsolvable":  # the step is needed: every plan of the task uses it
            continue
        planned += 1
        assert step not in _steps(res) and validate_plan(task, _steps(res)).valid
    assert planned >= 1


def test_unknown_steps_change_nothing(task) -> None:
    assert exclude_steps(task, [("fly", ("a",)), ("pick-up", ("nothing",)), ("pick-up", ("a", "b"))]) is task


def test_names_taken_by_the_domain_are_not_reused(task, tmp_path: Path) -> None:
    from unipred_pddl.pddl_io import write_domain

    first = _steps(plan(task))[0]
    once = exclude_steps(task, [first])
    twice = exclude_steps(once, [first])
    names = [p.name for p in twice.domain.predicates]
    assert len(names) == len(set(names)) and "at-start-2" in names
    assert validate_plan(task, _steps(plan(twice))).valid
    (tmp_path / "d.pddl").write_text(write_domain(twice.domain))


def _local_states_where_taken(task, steps, step) -> list[frozenset[tuple[str, ...]]]:
    """The true dynamic atoms over ``step``'s objects in each state of ``steps`` where it is taken."""
    from unipred_pddl.logic import PredicateKind
    from unipred_pddl.planning import ground

    gt = ground(task)
    dynamic = {p.name for p in task.domain.predicates if p.kind in (PredicateKind.BASIC, PredicateKind.GOAL)}
    index = {(op.name, tuple(op.objects)): op for op in gt.operators}
    s, out = gt.init, []
    for st in steps:
        if st == step:
            out.append(frozenset(k for k, i in gt.atom_index.items() if (s >> i) & 1 and k[0] in dynamic
                                 and set(k[1:]) <= set(step[1])))
        s = gt.successor(s, index[st])
    return out


def _init_keys(task) -> frozenset[tuple[str, ...]]:
    return frozenset(a.key for a in task.problem.init)


def test_a_step_that_failed_in_a_local_state_is_never_taken_in_it_again(task) -> None:
    original = _steps(plan(task))
    assert original
    checked = 0
    for step in original:
        failed_local = _local_states_where_taken(task, original, step)[0]
        # the failure as seen where the original plan takes the step
        before = original[:original.index(step)]
        holding = _state_keys_after(task, before)
        excluded = exclude_in_local_states(task, [(step[0], step[1], holding)])
        res = plan(excluded)
        fd = solve_task(excluded, timeout=30)
        assert (res.status == "unsolvable") == (not fd.solved)
        if not res.solved:
            continue
        checked += 1
        for steps in (_steps(res), [(n, tuple(o)) for n, o in fd.plan]):
            assert validate_plan(task, steps).valid
            assert failed_local not in _local_states_where_taken(task, steps, step)
    assert checked >= 1


def _state_keys_after(task, steps) -> frozenset[tuple[str, ...]]:
    from unipred_pddl.planning import ground

    gt = ground(task)
    index = {(op.name, tuple(op.objects)): op for op in gt.operators}
    s = gt.init
    for st in steps:
        s = gt.successor(s, index[st])
    return frozenset(k for k, i in gt.atom_index.items() if (s >> i) & 1)


def test_a_local_state_that_never_recurs_forbids_nothing(task) -> None:
    step = _steps(plan(task))[0]
    # the step's objects as no reachable state has them: a block on itself
    impossible = _init_keys(task) | {("on", step[1][0], step[1][0])}
    res = plan(exclude_in_local_states(task, [(step[0], step[1], impossible)]))
    assert res.solved and _steps(res)[0] == step


def test_unknown_failures_change_nothing(task) -> None:
    init = _init_keys(task)
    assert exclude_in_local_states(task, [("fly", ("a",), init), ("pick-up", ("nothing",), init),
                                          ("pick-up", ("a", "b"), init)]) is task


def test_many_failures_of_one_operator_stay_one_guard_each_for_fast_downward(task) -> None:
    # each failure is one negated derived atom in the precondition, not a negated conjunction that
    # Fast Downward's translator would split into one operator per disjunct (multiplying per failure)
    from unipred_pddl.logic import Atom, Not, PredicateKind

    original = _steps(plan(task))
    failures = [(st[0], st[1], _state_keys_after(task, original[:i])) for i, st in enumerate(original)
                if st[0] == original[0][0]]
    assert len(failures) >= 2
    excluded = exclude_in_local_states(task, failures)
    op = excluded.domain.operator(original[0][0])
    guards = [p for p in op.precondition.parts if isinstance(p, Not) and isinstance(p.body, Atom)
              and p.body.predicate.kind == PredicateKind.DERIVED]
    # one guard per ground step and local state (the atoms over the step's objects)
    local = {(n, a, frozenset(k for k in h if set(k[1:]) <= set(a))) for n, a, h in failures}
    assert len(guards) == len(local) >= 2
    fd = solve_task(excluded, timeout=30)
    ours = plan(excluded)
    assert fd.solved == ours.solved
    if fd.solved:
        assert validate_plan(task, [(n, tuple(o)) for n, o in fd.plan]).valid
