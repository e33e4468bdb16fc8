"""Start-up of ``unipred plan`` against Fast Downward's driver on a trivial task (blocks, 4 blocks).

On a task this small both commands spend nearly all their time starting: interpreter, imports,
(for Fast Downward) the translator and search processes. Each is run as a user runs it, a fresh
process per run (``unipred plan DOMAIN PROBLEM``, the console script next to this interpreter, and
``python fast-downward.py DOMAIN PROBLEM --search <our default>``), alternating so machine noise
hits both alike; the medians of the wall times are printed. The children may write bytecode
caches (``PYTHONDONTWRITEBYTECODE`` is dropped from their environment), as an installed package has
them: without, every run compiles every module again.

    python -m unipred_pddl.eval.bench_startup [--runs 10] [--domain D --problem P]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..planning.fd import DEFAULT_SEARCH, driver_path


def _unipred() -> list[str]:
    """The ``unipred`` console script of this interpreter, else ``python -m unipred_pddl.cli``."""
    script = Path(sys.executable).with_name("unipred")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "unipred_pddl.cli"]


def _wall(cmd: list[str], cwd: Path) -> float:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stdout}{proc.stderr}")
    return wall


def main(argv: list[str] | None = None) -> int:
    from ..pddl_io.bench import find_benchmarks

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="runs of each command (default 10)")
    ap.add_argument("--domain", type=Path, default=None, help="default: benchmarks strips/blocks/domain.pddl")
    ap.add_argument("--problem", type=Path, default=None, help="default: strips/blocks/probBLOCKS-4-0.pddl")
    args = ap.parse_args(argv)
    blocks = find_benchmarks() / "strips" / "blocks"
    domain = (args.domain or blocks / "domain.pddl").resolve()
    problem = (args.problem or blocks / "probBLOCKS-4-0.pddl").resolve()
    ours = [*_unipred(), "plan", str(domain), str(problem)]
    fd = [sys.executable, str(driver_path()), str(domain), str(problem), "--search", DEFAULT_SEARCH]
    times: dict[str, list[float]] = {"unipred plan": [], "fast-downward.py": []}
    with tempfile.TemporaryDirectory() as work:
        cwd = Path(work)
        _wall(ours, cwd), _wall(fd, cwd)  # warm the file cache, write the bytecode caches
        for i in range(args.runs):
            pair = [("unipred plan", ours), ("fast-downward.py", fd)]
            for name, cmd in pair if i % 2 == 0 else pair[::-1]:
                times[name].append(_wall(cmd, cwd))
    print(f"{domain.parent.name}/{problem.name}, {args.runs} runs each, median (min-max) wall seconds:")
    for name, ts in times.items():
        print(f"  {name:17} {statistics.median(ts):.3f} ({min(ts):.3f}-{max(ts):.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
