"""``unipred export --inline-derived`` and ``unipred eval --planner fd`` on a run folder."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "learning"))
from tc_pool import pool_run

from unipred_pddl.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return pool_run(tmp_path_factory.mktemp("run"), 6, 2, 20)


def test_export_inline_derived_writes_a_domain_without_axioms_that_plans(run_dir: Path, tmp_path: Path) -> None:
    from unipred_pddl.pddl_io import read_task
    from unipred_pddl.planning import plan, validate_plan

    r = runner.invoke(app, ["export", str(run_dir), "--out", str(tmp_path / "with"), "--tasks", "1"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["export", str(run_dir), "--out", str(tmp_path / "flat"), "--tasks", "1",
                            "--inline-derived"])
    assert r.exit_code == 0, r.output
    assert "(:derived" in (tmp_path / "with" / "domain.pddl").read_text()
    assert "(:derived" not in (tmp_path / "flat" / "domain.pddl").read_text()
    (problem,) = (tmp_path / "flat" / "problems").glob("*.pddl")
    flat = read_task(tmp_path / "flat" / "domain.pddl", problem)
    original = read_task(tmp_path / "with" / "domain.pddl", tmp_path / "with" / "problems" / problem.name)
    assert not flat.domain.axioms and original.domain.axioms
    res = plan(flat, search="astar", heuristic="hff", time_limit=30)
    assert res.solved
    assert validate_plan(original, [(s.operator, tuple(s.objects)) for s in res.plan]).valid


def test_export_inline_derived_of_recursive_axioms_exits_2_naming_the_cycle(
        run_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from unipred_pddl.logic import inline

    def recursive(domain: object) -> None:
        raise inline.RecursiveAxiomsError(["reach", "reach"])

    monkeypatch.setattr(inline, "domain_without_axioms", recursive)
    r = runner.invoke(app, ["export", str(run_dir), "--out", str(tmp_path / "x"), "--tasks", "1", "--inline-derived"])
    assert r.exit_code == 2
    assert "recursive derived predicates cannot be inlined: reach -> reach" in r.output
    assert "Traceback" not in r.output


def test_eval_with_fd_writes_its_own_files_and_keeps_the_builtin_ones(run_dir: Path) -> None:
    r = runner.invoke(app, ["eval", str(run_dir), "--tasks", "1"])
    assert r.exit_code == 0, r.output
    builtin = (run_dir / "eval_test.json").read_text()
    r = runner.invoke(app, ["eval", str(run_dir), "--tasks", "2", "--planner", "fd"])
    assert r.exit_code == 0, r.output
    assert (run_dir / "eval_test.json").read_text() == builtin
    fd = json.loads((run_dir / "eval_test_fd.json").read_text())
    assert fd["tasks"] == 2 and fd["config"]["bilevel"]["planner"] == "fd"
    assert "| table_clean | test | 2 |" in (run_dir / "eval_test_fd.md").read_text()
