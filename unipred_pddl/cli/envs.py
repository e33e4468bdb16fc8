"""``unipred demos`` (oracle demonstrations as a dataset), ``unipred render`` (pictures, GIFs),
``unipred envs`` (the known environments) and ``unipred partial-pddl`` (an env's partial domain).

pymunk, numpy and Pillow are imported inside the commands, so start-up stays light.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from envs2d import Env


def _env(domain: str) -> Env:
    from envs2d import UnknownEnvError, make_env

    try:
        return make_env(domain)
    except UnknownEnvError as e:
        print(f"error: {e}", file=sys.stderr)
        raise typer.Exit(2) from None


def _writable(folder: Path) -> None:
    from unipred_pddl.outputs import OutputError, check_writable

    try:
        check_writable(folder)
    except OutputError as e:
        print(f"error: {e}", file=sys.stderr)
        raise typer.Exit(2) from None


def _check_split(split: str) -> None:
    if split not in ("train", "test"):
        print(f"error: --split must be 'train' or 'test', got {split!r}", file=sys.stderr)
        raise typer.Exit(2)


def demos_cmd(
    domain: Annotated[str, typer.Option(help="environment name (see envs2d.available_envs) or module:Class")],
    out: Annotated[Path, typer.Option(help="dataset folder to write")],
    split: Annotated[str, typer.Option(help="task distribution: train or test")] = "train",
    n: Annotated[int, typer.Option(help="number of demonstrations")] = 50,
    seed: Annotated[int, typer.Option(help="task k is sampled with seed (seed, k)")] = 0,
    probes: Annotated[int, typer.Option(
        help="also record this many random controller tries per demonstration, whatever they do "
             "(the dataset's probes/, docs/dataset.md)")] = 0,
    probe_walk: Annotated[int, typer.Option(
        help="the probes come in walks of this many tries, each from the state the last one left")] = 1,
) -> None:
    """Solve N sampled tasks with the oracle bilevel planner and save them as a dataset."""
    import time

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from envs2d.oracle import collect_demos

    _check_split(split)
    if n < 1:
        print(f"error: --n must be at least 1, got {n}", file=sys.stderr)
        raise typer.Exit(2)
    if probes < 0 or probe_walk < 1:
        print(f"error: --probes must be 0 or more and --probe-walk 1 or more, got {probes} and {probe_walk}",
              file=sys.stderr)
        raise typer.Exit(2)
    env = _env(domain)
    _writable(out)
    t0 = time.perf_counter()
    with Progress(TextColumn(f"[bold]{domain}[/] {split} demos"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), transient=False) as bar:
        job = bar.add_task("demos", total=n)
        ds, stats = collect_demos(env, split, n, seed, progress=lambda: bar.advance(job), probes=probes,
                                  probe_walk=probe_walk)
    ds.meta.update(tasks=stats["tasks"], failed=stats["failed"])  # no timings: same seed, same files
    ds.save(out)
    dt = time.perf_counter() - t0
    steps = ds.num_transitions
    tries = f" and {len(ds.probes)} probes" if ds.probes else ""
    print(f"wrote {len(ds)} demonstrations ({steps} transitions){tries} to {out} in {dt:.1f}s "
          f"({len(ds) / max(dt, 1e-9):.1f} demos/s); oracle failures: {stats['failed']}")


def render_cmd(
    domain: Annotated[str, typer.Option(help="environment name or module:Class")],
    out: Annotated[Path, typer.Option(help="output picture (.png, or .gif with --gif)")],
    split: Annotated[str, typer.Option(help="task distribution: train or test")] = "train",
    seed: Annotated[int, typer.Option(help="task seed")] = 0,
    gif: Annotated[bool, typer.Option("--gif", help="animate an oracle rollout instead")] = False,
) -> None:
    """Render a sampled task's initial state, or with --gif an oracle rollout of it."""
    import numpy as np

    from envs2d.oracle import OracleSolver
    from envs2d.render import rollout_frames, save_gif, task_figure, task_title

    _check_split(split)
    env = _env(domain)
    _writable(out.parent)
    rng = np.random.default_rng(seed)
    task = env.sample_task(split, rng)

    title = task_title(env, task, seed)
    if not gif:
        task_figure(env, task, title=title).save(out, optimize=True)
        print(f"wrote {out}")
        return
    res = OracleSolver(env).solve(task, rng)
    save_gif(rollout_frames(env, task, res.states, res.actions, title), out)
    print(f"wrote {out} ({len(res.states)} frames; oracle {'solved' if res.solved else 'failed: ' + res.reason})")


def envs_cmd() -> None:
    """List the environments `--domain` accepts (a module:Class path works too)."""
    from envs2d.registry import available_envs, make_env

    for name in available_envs():
        try:
            env = make_env(name)
        except Exception as e:  # an environment whose optional dependency is missing: say so, list the rest
            print(f"{name}\tnot available: {type(e).__name__}: {e}")
            continue
        types = ", ".join(t.name for t in env.types)
        ctrls = ", ".join(c.name for c in env.controllers)
        print(f"{name}\ttypes: {types}\tcontrollers: {ctrls}")


def partial_pddl_cmd(
    domain: Annotated[str, typer.Option(help="environment name or module:Class")],
    out: Annotated[Path | None, typer.Option(help="file to write (default: print it)")] = None,
    force: Annotated[bool, typer.Option("--force", help="overwrite --out if it exists")] = False,
) -> None:
    """Write the partial PDDL of an environment from its Python declaration: types, given predicates
    and one empty action per controller (the file `partial.pddl` must agree with the env)."""
    from envs2d.partial import partial_pddl_text

    env = _env(domain)
    text = partial_pddl_text(env)
    if out is None:
        print(text, end="")
        return
    if out.exists() and not force:
        print(f"error: {out} exists (add --force to overwrite it)", file=sys.stderr)
        raise typer.Exit(2)
    _writable(out.parent)
    from unipred_pddl.outputs import write_text

    write_text(out, text)
    print(f"wrote {out} ({len(env.types)} types, {len(env.given_predicates)} given predicates, "
          f"{len(env.controllers)} actions)")


def register(app: typer.Typer) -> None:
    app.command("envs")(envs_cmd)
    app.command("partial-pddl")(partial_pddl_cmd)
    app.command("demos")(demos_cmd)
    app.command("render")(render_cmd)
