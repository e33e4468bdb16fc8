"""Fast Downward through its shipped driver: plans on our domains and benchmark files validate."""

from __future__ import annotations

from pathlib import Path

import pytest

from unipred_pddl.pddl_io import read_task
from unipred_pddl.pddl_io.bench import find_benchmarks
from unipred_pddl.planning.fd import parse_plan_names, solve_files, solve_task
from unipred_pddl.planning.validate import validate_plan

REPO = Path(__file__).resolve().parents[2]
TC = REPO / "domains_pddl" / "table_clean"
BENCH = find_benchmarks()


@pytest.mark.parametrize("problem", sorted(p.name for p in (TC / "problems").glob("*.pddl")))
def test_fd_solves_table_clean_and_our_validator_accepts(problem: str) -> None:
    res = solve_files(TC / "oracle.pddl", TC / "problems" / problem, timeout=30)
    assert res.solved, res.message
    task = read_task(TC / "oracle.pddl", TC / "problems" / problem)
    report = validate_plan(task, res.plan)
    assert report.valid, str(report)
    assert res.cost == len(res.plan)


def test_fd_on_a_written_task_matches_fd_on_the_original_files() -> None:
    """solve_task writes the core task back to PDDL; FD must find the same plan length."""
    d = BENCH / "derived" / "philosophers" / "domain.pddl"
    p = BENCH / "derived" / "philosophers" / "p01-phil2.pddl"
    task = read_task(d, p)
    direct, written = solve_files(d, p, timeout=30), solve_task(task, timeout=30)
    assert direct.solved and written.solved
    assert validate_plan(task, written.plan).valid
    assert len(written.plan) == len(direct.plan)


def test_fd_reports_unstratifiable_axioms_as_an_error() -> None:
    v = BENCH / "validation" / "inval-axioms"
    res = solve_files(v / "mst.pddl", v / "mst1.pddl", timeout=30)
    assert res.status == "error" and "stratifiable" in res.message


def test_fd_proves_unsolvable() -> None:
    v = BENCH / "validation" / "inval-axioms"
    res = solve_files(v / "disjunction.pddl", v / "disjunction1.pddl", timeout=30)
    assert res.status == "unsolvable" and not res.plan


def test_plan_file_parsing_reads_cost_and_skips_comments() -> None:
    steps, cost = parse_plan_names("; a comment\n(Move A B)\n  (pick x)\n; cost = 7 (general cost)\n")
    assert steps == (("move", ("a", "b")), ("pick", ("x",)))
    assert cost == 7.0


def test_an_anytime_alias_gives_its_last_and_best_plan(tmp_path: Path) -> None:
    """lama writes plan.txt.1, plan.txt.2, ...: the last one is read."""
    from unipred_pddl.planning.fd import _best_plan_file

    (tmp_path / "plan.txt.1").write_text("(a)\n(b)\n")
    (tmp_path / "plan.txt.2").write_text("(a)\n")
    (tmp_path / "plan.txt.10").write_text("(c)\n")
    assert _best_plan_file(tmp_path / "plan.txt").name == "plan.txt.10"
    (tmp_path / "plan.txt").write_text("(d)\n")
    assert _best_plan_file(tmp_path / "plan.txt").name == "plan.txt"


def test_lama_alias_solves_table_clean() -> None:
    res = solve_files(TC / "oracle.pddl", TC / "problems" / "train-2toys.pddl", alias="lama", timeout=20)
    assert res.solved, res.message
    task = read_task(TC / "oracle.pddl", TC / "problems" / "train-2toys.pddl")
    assert validate_plan(task, res.plan).valid
