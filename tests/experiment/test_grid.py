"""A toy grid in this process and on a local Ray cluster: the same results apart from timing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from grid_helpers import results_without_timing, toy

from unipred_pddl.experiment.results import read_csv
from unipred_pddl.experiment.runner import COLUMNS, ray_available, run_grid

GRID = {"domains": ("table_clean", "blocks"), "seeds": (0, 1)}


def _check_grid(out: Path, methods: tuple[str, ...]) -> None:
    rows = read_csv(out / "results.csv")
    assert list(rows[0]) == list(COLUMNS)
    assert len(rows) == 2 * 2 * len(methods)
    assert {r["status"] for r in rows} == {"done"}
    for r in rows:
        assert 0.0 <= float(r["train_success"]) <= 1.0 and 0.0 <= float(r["test_success"]) <= 1.0
        cell = json.loads((out / r["domain"] / r["method"] / f"seed{r['seed']}" / "cell.json").read_text())
        assert cell["status"] == "done" and cell["computed"] == 1
    oracle = [r for r in rows if r["method"] == "oracle"]
    assert all(float(r["test_success"]) == 1.0 for r in oracle)  # the task sets are solvable
    md = (out / "results.md").read_text()
    assert "| oracle | 100.0 ± 0.0 | 100.0 ± 0.0 |" in md
    assert (out / "success.png").stat().st_size > 1000


def test_a_toy_grid_runs_in_process_and_on_ray_with_the_same_results(tmp_path: Path) -> None:
    methods = ("random", "oracle")
    rows = run_grid(toy(tmp_path / "local", methods=methods, **GRID))
    assert all(r["computed"] for r in rows)
    _check_grid(tmp_path / "local", methods)
    if not ray_available():
        pytest.skip("ray is not installed (the 'dist' extra)")
    run_grid(toy(tmp_path / "ray", methods=methods, ray=True, **GRID))
    _check_grid(tmp_path / "ray", methods)
    assert results_without_timing(tmp_path / "ray") == results_without_timing(tmp_path / "local")


@pytest.mark.slow
def test_a_grid_with_unipred_runs_in_process_and_on_ray_with_the_same_results(tmp_path: Path) -> None:
    methods = ("random", "oracle", "unipred")
    run_grid(toy(tmp_path / "local", methods=methods, **GRID))
    _check_grid(tmp_path / "local", methods)
    rows = read_csv(tmp_path / "local" / "results.csv")
    learned = [r for r in rows if r["method"] == "unipred"]
    assert all(float(r["tau_s"]) > 0 and int(r["classifier_trainings"]) > 0 for r in learned)
    assert "Learning time τ" in (tmp_path / "local" / "results.md").read_text()
    assert (tmp_path / "local" / "tau.png").is_file()
    if not ray_available():
        pytest.skip("ray is not installed (the 'dist' extra)")
    run_grid(toy(tmp_path / "ray", methods=methods, ray=True, **GRID))
    assert results_without_timing(tmp_path / "ray") == results_without_timing(tmp_path / "local")
