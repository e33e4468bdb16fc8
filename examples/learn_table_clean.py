"""Learn a symbolic world model for Table Clean from fresh demonstrations, evaluate it, export PDDL.

    python examples/learn_table_clean.py [--demos 20] [--tasks 10] [--out runs/table_clean]

Stages (each checkpointed in the run folder; rerunning resumes): oracle demonstrations → predicate
invention (the ``offline`` proposer by default; ``enumerate`` is the bottom-up baseline) →
derived-aware selection → operators and samplers. Then bilevel planning on unseen test tasks
(3 toys) and a PDDL export that Fast Downward solves (see plan_learned_domain_with_fd.py).
No network, key or GPU.

It prints a short summary (stages with their times, the selected predicates, test success) and a
progress bar per stage while it works (plain lines when stderr is not a terminal); every event,
down to each selection candidate's score, is in RUN/log.txt. ``-v`` shows those events here too.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from rich.console import Console

from envs2d import make_env
from unipred_pddl.api import learn
from unipred_pddl.cli.progress import console_display
from unipred_pddl.eval.learned import EVAL_OFFSET, EvalConfig, evaluate_run, markdown_table
from unipred_pddl.learning.config import DataConfig, LearnConfig, ProposerConfig


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=20)
    ap.add_argument("--tasks", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("runs/table_clean"))
    ap.add_argument("--proposer", default=None,
                    help="enumerate | offline | llm (default: llm if UNIPRED_LLM_BASE_URL is set, else offline)")
    ap.add_argument("-v", "--verbose", action="store_true", help="show every event (also in RUN/log.txt)")
    args = ap.parse_args()
    if args.proposer is None:
        from unipred_pddl.learning.proposers.llm import default_proposer

        args.proposer = default_proposer()
    console = Console()
    env = make_env("table_clean")

    console.rule("[bold]1. learn")
    cfg = LearnConfig(seed=args.seed, data=DataConfig(domain="table_clean", demos=args.demos),
                      proposer=ProposerConfig(name=args.proposer))
    verbosity = 1 if args.verbose else 0
    with console_display(verbosity):
        model = learn(cfg, args.out, env).model
    metrics = json.loads((args.out / "metrics.json").read_text())
    console.print(f"invention  {metrics.get('tau_predinv_s', 0.0):6.1f} s   {metrics.get('pool_size', 0)} predicates "
                  f"accepted of {metrics.get('classifier_trainings', 0)} trainings")
    console.print(f"selection  {metrics.get('tau_predsel_s', 0.0):6.1f} s   selected: "
                  f"{', '.join(metrics['selected_predicates']) or '(none)'} (J={metrics.get('selection_J', 0.0):.3g})")
    console.print(f"skills     {metrics.get('tau_skill_s', 0.0):6.1f} s   {metrics.get('operators', 0)} operators")
    console.print(f"(unipred-pddl {metrics.get('unipred_version')}; every event in {args.out / 'log.txt'})")

    console.rule("[bold]2. evaluate on unseen test tasks")
    with console_display(verbosity):
        res = evaluate_run(args.out, EvalConfig("test", args.tasks, args.seed), env)
    console.print(f"test success: {res['solved']}/{res['tasks']} ({100 * res['success_rate']:.0f}%) in "
                  f"{res['seconds']:.1f} s")
    console.print(markdown_table(res))

    console.rule("[bold]3. export PDDL")
    problems = []
    for split in ("train", "test"):
        for k in range(3):
            t = env.sample_task(split, np.random.default_rng([args.seed, EVAL_OFFSET + k]))
            problems.append((f"{split}-{k}", env.observe(t.init), t.goal))
    paths = model.export_pddl(args.out / "pddl", problems)
    console.print(f"{paths[0]} and {len(paths) - 1} problems")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
