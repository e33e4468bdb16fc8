"""exclude_steps: a ground step excluded from the first step (or from the whole plan), read alike
by the built-in planner and Fast Downward; every plan of the new task is a plan of the old one."""

from __future__ import annotations

from pathlib import Path

import pytest

from unipred_pddl.pddl_io import read_task
from unipred_pddl.pddl_io.bench import find_benchmarks
from unipred_pddl.planning import plan
from unipred_pddl.planning.exclusion import exclude_steps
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
