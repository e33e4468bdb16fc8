"""The PDDL files of the envs2d domains: oracle problems solve and validate; partial domains read."""

from __future__ import annotations

from pathlib import Path

import pytest

from unipred_pddl.pddl_io import read_domain, read_task
from unipred_pddl.planning import plan, validate_plan

ROOT = Path(__file__).resolve().parents[2] / "domains_pddl"
PROBLEMS = sorted((d.name, p) for d in ROOT.iterdir() if (d / "oracle.pddl").exists()
                  and d.name in ("table_clean", "blocks", "satellites")
                  for p in sorted((d / "problems").glob("*.pddl")))


@pytest.mark.parametrize(("domain", "problem"), PROBLEMS, ids=[f"{d}/{p.name}" for d, p in PROBLEMS])
def test_problem_files_solve_and_validate(domain: str, problem: Path) -> None:
    task = read_task(ROOT / domain / "oracle.pddl", problem)
    res = plan(task, time_limit=30)
    assert res.solved, res.reason
    assert validate_plan(task, [(s.operator, s.objects) for s in res.plan]).valid


def test_every_domain_has_problems_of_both_splits() -> None:
    for d in ("table_clean", "blocks", "satellites"):
        names = [p.name for dd, p in PROBLEMS if dd == d]
        assert any(n.startswith("train") for n in names) and any(n.startswith("test") for n in names)


@pytest.mark.parametrize("domain", ["table_clean", "blocks", "satellites"])
def test_oracle_domain_keeps_its_derived_predicates(domain: str) -> None:
    dom = read_domain(ROOT / domain / "oracle.pddl")
    derived = {ax.predicate.name for ax in dom.axioms}
    want = {"table_clean": {"table-clear", "box-away"}, "blocks": {"clear"}, "satellites": set()}[domain]
    assert derived == want
