"""The shipped PDDL benchmark set, and a read-time benchmark over it: ``python -m unipred_pddl.pddl_io.bench``.

``find_benchmarks()`` locates the benchmark set (``benchmarks/pddl`` in the repository, or the folder
named by ``$UNIPRED_BENCHMARKS``); the tests, ``make bench-pddl`` and ``make bench-planner`` all use it.

The benchmark: per pair, the best (CPU time) of ``--repeat`` in-process reads of domain + problem
(parse and translate), and the write + re-read time; then a summary, and the cost of a fresh process
importing ``unipred_pddl.pddl_io`` (what every ``unipred`` call pays before it reads anything).
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

from ..errors import InputError, ToolMissingError
from ..logic import Domain, Problem
from . import PDDLError, parse_domain, parse_problem, read_domain, read_problem, write_domain, write_problem

BENCHMARKS_ENV = "UNIPRED_BENCHMARKS"
REPO_BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks" / "pddl"


def find_benchmarks() -> Path:
    """The PDDL benchmark folder (the one holding ``MANIFEST.tsv``): ``$UNIPRED_BENCHMARKS`` when
    set, else ``benchmarks/pddl`` in the repository. It ships with the repository, not with an
    installed wheel; there, point ``UNIPRED_BENCHMARKS`` at a copy."""
    env = os.environ.get(BENCHMARKS_ENV)
    if env:
        path = Path(env)
        if not (path / "MANIFEST.tsv").is_file():
            raise InputError(f"{BENCHMARKS_ENV}={env}: no MANIFEST.tsv there (expected a copy of the "
                             "repository's benchmarks/pddl)")
        return path
    if not (REPO_BENCHMARKS / "MANIFEST.tsv").is_file():
        raise ToolMissingError(f"the PDDL benchmark set is not at {REPO_BENCHMARKS}: it ships with the "
                               f"repository (benchmarks/pddl); set {BENCHMARKS_ENV} to a copy of it")
    return REPO_BENCHMARKS


def _pairs(bench: Path) -> list[tuple[str, Path, Path]]:
    with open(bench / "MANIFEST.tsv", newline="") as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    return [(f"{r['dir']}/{r['problem']}", bench / r["dir"] / r["domain"], bench / r["dir"] / r["problem"])
            for r in rows]


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _best(fn: Callable[[], object], repeat: int, clock: Callable[[], float] = time.process_time) -> float:
    """Best of ``repeat`` runs; CPU time by default, so other jobs on the machine do not count."""
    best = float("inf")
    for _ in range(repeat):
        t = clock()
        fn()
        best = min(best, clock() - t)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", type=Path, default=None,
                    help=f"the benchmark folder (default: ${BENCHMARKS_ENV}, else benchmarks/pddl)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args(argv)
    bench = args.bench if args.bench is not None else find_benchmarks()
    warnings.simplefilter("ignore")
    reads: list[tuple[str, float, int]] = []
    rejected = 0
    total = time.perf_counter()
    for name, dpath, ppath in _pairs(bench):
        try:
            d = read_domain(dpath)
            p = read_problem(ppath, d)
        except PDDLError:
            rejected += 1
            continue

        def read(dpath: Path = dpath, ppath: Path = ppath) -> None:
            read_problem(ppath, read_domain(dpath))

        def round_trip(d: Domain = d, p: Problem = p) -> None:
            d2 = parse_domain(write_domain(d))
            parse_problem(write_problem(p), d2)

        t_read, t_rt = _best(read, args.repeat), _best(round_trip, args.repeat)
        size = dpath.stat().st_size + ppath.stat().st_size
        reads.append((name, t_read, size))
        if args.verbose:
            print(f"{t_read * 1e3:8.2f} ms read {t_rt * 1e3:8.2f} ms write+read {size / 1024:7.1f} KiB  {name}")
    elapsed = time.perf_counter() - total
    ms = sorted(r[1] * 1e3 for r in reads)
    small = [r[1] * 1e3 for r in reads if r[2] <= 20_000]
    print(f"pairs read: {len(reads)}, rejected with PDDLError: {rejected}, sweep {elapsed:.1f} s "
          f"(best of {args.repeat} per pair)")
    print(f"read domain+problem (CPU): median {statistics.median(ms):.2f} ms, max {ms[-1]:.2f} ms; "
          f"pairs <= 20 KiB: {len(small)}, median {statistics.median(small):.2f} ms, max {max(small):.2f} ms")
    slowest = max(reads, key=lambda r: r[1])
    print(f"slowest: {slowest[0]} ({slowest[2] / 1024:.0f} KiB) {slowest[1] * 1e3:.1f} ms")
    start = _best(lambda: subprocess.run([sys.executable, "-c", "import unipred_pddl.pddl_io"], check=True),
                  args.repeat, _children_cpu)
    bare = _best(lambda: subprocess.run([sys.executable, "-c", "pass"], check=True), args.repeat, _children_cpu)
    print(f"fresh process importing unipred_pddl.pddl_io: best {start * 1e3:.0f} ms CPU "
          f"(python alone: {bare * 1e3:.0f} ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
