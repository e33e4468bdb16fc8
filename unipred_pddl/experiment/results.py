"""The results of a grid: ``results.csv`` (one row per cell), ``results.md`` (mean ± std over seeds per
domain and method, success in %, as the paper's tables) and PNG plots (``success.png``: train and
test success per method and domain with error bars; ``tau.png``: learning time τ)."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from unipred_pddl.outputs import write_bytes, write_text

from .runner import COLUMNS


def write_results(out: Path, rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """Write ``results.csv``, ``results.md`` and the plots into ``out``; returns the files."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(COLUMNS), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in COLUMNS})
    paths = [write_text(out / "results.csv", buf.getvalue()), write_text(out / "results.md", markdown(rows))]
    try:
        paths += plots(out, rows)
    except ModuleNotFoundError:  # matplotlib is part of the learn extra: the tables are enough without it
        pass
    return paths


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _stats(values: Sequence[float]) -> tuple[float, float] | None:
    if not values:
        return None
    mean = sum(values) / len(values)
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / len(values)) if len(values) > 1 else 0.0
    return mean, std


def _order(rows: Sequence[Mapping[str, Any]], key: str) -> list[str]:
    seen: list[str] = []
    for r in rows:
        if str(r[key]) not in seen:
            seen.append(str(r[key]))
    return seen


def aggregate(rows: Sequence[Mapping[str, Any]], column: str, scale: float = 1.0
              ) -> dict[tuple[str, str], tuple[float, float, int]]:
    """(domain, method) -> (mean, std, seeds) of ``column`` over the done cells."""
    out: dict[tuple[str, str], tuple[float, float, int]] = {}
    groups: dict[tuple[str, str], list[float]] = {}
    for r in rows:
        if r.get("status") != "done" or r.get(column) in ("", None):
            continue
        groups.setdefault((str(r["domain"]), str(r["method"])), []).append(scale * float(r[column]))
    for k, vals in groups.items():
        s = _stats(vals)
        if s is not None:
            out[k] = (s[0], s[1], len(vals))
    return out


def _cell_text(agg: Mapping[tuple[str, str], tuple[float, float, int]], key: tuple[str, str], digits: int,
               statuses: Mapping[tuple[str, str], set[str]]) -> str:
    if key in agg:
        mean, std, _ = agg[key]
        return f"{mean:.{digits}f} ± {std:.{digits}f}"
    st = statuses.get(key, set())
    return "skipped" if st == {"skipped"} else "failed" if "failed" in st else "-"


def markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The paper's layout: per domain and method, train / test success (%) and τ (s), mean ± std
    over the seeds whose cell is done; a skipped or failed cell says so."""
    domains, methods = _order(rows, "domain"), _order(rows, "method")
    statuses: dict[tuple[str, str], set[str]] = {}
    seeds: dict[tuple[str, str], int] = {}
    for r in rows:
        k = (str(r["domain"]), str(r["method"]))
        statuses.setdefault(k, set()).add(str(r["status"]))
        seeds[k] = seeds.get(k, 0) + (r["status"] == "done")
    train, test = aggregate(rows, "train_success", 100), aggregate(rows, "test_success", 100)
    tau = aggregate(rows, "tau_s")
    head = "| method | " + " | ".join(f"{d} train | {d} test" for d in domains) + " |"
    sep = "|---|" + "---:|---:|" * len(domains)
    lines = ["# Results", "", "Success rate (%), mean ± std over seeds.", "", head, sep]
    for m in methods:
        cells = [f"{_cell_text(train, (d, m), 1, statuses)} | {_cell_text(test, (d, m), 1, statuses)}"
                 for d in domains]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    learned = [m for m in methods if any((d, m) in tau for d in domains)]
    if learned:
        lines += ["", "Learning time τ (s), mean ± std over seeds (methods that learn).", "",
                  "| method | " + " | ".join(domains) + " |", "|---|" + "---:|" * len(domains)]
        for m in learned:
            lines.append(f"| {m} | " + " | ".join(_cell_text(tau, (d, m), 0, statuses) for d in domains) + " |")
    lines += ["", "Seeds done per cell of the table: "
              + ", ".join(f"{d}/{m} {seeds[(d, m)]}" for d in domains for m in methods if (d, m) in seeds)]
    reasons = sorted({f"{r['domain']}/{r['method']}/seed{r['seed']}: {r['status']}: {r['reason']}"
                      for r in rows if r["status"] in ("skipped", "failed")})
    if reasons:
        lines += ["", "Not done:", "", *(f"- {x}" for x in reasons)]
    return "\n".join(lines) + "\n"


def plots(out: Path, rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """``success.png`` and ``tau.png`` (bars per domain, one per method, std as error bars)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    domains, methods = _order(rows, "domain"), _order(rows, "method")
    written = []
    width = 0.8 / max(1, len(methods))

    def bars(ax: Any, agg: Mapping[tuple[str, str], tuple[float, float, int]], ylabel: str) -> None:
        for j, m in enumerate(methods):
            xs = [i + (j - (len(methods) - 1) / 2) * width for i in range(len(domains))]
            means = [agg.get((d, m), (0.0, 0.0, 0))[0] for d in domains]
            stds = [agg.get((d, m), (0.0, 0.0, 0))[1] for d in domains]
            ax.bar(xs, means, width, yerr=stds, capsize=2, label=m)
        ax.set_xticks(range(len(domains)))
        ax.set_xticklabels(domains)
        ax.set_ylabel(ylabel)

    fig, axes = plt.subplots(1, 2, figsize=(max(6.0, 2.2 * len(domains) * 2), 3.6), sharey=True)
    for ax, col, title in ((axes[0], "train_success", "train tasks"), (axes[1], "test_success", "test tasks")):
        bars(ax, aggregate(rows, col, 100), "success (%)")
        ax.set_title(title)
        ax.set_ylim(0, 105)
    axes[1].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    written.append(_save(fig, out / "success.png"))
    plt.close(fig)

    tau = aggregate(rows, "tau_s")
    learned = [m for m in methods if any((d, m) in tau for d in domains)]
    if learned:
        methods_all, methods = methods, learned
        width = 0.8 / len(methods)
        fig, ax = plt.subplots(figsize=(max(5.0, 2.0 * len(domains)), 3.4))
        bars(ax, tau, "τ (s)")
        ax.set_title("learning time per domain and method")
        ax.legend(fontsize=7)
        fig.tight_layout()
        written.append(_save(fig, out / "tau.png"))
        plt.close(fig)
        methods = methods_all
    return written


def _save(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return write_bytes(path, buf.getvalue())
