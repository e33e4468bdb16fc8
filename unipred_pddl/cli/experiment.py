"""``unipred experiment``: a grid of methods x domains x seeds, each cell a resumable folder
(``unipred_pddl.experiment``; docs/experiments.md). The experiment package, numpy, torch and ray
are imported inside the command, so other commands do not pay for them.

Exit codes: 0 every cell done or skipped, 1 some cell failed, 2 bad input.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from unipred_pddl.errors import EXIT_BAD_INPUT, EXIT_FAILED

if TYPE_CHECKING:
    from unipred_pddl.experiment.runner import Display


def _err(msg: str, code: int = EXIT_BAD_INPUT) -> typer.Exit:
    print(f"error: {msg}", file=sys.stderr)
    return typer.Exit(code)


def _split(text: str | None) -> list[str] | None:
    return None if text is None else [x.strip() for x in text.split(",") if x.strip()]


def _ints(text: str | None, flag: str) -> tuple[int, ...] | None:
    """``0,1,2`` or a range ``0-4``."""
    parts = _split(text)
    if parts is None:
        return None
    out: list[int] = []
    try:
        for p in parts:
            lo, dash, hi = p.partition("-")
            out += list(range(int(lo), int(hi) + 1)) if dash and lo else [int(p)]
    except ValueError:
        raise _err(f"{flag} {text}: expected integers separated by commas (or a range such as 0-4)") from None
    return tuple(out)


def experiment_cmd(
    domains: Annotated[str | None, typer.Option(help="comma-separated domains (default: the paper's five)")] = None,
    seeds: Annotated[str | None, typer.Option(help="seeds, e.g. 0,1 or 0-4 (default: 0-4)")] = None,
    methods: Annotated[str | None, typer.Option(
        help="comma-separated methods (default: every built-in one; --list-methods)")] = None,
    demos: Annotated[int | None, typer.Option(
        help="demonstrations per learning cell (default: the paper's count per domain)")] = None,
    tasks: Annotated[int | None, typer.Option(help="evaluation tasks per split, train and test (default: 50)")] = None,
    budget: Annotated[float | None, typer.Option(
        help="seconds per task: the overall planning deadline of a learned method (skeletons, refinement, "
             "replanning), the oracle's task-planning limit, a random rollout's time limit (default: 20)")] = None,
    out: Annotated[Path | None, typer.Option(help="grid folder (default: runs/experiment); a rerun resumes it")] = None,
    config: Annotated[Path | None, typer.Option(
        "--config", help="experiment TOML file (examples/experiments/paper.toml); flags override it")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", metavar="KEY=VALUE",
        help="a learning option for every learning method, e.g. --set invention.train.epochs=50 (repeatable)")] = None,
    address: Annotated[str | None, typer.Option(help="an existing Ray cluster (default: a local one)")] = None,
    cpus_per_cell: Annotated[float | None, typer.Option(help="CPUs one cell reserves on Ray (default: 1)")] = None,
    ray_cpus: Annotated[int | None, typer.Option(help="CPUs of the local Ray cluster (default: every core)")] = None,
    ray: Annotated[bool | None, typer.Option(
        "--ray/--no-ray", help="cells as Ray tasks (default: when ray is installed) or one after another here")] = None,
    plugin: Annotated[list[str] | None, typer.Option(
        "--plugin", metavar="MODULE", help="import MODULE first (it registers methods; repeatable)")] = None,
    list_methods: Annotated[bool, typer.Option("--list-methods", help="list the registered methods and exit")] = False,
    report: Annotated[bool, typer.Option(
        "--report", help="write the results of the cells finished so far and exit; computes nothing")] = False,
) -> None:
    """Run a grid of methods x domains x seeds; results.csv, results.md and plots in the grid folder.

    Every cell is a folder OUT/<domain>/<method>/seed<k>/ with a cell.json status; a finished cell is never recomputed and an interrupted one resumes at its unfinished stage."""  # noqa: E501 (typer keeps line breaks)
    from unipred_pddl.cli.learn import _put, _toml_value
    from unipred_pddl.errors import InputError
    from unipred_pddl.experiment.methods import get_method, method_names
    from unipred_pddl.experiment.runner import (
        ExperimentConfig,
        import_plugins,
        read_config,
        report_grid,
        run_grid,
        with_overrides,
    )

    try:
        tree: dict[str, Any] = read_config(config) if config is not None else {}
        import_plugins([*tree.get("plugins", []), *(plugin or [])])
        if list_methods:
            for name in method_names():
                print(f"{name:<18} {get_method(name).description}")
            return
        learn_tree = dict(tree.get("learn", {}))
        for item in set_ or []:
            key, eq, text = item.partition("=")
            if not eq or not key.strip():
                raise _err(f"--set {item}: expected KEY=VALUE, e.g. --set invention.train.epochs=50")
            _put(learn_tree, key.strip(), _toml_value(text.strip()), f"--set {item}")
        tree["learn"] = learn_tree
        cfg = ExperimentConfig.from_tree(tree, str(config) if config else "config")
        cfg = with_overrides(
            cfg, domains=_tuple(_split(domains)), seeds=_ints(seeds, "--seeds"), methods=_tuple(_split(methods)),
            demos=demos, tasks=tasks, budget=budget, out=None if out is None else str(out), address=address,
            cpus_per_cell=cpus_per_cell, ray_cpus=ray_cpus, ray=ray,
            plugins=(*cfg.plugins, *(plugin or [])) if plugin else None)
        if report:
            rows, left = report_grid(cfg)
            print(f"{len(rows)} of {len(rows) + len(left)} cells finished"
                  + (f"; results in {Path(cfg.out) / 'results.md'}" if rows else "")
                  + (f"; not finished: {', '.join(_cell_name(c) for c in left[:20])}"
                     + (f" and {len(left) - 20} more" if len(left) > 20 else "") if left else ""))
            return
        with _display() as show:
            rows = run_grid(cfg, show)
    except InputError as e:
        raise _err(str(e)) from None
    except ModuleNotFoundError as e:
        from unipred_pddl import cli

        raise _err(cli.missing_dependency(e), EXIT_FAILED) from None
    failed = [r for r in rows if r["status"] == "failed"]
    print(f"{len(rows)} cells: {sum(r['status'] == 'done' for r in rows)} done, {len(failed)} failed, "
          f"{sum(r['status'] == 'skipped' for r in rows)} skipped; results in {Path(cfg.out) / 'results.md'}")
    if failed:
        raise typer.Exit(EXIT_FAILED)


def _cell_name(c: Any) -> str:
    return f"{c.domain}/{c.method}/seed{c.seed}"


def _tuple(xs: list[str] | None) -> tuple[str, ...] | None:
    return None if xs is None else tuple(xs)


def _eta(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    s = max(0, round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


@contextmanager
def _display(stream: Any = None) -> Iterator[Display]:
    """A rich progress bar across cells on a terminal; plain lines otherwise."""
    from unipred_pddl.experiment.runner import GridState

    stream = stream if stream is not None else sys.stderr
    t0 = time.perf_counter()

    def counts(s: GridState) -> str:
        return (f"{s.finished}/{s.total} cells: {s.done} done, {s.running} running, {s.failed} failed, "
                f"{s.skipped} skipped, eta {_eta(s.eta())}")

    if not stream.isatty():
        def plain(s: GridState, msg: str) -> None:
            if msg:
                print(f"[{_eta(time.perf_counter() - t0)}] {counts(s)} | {msg}", file=stream, flush=True)

        yield plain
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bars = Progress(TextColumn("[bold]cells[/]"), BarColumn(bar_width=30), MofNCompleteColumn(),
                    TimeElapsedColumn(), TextColumn("{task.description}", markup=False),
                    console=Console(file=stream), transient=False)
    job: Any = None
    with bars:
        def live(s: GridState, msg: str) -> None:
            nonlocal job
            if job is None:
                job = bars.add_task("", total=s.total)
            bars.update(job, completed=s.finished,
                        description=f"{s.done} done, {s.running} running, {s.failed} failed, {s.skipped} skipped, "
                                    f"eta {_eta(s.eta())}")
            if msg and ": " in msg and not msg.endswith(": running"):
                bars.console.print(msg, markup=False, highlight=False)

        yield live


def register(app: typer.Typer) -> None:
    app.command("experiment")(experiment_cmd)
