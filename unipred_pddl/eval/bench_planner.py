"""Built-in planner vs Fast Downward on the benchmark pairs (benchmarks/pddl), side by side in one run.

Both are timed end to end as a user runs them — a fresh process per task: ``unipred plan``
(read + ground + search in Python) against Fast Downward's driver (translator + search, each its
own process). Runs alternate per pair so machine noise hits both alike. For the built-in planner
the JSON output also splits its time into start-up, reading, grounding and search, which says
where the time goes.

    python -m unipred_pddl.eval.bench_planner [--timeout 60] [--only small] [--out bench.md]
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ..planning.fd import solve_files

SMALL_MAX_STEPS = 60


@dataclass
class Row:
    pair: str
    ref_steps: int | None
    ours_status: str = ""
    ours_seconds: float = float("nan")
    ours_length: int | None = None
    ours_ground: float = float("nan")
    ours_search: float = float("nan")
    fd_status: str = ""
    fd_seconds: float = float("nan")
    fd_length: int | None = None


def find_benchmarks() -> Path:
    """The benchmark set (``benchmarks/pddl``, or ``$UNIPRED_BENCHMARKS``); exits with the reason
    when it is not there."""
    from ..errors import UnipredError
    from ..pddl_io.bench import find_benchmarks as locate

    try:
        return locate()
    except UnipredError as e:
        raise SystemExit(f"benchmarks not found: {e}") from None


def load_pairs(bench: Path, only: str) -> list[tuple[str, Path, Path, int | None]]:
    out = []
    with open(bench / "REFERENCE_RESULTS.tsv", newline="") as f:
        for r in csv.DictReader(f, delimiter="\t"):
            if r["fd_lama_first"] in ("translate-error", "unsupported"):
                continue
            steps = _ref_steps(bench, r["dir"], r["problem"])
            if only == "small" and (r["fd_lama_first"] != "solved" or steps is None or steps > SMALL_MAX_STEPS):
                continue
            out.append((f"{r['dir']}/{r['problem']}", bench / r["dir"] / r["domain"],
                        bench / r["dir"] / r["problem"], steps))
    return out


def _ref_steps(bench: Path, d: str, problem: str) -> int | None:
    p = bench / "plans-fd" / d / (Path(problem).stem + ".plan")
    if not p.exists():
        return None
    return sum(1 for ln in p.read_text().splitlines() if ln.strip().startswith("("))


def run_ours(domain: Path, problem: Path, timeout: float) -> tuple[str, float, int | None, float, float]:
    cmd = [sys.executable, "-m", "unipred_pddl.cli", "plan", str(domain), str(problem),
           "--timeout", str(timeout), "--json"]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout + 30)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0, None, float("nan"), float("nan")
    wall = time.perf_counter() - t0
    try:
        out = json.loads(proc.stdout.strip().splitlines()[-1])
    except (json.JSONDecodeError, IndexError):
        return "error", wall, None, float("nan"), float("nan")
    st = out.get("stats", {})
    length = out.get("length") if out.get("status") == "solved" else None
    return (out.get("status", "error"), wall, length, float(st.get("ground_seconds", "nan")),
            float(st.get("search_seconds", "nan")))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--only", choices=["small", "all"], default="small",
                    help="small: FD-solved pairs whose reference plan has <= 60 steps")
    ap.add_argument("--out", type=Path, default=None, help="also write the Markdown table here")
    args = ap.parse_args(argv)
    bench = find_benchmarks()
    rows: list[Row] = []
    pairs = load_pairs(bench, args.only)
    for i, (name, dom, prob, steps) in enumerate(pairs):
        row = Row(name, steps)
        # alternate which planner goes first, so drifting machine load hits both alike
        order = ("ours", "fd") if i % 2 == 0 else ("fd", "ours")
        for who in order:
            if who == "ours":
                (row.ours_status, row.ours_seconds, row.ours_length, row.ours_ground,
                 row.ours_search) = run_ours(dom, prob, args.timeout)
            else:
                fd = solve_files(dom, prob, timeout=args.timeout)
                row.fd_status, row.fd_seconds = fd.status, fd.seconds
                row.fd_length = len(fd.plan) if fd.solved else None
        rows.append(row)
        print(f"[{i + 1}/{len(pairs)}] {name}: ours {row.ours_status} {row.ours_seconds:.3f}s, "
              f"fd {row.fd_status} {row.fd_seconds:.3f}s", file=sys.stderr, flush=True)
    table = render(rows)
    print(table)
    if args.out:
        args.out.write_text(table + "\n")
    return 0


def render(rows: list[Row]) -> str:
    lines = [
        "| pair | ref steps | ours | ours s | ours len | ground s | search s | FD | FD s | FD len | ours/FD |",
        "|---|---:|---|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    for r in rows:
        ratio = r.ours_seconds / r.fd_seconds if r.fd_seconds > 0 else float("nan")
        lines.append(
            f"| {r.pair} | {r.ref_steps if r.ref_steps is not None else '-'} | {r.ours_status} | "
            f"{r.ours_seconds:.3f} | {r.ours_length if r.ours_length is not None else '-'} | "
            f"{r.ours_ground:.3f} | {r.ours_search:.3f} | {r.fd_status} | {r.fd_seconds:.3f} | "
            f"{r.fd_length if r.fd_length is not None else '-'} | {ratio:.2f} |"
        )
    both = [r for r in rows if r.ours_status == "solved" and r.fd_status == "solved"]
    solved_ours = sum(r.ours_status == "solved" for r in rows)
    solved_fd = sum(r.fd_status == "solved" for r in rows)
    lines.append("")
    lines.append(f"pairs: {len(rows)}; solved: built-in {solved_ours}, Fast Downward {solved_fd}; both {len(both)}")
    if both:
        med_ours = statistics.median(r.ours_seconds for r in both)
        med_fd = statistics.median(r.fd_seconds for r in both)
        faster = sum(r.ours_seconds < r.fd_seconds for r in both)
        lines.append(
            f"median end-to-end seconds on pairs both solve: built-in {med_ours:.3f}, FD {med_fd:.3f}; "
            f"ratio built-in/FD {med_ours / med_fd:.2f}; built-in faster on {faster}/{len(both)}"
        )
        med_g = statistics.median(r.ours_ground for r in both)
        med_s = statistics.median(r.ours_search for r in both)
        lines.append(f"built-in median split: grounding {med_g:.3f}s, search {med_s:.3f}s, "
                     f"the rest is process start-up and reading")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
