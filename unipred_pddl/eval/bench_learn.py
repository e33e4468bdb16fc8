"""``make bench-learn``: learn every domain (seed 0) and evaluate on train and test tasks.

    python -m unipred_pddl.eval.bench_learn [--domains table_clean,tools] [--tasks 50] [--probes K] [--out runs/bench]

Per domain: a run folder ``OUT/<domain>`` (resumable), ``eval_train.json`` / ``eval_test.json``, and one
Markdown table ``OUT/bench_learn.md`` with success, τ and its breakdown, and classifier trainings,
next to the paper's UniPred numbers. A benchmark, not a test: it takes long.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from unipred_pddl.api import learn
from unipred_pddl.eval.learned import EvalConfig, evaluate_run
from unipred_pddl.learning.config import DataConfig, LearnConfig, ProposerConfig

if TYPE_CHECKING:
    from envs2d import Env

# the paper's demonstration counts and UniPred train/test success (%)
DEMOS = {"satellites": 500, "blocks": 500, "tools": 500, "packing": 50, "table_clean": 50}
PAPER = {"satellites": (99.6, 95.2), "blocks": (99.2, 81.6), "tools": (100.0, 100.0),
         "packing": (100.0, 100.0), "table_clean": (96.0, 93.4)}


def _evaluation(run: Path, config: EvalConfig, env: Env) -> dict[str, Any]:
    """The run's ``eval_<split>.json`` when it was made with these tasks, seed and planner settings,
    else a new evaluation (a rerun of the benchmark only collects the table; after a change of the
    planner it evaluates again, without learning again)."""
    done = run / f"eval_{config.split}.json"
    if done.is_file():
        res = json.loads(done.read_text())
        made = res.get("config", {})
        if res.get("tasks") == config.tasks and made.get("seed") == config.seed \
                and made.get("bilevel") == asdict(config.bilevel):
            return res
    return evaluate_run(run, config, env)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domains", default=",".join(DEMOS))
    ap.add_argument("--tasks", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--proposer", default="offline", help="offline (default, no network) | enumerate | llm")
    ap.add_argument("--demos", type=int, default=None, help="override the paper's demonstration counts")
    ap.add_argument("--probes", type=int, default=0,
                    help="random controller tries per demonstration (data.probes; not the paper's setting)")
    ap.add_argument("--probe-walk", type=int, default=1, help="tries per walk of the probes (data.probe_walk)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench_learn"))
    args = ap.parse_args()
    from envs2d.registry import UnknownEnvError, make_env

    rows = ["| domain | demos | train % | test % | paper train/test % | τ s | τ inv / sel / skill s | "
            "classifier trainings |", "|---|---:|---:|---:|---|---:|---|---:|"]
    for d in [x for x in args.domains.split(",") if x]:
        try:
            env = make_env(d)
        except (UnknownEnvError, ModuleNotFoundError) as e:
            rows.append(f"| {d} | - | - | - | - | - | not available: {e} | - |")
            continue
        n = args.demos or DEMOS.get(d, 50)
        run = args.out / d
        try:
            def progress(stage: str, msg: str, d: str = d) -> None:
                print(f"[{d}] {stage}: {msg}", flush=True)

            data = DataConfig(domain=d, demos=n, probes=args.probes, probe_walk=args.probe_walk)
            learn(LearnConfig(seed=args.seed, data=data,
                              proposer=ProposerConfig(name=args.proposer)), run, env, progress=progress)
            res = {s: _evaluation(run, EvalConfig(s, args.tasks, args.seed), env) for s in ("train", "test")}
        except Exception as e:  # a benchmark row, not a crash: say what failed
            rows.append(f"| {d} | {n} | - | - | {PAPER.get(d, '-')} | - | failed: {type(e).__name__}: {e} | - |")
            continue
        m = json.loads((run / "metrics.json").read_text())
        p = PAPER.get(d)
        tr, te = 100 * res["train"]["success_rate"], 100 * res["test"]["success_rate"]
        taus = " / ".join(f"{m.get(k, 0):.0f}" for k in ("tau_predinv_s", "tau_predsel_s", "tau_skill_s"))
        paper = f"{p[0]} / {p[1]}" if p else "-"
        rows.append(f"| {d} | {n} | {tr:.1f} | {te:.1f} | {paper} | {m.get('tau_total_s', 0):.0f} | {taus} "
                    f"| {m.get('classifier_trainings', 0)} |")
    table = "\n".join(rows) + "\n"
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_learn.md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
