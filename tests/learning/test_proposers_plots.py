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


def _ticks_in_view(axis_ticks: list[float], lim: tuple[float, float]) -> list[float]:
    return [t for t in axis_ticks if lim[0] <= t <= lim[1]]


def test_plot_axes_have_integer_ticks_and_a_single_point_is_framed(tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from unipred_pddl.eval.plots import draw_selection, draw_valid_predicates, short_name

    one = fake_run(tmp_path / "one", "offline", [8], [44.0, 38.0])
    many = fake_run(tmp_path / "many", "enumerate", [1, 0, 2, 1, 3, 0, 1], [50.0, 40.0, 31.0, 30.5, 22.0])
    fig, ax = plt.subplots()
    assert draw_valid_predicates(ax, [one], ["one"])
    fig.canvas.draw()
    assert _ticks_in_view(list(ax.get_xticks()), ax.get_xlim()) == [1.0]  # one iteration: one tick, centred
    lo, hi = ax.get_xlim()
    assert lo < 1 < hi and hi - lo >= 1.5 and ax.get_ylim()[1] > 8
    assert all(float(t).is_integer() for t in ax.get_yticks())
    plt.close(fig)

    fig, ax = plt.subplots()
    drawn, keys = draw_selection(ax, [one, many], ["one", "many"])
    fig.canvas.draw()
    assert drawn and all(float(t).is_integer() for t in ax.get_xticks())
    assert keys[0].startswith("a1") and any(k.startswith("b4") for k in keys)  # one key per added predicate
    assert len(ax.get_legend_handles_labels()[1]) == 2
    plt.close(fig)
    long = "after-pick-towel-from-box-or-pick-toy-from-table-until-place-towel-in-box-or-place-toy-in-box"
    assert len(short_name(long, 40)) == 40 and short_name(long, 40).endswith("toy-in-box")
