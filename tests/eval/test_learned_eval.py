"""`unipred eval` / `unipred export` on a run folder, and the evaluation's numbers."""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "learning"))
from tc_pool import pool_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return pool_run(tmp_path_factory.mktemp("run"), 9, 2, 120)


def test_eval_writes_json_and_markdown(run_dir) -> None:
    from unipred_pddl.cli import app

    r = CliRunner().invoke(app, ["eval", str(run_dir), "--split", "test", "--tasks", "4"])
    assert r.exit_code == 0, r.output
    res = json.loads((run_dir / "eval_test.json").read_text())
    assert res["tasks"] == 4 and len(res["per_task"]) == 4
    assert res["success_rate"] == sum(t["solved"] for t in res["per_task"]) / 4
    assert res["success_rate"] >= 0.5
    assert res["mean_planning_s"] > 0
    md = (run_dir / "eval_test.md").read_text()
    assert "| table_clean | test | 4 |" in md


def test_eval_rejects_a_bad_split_and_a_missing_run(tmp_path, run_dir) -> None:
    from unipred_pddl.cli import app

    r = CliRunner().invoke(app, ["eval", str(run_dir), "--split", "val"])
    assert r.exit_code == 2 and "train' or 'test" in r.output
    r = CliRunner().invoke(app, ["eval", str(tmp_path / "nope")])
    assert r.exit_code == 2 and "no learned model" in r.output


def test_export_writes_domain_and_problems(run_dir, tmp_path) -> None:
    from unipred_pddl.cli import app
    from unipred_pddl.pddl_io import read_task
    from unipred_pddl.planning import plan

    r = CliRunner().invoke(app, ["export", str(run_dir), "--out", str(tmp_path / "pddl"), "--tasks", "2"])
    assert r.exit_code == 0, r.output
    dom = tmp_path / "pddl" / "domain.pddl"
    assert dom.read_text() == (run_dir / "model" / "domain.pddl").read_text()
    probs = sorted((tmp_path / "pddl" / "problems").glob("*.pddl"))
    assert len(probs) == 2
    assert plan(read_task(dom, probs[0]), time_limit=30).solved


def test_selection_curve_is_recorded_per_step(run_dir) -> None:
    from unipred_pddl.eval.plots import selection_curve

    curve = selection_curve(run_dir)  # (step, J, added); step 0 is the empty set
    assert curve[0][0] == 0 and curve[0][2] is None and len(curve) >= 2
    assert all(a[1] > b[1] for a, b in itertools.pairwise(curve))  # J falls with every accepted step


def test_the_benchmark_reads_an_evaluation_back_only_when_it_was_made_with_the_same_planner(run_dir) -> None:
    from envs2d import make_env
    from unipred_pddl.eval.bench_learn import _evaluation
    from unipred_pddl.eval.learned import EvalConfig
    from unipred_pddl.learning.bilevel import BilevelConfig

    env = make_env("table_clean")
    path = run_dir / "eval_train.json"
    first = _evaluation(run_dir, EvalConfig("train", 2, 5), env)
    made = path.stat().st_mtime_ns
    assert _evaluation(run_dir, EvalConfig("train", 2, 5), env) == first and path.stat().st_mtime_ns == made
    other = _evaluation(run_dir, EvalConfig("train", 2, 5, BilevelConfig(failure_scope="abstract-state")), env)
    assert other["config"]["bilevel"]["failure_scope"] == "abstract-state"
    assert json.loads(path.read_text())["config"] == other["config"]
