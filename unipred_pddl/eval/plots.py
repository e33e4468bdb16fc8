"""Plots of a run: the selection score J per hill-climbing step (matplotlib, imported lazily)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path


def selection_curve(run_dir: Path | str) -> list[tuple[int, str | None, float]]:
    """``(step, added predicate, J)`` per step; step 0 is the empty dynamic set."""
    m = json.loads((Path(run_dir) / "metrics.json").read_text())
    return [(int(s["step"]), s["added"], float(s["J"])) for s in m.get("selection_curve", [])]


def plot_selection_curves(runs: Sequence[Path | str], out: Path | str, labels: Sequence[str] | None = None) -> Path:
    """One line per run (e.g. derived-aware vs the ablation), annotated with the added predicates."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, run in enumerate(runs):
        curve = selection_curve(run)
        label = labels[i] if labels else Path(run).name
        ax.plot([c[0] for c in curve], [c[2] for c in curve], marker="o", label=label)
        for step, added, j in curve[1:]:
            ax.annotate(str(added), (step, j), fontsize=6, rotation=30, xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel("selection step")
    ax.set_ylabel("J (lower is better)")
    ax.legend()
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
