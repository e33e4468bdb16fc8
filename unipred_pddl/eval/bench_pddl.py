"""Sweep the PDDL benchmark set (benchmarks/pddl) with the built-in planner: read, solve, validate (ours + VAL).

For each of the pairs in REFERENCE_RESULTS.tsv: read the files, plan with the built-in planner
(default: lazy GBFS alternating hAdd and hFF, preferred operators, 60 s), validate the plan with our validator and
with VAL, and print one table row; totals at the end. Pairs the reader refuses (numeric fluents,
object fluents, ...) are listed with the reader's located message.

    python -m unipred_pddl.eval.bench_pddl [--time-limit 60] [--only SUBSTRING] [--small]
        [--search gbfs|astar] [--heuristic hadd+hff|hadd|hff|hmax|goalcount|blind] [--no-val] [--json FILE]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import tempfile
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

SMALL_MAX_STEPS = 60


@dataclass
class Row:
    pair: str
    fd_result: str
    fd_steps: int | None
    status: str = ""  # solved | unsolvable | budget-exhausted | read-error | error
    steps: int | None = None
    cost: float | None = None
    read_s: float = 0.0
    ground_s: float = 0.0
    search_s: float = 0.0
    ours_valid: bool | None = None
    val_valid: bool | None = None
    note: str = ""

    @property
    def small(self) -> bool:
        return self.fd_result == "solved" and self.fd_steps is not None and self.fd_steps <= SMALL_MAX_STEPS

    @property
    def total_s(self) -> float:
        return self.read_s + self.ground_s + self.search_s


def find_benchmarks() -> Path:
    """The benchmark set (``benchmarks/pddl``, or ``$UNIPRED_BENCHMARKS``); exits with the reason
    when it is not there."""
    from ..errors import UnipredError
    from ..pddl_io.bench import find_benchmarks as locate

    try:
        return locate()
    except UnipredError as e:
        raise SystemExit(f"benchmarks not found: {e}") from None


def _plan_steps(path: Path) -> int:
    n = 0
    for line in path.read_text().splitlines():
        line = line.split(";", 1)[0].strip()
        if line.startswith("("):
            n += 1
    return n


def run_pair(bench: Path, r: dict[str, str], args: argparse.Namespace) -> Row:
    from ..pddl_io import PDDLError, read_task
    from ..planning import plan, run_val, validate_plan
    from ..planning.validate import ValNotInstalledError

    fd_plan = bench / "plans-fd" / r["dir"] / (Path(r["problem"]).stem + ".plan")
    row = Row(f"{r['dir']}/{r['problem']}", r["fd_lama_first"], _plan_steps(fd_plan) if fd_plan.exists() else None)
    dom, prob = bench / r["dir"] / r["domain"], bench / r["dir"] / r["problem"]
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            task = read_task(dom, prob)
    except PDDLError as e:
        row.status, row.note = "read-error", str(e).splitlines()[0][-110:]
        return row
    row.read_s = time.perf_counter() - t0
    try:
        res = plan(task, args.search, args.heuristic, time_limit=args.time_limit)
    except Exception as e:  # a benchmark sweep reports and goes on
        row.status, row.note = "error", f"{type(e).__name__}: {e}"[:110]
        return row
    row.status, row.ground_s, row.search_s = res.status, res.stats.ground_seconds, res.stats.search_seconds
    if not res.solved:
        row.note = res.reason
        return row
    assert res.plan is not None  # a solved result has a plan
    row.steps, row.cost = len(res), res.cost
    row.ours_valid = validate_plan(task, res.plan).valid
    if not args.no_val:
        with tempfile.TemporaryDirectory() as tmp:
            pf = Path(tmp) / "plan"
            pf.write_text("".join(f"{s}\n" for s in res.plan))
            try:
                v = run_val(dom, prob, pf)
                row.val_valid = v.valid
                if v.valid is None:
                    row.note = v.reason[:110]
            except ValNotInstalledError as e:
                row.note = str(e)[:110]
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--only", default="", help="only pairs whose dir/problem contains this")
    ap.add_argument("--small", action="store_true", help="only small pairs (FD solved, plan <= 60 steps)")
    ap.add_argument("--search", default="gbfs", choices=["gbfs", "astar"])
    ap.add_argument("--heuristic", default="hadd+hff",
                    choices=["hadd+hff", "hadd", "hff", "hmax", "goalcount", "blind"])
    ap.add_argument("--no-val", action="store_true", help="skip VAL")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    bench = find_benchmarks()
    with open(bench / "REFERENCE_RESULTS.tsv", newline="") as f:
        rows_in = [r for r in csv.DictReader(f, delimiter="\t") if args.only in f"{r['dir']}/{r['problem']}"]

    from rich.console import Console
    from rich.table import Table

    console = Console(width=None if os.isatty(1) else 220)
    rows: list[Row] = []
    for r in rows_in:
        row = run_pair(bench, r, args)
        if args.small and not row.small:
            continue
        rows.append(row)
        console.print(f"[dim]{row.pair}: {row.status} {row.total_s:.2f}s[/dim]")

    def yn(x: bool | None) -> str:
        return "-" if x is None else ("[green]ok[/green]" if x else "[red]NO[/red]")

    table = Table(title=f"built-in planner ({args.search}, {args.heuristic}, {args.time_limit:g} s) on {bench}")
    for col in ("pair", "FD", "FD steps", "status", "steps", "cost", "read s", "ground s", "search s",
                "ours", "VAL", "note"):
        table.add_column(col, overflow="fold")
    for row in rows:
        table.add_row(row.pair, row.fd_result, str(row.fd_steps or "-"), row.status, str(row.steps or "-"),
                      "-" if row.cost is None else f"{row.cost:g}", f"{row.read_s:.3f}", f"{row.ground_s:.3f}",
                      f"{row.search_s:.3f}", yn(row.ours_valid), yn(row.val_valid), row.note)
    console.print(table)
    solved = [r for r in rows if r.status == "solved"]
    small = [r for r in rows if r.small]
    small_ok = [r for r in small if r.status == "solved" and r.ours_valid and (args.no_val or r.val_valid)]
    console.print(f"pairs {len(rows)}; read errors {sum(r.status == 'read-error' for r in rows)}; "
                  f"solved {len(solved)}; ours-valid {sum(bool(r.ours_valid) for r in solved)}; "
                  f"VAL-valid {sum(bool(r.val_valid) for r in solved)}")
    console.print(f"small pairs (FD solved, <= {SMALL_MAX_STEPS} steps): {len(small)}; solved and valid "
                  f"(ours{'' if args.no_val else ' and VAL'}): {len(small_ok)}")
    if solved:
        tot = [r.total_s for r in solved]
        console.print(f"solved pairs: median read+ground+search {statistics.median(tot):.3f} s, "
                      f"total {sum(tot):.1f} s")
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in rows], indent=1))
    return 0 if len(small_ok) == len(small) else 1


if __name__ == "__main__":
    raise SystemExit(main())
