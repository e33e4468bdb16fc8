"""unified-planning bridge: derived predicates inlined, solved by UP's Fast Downward engine."""

from __future__ import annotations

from pathlib import Path

import pytest

from unipred_pddl.logic.inline import RecursiveAxiomsError
from unipred_pddl.pddl_io import read_task
from unipred_pddl.pddl_io.bench import find_benchmarks
from unipred_pddl.planning.up_bridge import solve_with_up, to_up_problem
from unipred_pddl.planning.validate import validate_plan

REPO = Path(__file__).resolve().parents[2]
TC = REPO / "domains_pddl" / "table_clean"
BENCH = find_benchmarks()


def test_up_problem_has_no_derived_fluents_and_keeps_the_rest() -> None:
    task = read_task(TC / "oracle.pddl", TC / "problems" / "train-2toys.pddl")
    prob = to_up_problem(task)
    names = {f.name for f in prob.fluents}
    assert "table-clear" not in names and "box-away" not in names
    assert {"on-table", "near", "in-box", "clean"} <= names
    assert len(prob.actions) == len(task.domain.operators)
    assert len(prob.all_objects) == len(task.objects)


@pytest.mark.parametrize("folder,domain,problem", [
    ("table_clean", "oracle.pddl", "problems/test-3toys-holding-towel.pddl"),
    ("bench:adl/miconic-fulladl", "domain.pddl", "f1-0.pddl"),  # quantifiers, conditional effects
    ("bench:derived/philosophers", "domain.pddl", "p01-phil2.pddl"),  # non-recursive axioms
    ("bench:strips/sokoban-opt08-strips", "domain.pddl", "p01.pddl"),  # action costs
])
def test_up_fast_downward_plans_validate(folder: str, domain: str, problem: str) -> None:
    base = BENCH / folder[6:] if folder.startswith("bench:") else REPO / "domains_pddl" / folder
    task = read_task(base / domain, base / problem)
    res = solve_with_up(task, "fast-downward", timeout=60)
    assert res.solved, res.message
    report = validate_plan(task, res.plan)
    assert report.valid, str(report)


def test_recursive_axioms_give_a_clear_error() -> None:
    base = BENCH / "derived" / "psr-middle"
    task = read_task(base / "domain.pddl", base / "p01-s17-n2-l2-f30.pddl")
    with pytest.raises(RecursiveAxiomsError, match="recursive derived predicates"):
        to_up_problem(task)
