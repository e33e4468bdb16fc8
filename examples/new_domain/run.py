"""Add a domain to unipred-pddl without editing the package, then make oracle demonstrations of it.

    python examples/new_domain/run.py [--n 5] [--split train] [--seed 0] [--out DIR] [--png FILE]

Steps shown: register the env module by name, read its partial PDDL (what learning gets), solve
sampled tasks with the toolkit's oracle bilevel planner (oracle PDDL + oracle classifiers + oracle
samplers + the simulator), and save the demonstrations in the toolkit's dataset format.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # so that "sort_env" imports; a real user's package would be installed

from envs2d import make_env, register_env  # noqa: E402
from envs2d.oracle import collect_demos  # noqa: E402
from unipred_pddl.data import load_dataset  # noqa: E402
from unipred_pddl.pddl_io import read_domain  # noqa: E402

# One line makes the domain known by name to everything that takes a domain name.
register_env("sort", "sort_env:SortEnv")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=5, help="demonstrations to generate")
    ap.add_argument("--split", default="train", choices=["train", "test"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="dataset folder (default: a temporary one)")
    ap.add_argument("--png", type=Path, default=None, help="also render the last demo's final state")
    args = ap.parse_args(argv)

    env = make_env("sort")
    partial = read_domain(env.partial_pddl_path)
    print(f"domain {env.name}: types {[t.name for t in env.types]}, "
          f"controllers {[c.name for c in env.controllers]}, given {[p.name for p in partial.predicates]}")

    t0 = time.perf_counter()
    ds, stats = collect_demos(env, args.split, args.n, args.seed)
    dt = time.perf_counter() - t0
    out = args.out or Path(tempfile.mkdtemp(prefix="sort-demos-"))
    ds.save(out)
    back = load_dataset(out)
    lengths = [len(t) for t in back]
    print(f"{len(back)} demonstrations ({stats['failed']} oracle failures) in {dt:.2f}s, "
          f"plan lengths {lengths}, saved to {out}")
    for a in back.trajectories[0].actions:
        print("  ", a)
    if args.png is not None:
        last = ds.trajectories[-1]
        env.render(last.states[-1]).save(args.png)
        print(f"rendered {args.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
