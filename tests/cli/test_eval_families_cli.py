"""``unipred eval --family`` and ``unipred eval --check-model`` on a run folder."""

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


def test_eval_family_writes_learned_and_oracle_success_per_family(run_dir: Path) -> None:
    r = runner.invoke(app, ["eval", str(run_dir), "--family", "clean-only", "--family", "one-goal-atom",
                            "--tasks", "1"])
    assert r.exit_code == 0, r.output
    for name in ("clean-only", "one-goal-atom"):
        res = json.loads((run_dir / f"eval_family_{name}.json").read_text())
        assert res["family"] == name and res["tasks"] == 1
        assert res["oracle_success_rate"] == 1.0
        assert {"success_rate", "side_effect_rate", "oracle_side_effect_rate"} <= set(res)
        assert "side_effects" in res["per_task"][0] and "oracle" in res["per_task"][0]
        assert name in r.output
    assert "oracle success" in r.output
    assert "| table_clean | clean-only | 1 |" in (run_dir / "eval_families.md").read_text()
    assert not (run_dir / "eval_test.json").exists()  # the standard evaluation is not run


def test_eval_unknown_family_exits_2_listing_the_families(run_dir: Path) -> None:
    r = runner.invoke(app, ["eval", str(run_dir), "--family", "no-such-family"])
    assert r.exit_code == 2
    assert "no-such-family" in r.output and "clean-only" in r.output and "all" in r.output


def test_eval_check_model_writes_precision_and_recall_per_controller(run_dir: Path) -> None:
    r = runner.invoke(app, ["eval", str(run_dir), "--check-model", "--tasks", "1"])
    assert r.exit_code == 0, r.output
    res = json.loads((run_dir / "eval_model_check.json").read_text())
    assert set(res["per_controller"]) == {"pick-toy-from-table", "place-toy-in-box", "pull-box", "push-box",
                                          "pick-towel-from-box", "place-towel-in-box", "wipe-table"}
    assert res["states"] > 0 and res["total"]["tp"] > 0
    assert {"precision", "recall", "given_effect_accuracy", "effect_consistency"} <= set(res["total"])
    assert "precision" in r.output and (run_dir / "eval_model_check.md").is_file()
