"""``unipred plot RUN [RUN ...]``: the learning-dynamics figures of a run, with matplotlib (Agg).

- ``valid_predicates.png``: cumulative accepted (valid) predicates per invention iteration (the
  paper's learning-dynamics figure; one line per run, so proposers can be compared);
- ``selection_score.png``: the hill-climbing score J per selection step (the paper's
  hill-climbing figure).

The numbers come from the run folder: ``stages/invention.json`` (``stats.accepted_per_iteration``)
or the invention checkpoint, and ``metrics.json`` (``selection_curve``). matplotlib is imported only
when a figure is drawn.
"""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from unipred_pddl.outputs import OutputError, check_writable, write_bytes


def _read(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def accepted_per_iteration(run: Path | str) -> list[int]:
    """Accepted predicates per invention iteration of a run (empty when it has none yet)."""
    run = Path(run)
    for src in (_read(run / "stages" / "invention.json").get("stats", {}), _read(run / "metrics.json"),
                _read(run / "stages" / "invention_partial" / "invention.json").get("metrics", {})):
        got = src.get("accepted_per_iteration")
        if isinstance(got, list):
            return [int(x) for x in got]
    return []


def cumulative(counts: Sequence[int]) -> list[int]:
    out, total = [], 0
    for c in counts:
        total += int(c)
        out.append(total)
    return out


def selection_curve(run: Path | str) -> list[tuple[int, float, str | None]]:
    """(step, J, added predicate) of the hill climbing, step 0 being the empty set."""
    rows = _read(Path(run) / "metrics.json").get("selection_curve") or []
    return [(int(r["step"]), float(r["J"]), r.get("added")) for r in rows]


def _label(run: Path) -> str:
    cfg = _read(run / "config.json")
    if not cfg:
        return run.name
    parts = [str(cfg[k]) for k in ("domain", "proposer") if cfg.get(k)]
    return " / ".join(parts) or run.name


def plot_runs(runs: Sequence[Path | str], out: Path | str, labels: Sequence[str] | None = None,
              target: int | None = None) -> list[Path]:
    """Draw both figures for ``runs`` into folder ``out``; returns the files written. ``target``
    draws the dashed "target set" line of the paper's figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = [Path(r) for r in runs]
    names = list(labels) if labels is not None else [_label(p) for p in paths]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    drawn = False
    for p, name in zip(paths, names, strict=True):
        cum = cumulative(accepted_per_iteration(p))
        if cum:
            ax.step(range(1, len(cum) + 1), cum, where="post", marker="o", ms=3, label=name)
            drawn = True
    if target is not None:
        ax.axhline(target, ls="--", color="grey", lw=1, label="target")
    ax.set_xlabel("invention iteration")
    ax.set_ylabel("valid predicates (cumulative)")
    ax.set_title("Predicate invention")
    written.append(_finish(fig, ax, drawn or target is not None, "no invention iterations recorded",
                           out / "valid_predicates.png"))

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    drawn = False
    for p, name in zip(paths, names, strict=True):
        curve = selection_curve(p)
        if curve:
            ax.plot([s for s, _, _ in curve], [j for _, j, _ in curve], marker="o", ms=3, label=name)
            drawn = True
    ax.set_xlabel("hill-climbing step")
    ax.set_ylabel("selection score J (lower is better)")
    ax.set_title("Derived-aware predicate selection")
    written.append(_finish(fig, ax, drawn, "no selection steps recorded", out / "selection_score.png"))
    return written


def plot_cmd(runs: list[Path], out: Path | None = None, target: int | None = None) -> None:
    """Draw valid_predicates.png and selection_score.png (into OUT, default the first RUN)."""
    import sys

    import typer

    missing = [r for r in runs if not (r / "config.json").is_file()]
    if missing:
        print(f"error: not a run folder (no config.json): {', '.join(map(str, missing))}", file=sys.stderr)
        raise typer.Exit(2)
    try:
        check_writable(out or runs[0])
    except OutputError as e:
        print(f"error: {e}", file=sys.stderr)
        raise typer.Exit(2) from None
    for f in plot_runs(runs, out or runs[0], target=target):
        print(f)


def register(app: Any) -> None:
    """Add ``unipred plot RUN [RUN ...] [--out DIR] [--target N]`` to the typer app."""
    app.command("plot")(plot_cmd)


def _finish(fig: Any, ax: Any, legend: bool, empty: str, path: Path) -> Path:
    """A legend (or the ``empty`` message when nothing was drawn), then save and close."""
    import matplotlib.pyplot as plt

    if legend:
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, empty, ha="center", va="center", transform=ax.transAxes)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=120, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    return write_bytes(path, buf.getvalue())
