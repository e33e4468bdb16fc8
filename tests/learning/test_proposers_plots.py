"""Plots of a run (cumulative valid predicates, hill-climbing score) and the proposer bench table."""

from __future__ import annotations

import json
from pathlib import Path

from unipred_pddl.eval.bench_proposers import markdown
from unipred_pddl.eval.plots import accepted_per_iteration, cumulative, plot_runs, selection_curve


def fake_run(folder: Path, proposer: str, accepted: list[int], curve: list[float]) -> Path:
    (folder / "stages").mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"proposer": proposer}))
    (folder / "stages" / "invention.json").write_text(json.dumps({"pool": [], "stats": {
        "accepted_per_iteration": accepted}}))
    (folder / "metrics.json").write_text(json.dumps({"selection_curve": [
        {"step": i, "added": None if i == 0 else f"p{i}", "J": j} for i, j in enumerate(curve)]}))
    return folder


def test_plots_read_the_run_and_write_pngs(tmp_path: Path) -> None:
    a = fake_run(tmp_path / "a", "offline", [3, 0, 2], [50.0, 30.0, 12.5])
    b = fake_run(tmp_path / "b", "enumerate", [0, 0, 1, 4], [50.0, 40.0])
    assert cumulative(accepted_per_iteration(a)) == [3, 3, 5]
    assert selection_curve(b) == [(0, 50.0, None), (1, 40.0, "p1")]
    files = plot_runs([a, b], tmp_path / "fig", target=5)
    assert [f.name for f in files] == ["valid_predicates.png", "selection_score.png"]
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 2000
    empty = tmp_path / "empty"
    empty.mkdir()
    assert accepted_per_iteration(empty) == [] and selection_curve(empty) == []
    assert len(plot_runs([empty], tmp_path / "fig2")) == 2  # draws "nothing recorded" instead of failing


def test_bench_table_has_ratios() -> None:
    rows = [{"domain": "blocks", "proposer": p, "classifier_trainings": n, "tau_predinv_s": t, "pool_size": 4,
             "selected_predicates": ["a"], "selected": ["a (block): x+[1]"], "train_success": 1.0,
             "test_success": 0.9} for p, n, t in (("offline", 10, 5.0), ("enumerate", 50, 40.0))]
    text = markdown(rows)
    assert "| blocks | 5.0x | 8.0x |" in text and "| blocks | offline | 10 | 5.0 |" in text
