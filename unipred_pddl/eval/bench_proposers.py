"""``make bench-proposers``: the ``offline`` proposer against ``enumerate`` (the IVNTR baseline).

Per domain (Satellites, Blocks, Table Clean by default), seed 0, the same demonstrations for both
proposers, the whole pipeline (invention, derived-aware selection, operators and samplers) and
evaluation on train and test tasks. The table reports classifier trainings, τ_predinv (invention
wall time), the selected predicates and train/test success, side by side, with the ratios.

    python -m unipred_pddl.eval.bench_proposers --out runs/bench_proposers [--domains ...]
        [--demos 50] [--tasks 50] [--seed 0] [--proposers offline enumerate]

Each (domain, proposer) run is a resumable run folder ``OUT/<domain>/<proposer>`` (evaluations
included), so a rerun skips what is done and only collects the table; both proposers of a domain
learn from the same demonstrations (``OUT/<domain>/data``). Results: ``OUT/results.json`` and
``OUT/results.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

DOMAINS = ("satellites", "blocks", "table_clean")
PROPOSERS = ("offline", "enumerate")


def _describe_selected(run: Path) -> list[str]:
    """Selected predicates with the effects of the basic ones (from the invention stage)."""
    metrics = json.loads((run / "metrics.json").read_text())
    selected = list(metrics.get("selected_predicates", []))
    effects: dict[str, str] = {}
    inv = run / "stages" / "invention.json"
    if inv.is_file():
        from unipred_pddl.learning.effects import EffectHypothesis

        doc = json.loads(inv.read_text())
        for p in (doc.get("summary", doc)).get("pool", []):
            effects[p["name"]] = EffectHypothesis.from_json(p["hypothesis"]).describe()
    return [f"{n} {effects[n]}" if n in effects else n for n in selected]


def run_one(out: Path, domain: str, proposer: str, demos: int, tasks: int, seed: int,
            data: Path | None) -> dict[str, Any]:
    import torch

    from unipred_pddl.api import learn
    from unipred_pddl.eval.learned import EvalConfig, evaluate_run
    from unipred_pddl.learning.config import DataConfig, LearnConfig, ProposerConfig

    torch.set_num_threads(1)
    folder = out / domain / proposer
    cfg = LearnConfig(seed=seed, data=DataConfig(domain=domain, data=str(data) if data else None, demos=demos),
                      proposer=ProposerConfig(name=proposer))
    t0 = time.perf_counter()
    learn(cfg, folder, progress=lambda stage, msg: print(f"[{domain}/{proposer}] {stage}: {msg}",
                                                        file=sys.stderr, flush=True))
    learn_s = time.perf_counter() - t0
    row: dict[str, Any] = {"domain": domain, "proposer": proposer, "learn_s": learn_s}
    m = json.loads((folder / "metrics.json").read_text())
    row.update({k: m.get(k) for k in ("classifier_trainings", "tau_predinv_s", "tau_predsel_s", "tau_skill_s",
                                      "pool_size", "selected_predicates")})
    row["selected"] = _describe_selected(folder)
    for split in ("train", "test"):
        done = folder / f"eval_{split}.json"
        res = json.loads(done.read_text()) if done.is_file() else {}
        if res.get("tasks") != tasks or res.get("config", {}).get("seed") != seed:  # a rerun reuses evaluations
            res = evaluate_run(folder, EvalConfig(split, tasks, seed))
        row[f"{split}_success"] = res["success_rate"]
    return row


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    lines = ["| domain | proposer | classifier trainings | τ_predinv (s) | pool | selected | train success | "
             "test success |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['domain']} | {r['proposer']} | {r['classifier_trainings']} | "
                     f"{r['tau_predinv_s']:.1f} | {r['pool_size']} | {len(r['selected_predicates'] or [])} | "
                     f"{100 * r['train_success']:.1f}% | {100 * r['test_success']:.1f}% |")
    by = {(r["domain"], r["proposer"]): r for r in rows}
    ratios = []
    for d in dict.fromkeys(r["domain"] for r in rows):
        a, b = by.get((d, "offline")), by.get((d, "enumerate"))
        if a and b and a["classifier_trainings"] and a["tau_predinv_s"]:
            ratios.append(f"| {d} | {b['classifier_trainings'] / a['classifier_trainings']:.1f}x | "
                          f"{b['tau_predinv_s'] / a['tau_predinv_s']:.1f}x |")
    if ratios:
        lines += ["", "| domain | enumerate / offline trainings | enumerate / offline τ_predinv |",
                  "|---|---:|---:|", *ratios]
    lines += ["", "Selected predicates (basic ones with their effects):", ""]
    for r in rows:
        lines.append(f"- {r['domain']} / {r['proposer']}: " + "; ".join(r["selected"] or ["(none)"]))
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bench_proposers"))
    ap.add_argument("--domains", nargs="+", default=list(DOMAINS))
    ap.add_argument("--proposers", nargs="+", default=list(PROPOSERS))
    ap.add_argument("--demos", type=int, default=50)
    ap.add_argument("--tasks", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for d in args.domains:
        data = _shared_data(args.out, d, args.demos, args.seed)
        for p in args.proposers:
            rows.append(run_one(args.out, d, p, args.demos, args.tasks, args.seed, data))
            (args.out / "results.json").write_text(json.dumps(rows, indent=1) + "\n")
    text = markdown(rows)
    (args.out / "results.md").write_text(text)
    print(text, end="")
    return 0


def _shared_data(out: Path, domain: str, demos: int, seed: int) -> Path:
    """One set of demonstrations per domain, used by every proposer."""
    folder = out / domain / "data"
    if not (folder / "manifest.json").is_file():
        from envs2d.oracle import collect_demos
        from envs2d.registry import make_env

        ds, _ = collect_demos(make_env(domain), "train", demos, seed)
        ds.save(folder)
    return folder


if __name__ == "__main__":
    raise SystemExit(main())
