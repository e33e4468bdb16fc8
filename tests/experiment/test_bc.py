"""The behaviour-cloning baselines train on the demonstrations, plan in closed loop and resume."""

from __future__ import annotations

import json
from pathlib import Path

from grid_helpers import toy

from unipred_pddl.experiment.runner import run_grid


def test_the_bc_baselines_train_once_and_evaluate(tmp_path: Path) -> None:
    small = {"epochs": 3, "hidden": 16, "layers": 1}
    cfg = toy(tmp_path, methods=("gnn-bc", "transformer-bc"), tasks=1, max_steps=8,
              method_learn={"gnn-bc": small, "transformer-bc": small})
    rows = run_grid(cfg)
    for r in rows:
        assert r["status"] == "done", r["reason"]
        assert 0.0 <= r["test_success"] <= 1.0 and r["tau_s"] > 0
        folder = tmp_path / "table_clean" / r["method"] / "seed0"
        metrics = json.loads((folder / "metrics.json").read_text())
        assert metrics["transitions"] > 0 and len(metrics["loss_per_epoch"]) == 3
    policy = tmp_path / "table_clean" / "gnn-bc" / "seed0" / "policy.pt"
    trained = policy.stat().st_mtime_ns
    (policy.parent / "cell.json").unlink()
    (policy.parent / "eval_test.json").unlink()
    again = run_grid(cfg)
    assert [r["computed"] for r in again] == [True, False]
    assert policy.stat().st_mtime_ns == trained  # the finished training was loaded, not redone
    assert again[0]["test_success"] == rows[0]["test_success"]
