"""Plan files: Fast Downward's reference plans and the validation cases parse against their tasks."""

from __future__ import annotations

import csv
import warnings

import pytest

try:
    from conftest import BENCH, PAIRS
except ImportError:  # pragma: no cover - when tests/ is a package
    from tests.conftest import BENCH, PAIRS

from unipred_pddl.logic import FunctionTerm, Object, Operator, Task
from unipred_pddl.pddl_io import PDDLError, read_plan, read_task

WITH_PLAN = [p for p in PAIRS if p.fd_plan_path is not None]


def _task(domain, problem) -> Task:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_task(domain, problem)


def _cost(task: Task, steps: list[tuple[Operator, tuple[Object, ...]]]) -> float:
    """Plan cost as Fast Downward counts it: unit cost without action costs, else the sum of
    the operators' costs (a function term is looked up in the problem's numeric init)."""
    if not task.domain.uses_action_costs:
        return len(steps)
    total = 0.0
    for op, objs in steps:
        c = op.cost
        if isinstance(c, FunctionTerm):
            binding = dict(zip(op.parameters, objs, strict=True))
            c = task.problem.numeric_values[FunctionTerm(c.name, tuple(binding.get(t, t) for t in c.terms))]
        total += c or 0
    return total


def test_there_are_reference_plans() -> None:
    assert len(WITH_PLAN) >= 90


@pytest.mark.parametrize("pair", WITH_PLAN, ids=lambda p: p.id)
def test_fd_reference_plan_parses_with_the_recorded_cost(pair) -> None:
    task = _task(pair.domain_path, pair.problem_path)
    steps = read_plan(pair.fd_plan_path, task)
    assert steps
    assert pair.plan_cost is not None and _cost(task, steps) == pair.plan_cost


def _cases() -> list[dict[str, str]]:
    with open(BENCH / "validation" / "CASES.tsv", newline="") as f:
        return list(csv.DictReader(f, delimiter="\t"))


@pytest.mark.parametrize("case", _cases(), ids=lambda c: c["domain"] + "|" + c["problem"])
def test_validation_case_files_parse(case: dict[str, str]) -> None:
    root = BENCH / "validation"
    if "drone" in case["domain"]:  # numeric fluents: a located "not supported"
        with pytest.raises(PDDLError, match="numeric fluents are not supported") as e:
            _task(root / case["domain"], root / case["problem"])
        assert e.value.file.endswith("domain.pddl") and e.value.line > 1
        return
    task = _task(root / case["domain"], root / case["problem"])
    if case["plan"] != "-":
        steps = read_plan(root / case["plan"], task)
        assert steps and all(len(objs) == len(op.parameters) for op, objs in steps)
