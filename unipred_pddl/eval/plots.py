"""``unipred plot RUN [RUN ...]``: the learning-dynamics figures of a run, with matplotlib (Agg).

- ``valid_predicates.png``: cumulative accepted (valid) predicates per invention iteration (the
  paper's learning-dynamics figure; one line per run, so proposers can be compared);
- ``selection_score.png``: the hill-climbing score J per selection step (the paper's
  hill-climbing figure), each step marked with the predicate it added (a short key, listed beside).

Iteration and step axes have integer ticks; a run with one iteration still gets a readable frame.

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
    """The run's folder name with its domain and proposer, which tell runs apart in a legend."""
    cfg = _read(run / "config.json")
    data, proposer = cfg.get("data"), cfg.get("proposer")
    domain = data.get("domain") if isinstance(data, dict) else cfg.get("domain")
    kind = proposer.get("name") if isinstance(proposer, dict) else proposer
    parts = [str(x) for x in (domain, kind) if x]
    return f"{run.name} ({', '.join(parts)})" if parts else run.name


def short_name(name: str, width: int = 34) -> str:
    """``name`` cut to ``width`` characters, keeping its start and end (``after-pick-…-in-box``)."""
    if len(name) <= width:
        return name
    keep = width - 1
    return f"{name[:keep - keep // 3]}…{name[len(name) - keep // 3:]}"


def _integer_axes(ax: Any, xs: Sequence[int], ys: Sequence[float] | None = None, *, integer_y: bool = False) -> None:
    """Integer ticks on the iteration/step axis (and on y for counts), and limits that keep a
    single point (one iteration, one step) in the middle of a readable frame."""
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if integer_y:
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    if xs:
        lo, hi = min(xs), max(xs)
        if hi > lo:
            ax.set_xlim(lo - 0.5, hi + 0.5)
        else:  # one iteration: one tick, the point in the middle
            ax.set_xlim(lo - 1, lo + 1)
            ax.set_xticks([lo])
    if ys:
        lo_y, hi_y = min(ys), max(ys)
        span = (hi_y - lo_y) or max(abs(hi_y), 1.0)
        ax.set_ylim(min(0.0, lo_y) if integer_y else lo_y - 0.15 * span, hi_y + 0.15 * span)


def draw_valid_predicates(ax: Any, runs: Sequence[Path], names: Sequence[str], target: int | None = None) -> bool:
    """Cumulative accepted predicates per invention iteration, one line per run; whether any was drawn."""
    xs: list[int] = []
    ys: list[float] = []
    for p, name in zip(runs, names, strict=True):
        cum = cumulative(accepted_per_iteration(p))
        if cum:
            its = list(range(1, len(cum) + 1))
            ax.step(its, cum, where="post", marker="o", ms=4, label=name)
            xs += its
            ys += [float(c) for c in cum]
    if target is not None:
        ax.axhline(target, ls="--", color="grey", lw=1, label=f"target ({target})")
        ys.append(float(target))
    ax.set_xlabel("invention iteration")
    ax.set_ylabel("valid predicates (cumulative)")
    ax.set_title("Predicate invention")
    _integer_axes(ax, xs, ys, integer_y=True)
    return bool(xs) or target is not None


def draw_selection(ax: Any, runs: Sequence[Path], names: Sequence[str]) -> tuple[bool, list[str]]:
    """The score J per hill-climbing step, one line per run, each step marked with a short key of
    the predicate it added (``P3``; ``a3``, ``b3``, ... per run when there are several); returns
    whether anything was drawn and the key lines (``P3  after-pick-…``) to print beside the plot."""
    xs: list[int] = []
    ys: list[float] = []
    keys: list[str] = []
    several = len(runs) > 1
    for r, (p, name) in enumerate(zip(runs, names, strict=True)):
        curve = selection_curve(p)
        if not curve:
            continue
        steps, js = [s for s, _, _ in curve], [j for _, j, _ in curve]
        (line,) = ax.plot(steps, js, marker="o", ms=4, label=name)
        xs += steps
        ys += js
        prefix = chr(ord("a") + r % 26) if several else "P"
        for step, j, added in curve:
            if not added:
                continue
            key = f"{prefix}{step}"
            ax.annotate(key, (step, j), textcoords="offset points", xytext=(4, 5), fontsize=7,
                        color=line.get_color())
            keys.append(f"{key}  +{short_name(added, 60)}")
    ax.set_xlabel("hill-climbing step")
    ax.set_ylabel("selection score J (lower is better)")
    ax.set_title("Derived-aware predicate selection")
    _integer_axes(ax, xs, ys)
    return bool(xs), keys


def plot_runs(runs: Sequence[Path | str], out: Path | str, labels: Sequence[str] | None = None,
              target: int | None = None) -> list[Path]:
    """Draw both figures for ``runs`` into folder ``out``; returns the files written. ``target``
    draws the dashed "target set" line of the paper's figure. Several runs share each figure, one
    line per run named in the legend (the run folder, its domain and proposer)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = [Path(r) for r in runs]
    names = list(labels) if labels is not None else [_label(p) for p in paths]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    drawn = draw_valid_predicates(ax, paths, names, target)
    written.append(_finish(fig, ax, drawn, "no invention iterations recorded", out / "valid_predicates.png"))

    fig, (ax, key_ax) = plt.subplots(1, 2, figsize=(10.5, 3.8), gridspec_kw={"width_ratios": [1.2, 1]})
    drawn, keys = draw_selection(ax, paths, names)
    key_ax.axis("off")
    if keys:
        key_ax.set_title("predicate added at each step", fontsize=9, loc="left")
        key_ax.text(0.0, 1.0, "\n".join(keys[:24] + ([f"... {len(keys) - 24} more"] if len(keys) > 24 else [])),
                    va="top", ha="left", family="monospace", fontsize=7, transform=key_ax.transAxes)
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
        ax.legend(fontsize=8, loc="best", framealpha=0.9)
    else:
        ax.text(0.5, 0.5, empty, ha="center", va="center", transform=ax.transAxes)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=120, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    return write_bytes(path, buf.getvalue())
