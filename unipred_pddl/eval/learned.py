"""Evaluate a learned model by bilevel planning on sampled tasks; JSON results and a Markdown table.

Task ``k`` of an evaluation is sampled with the seed ``(seed, EVAL_OFFSET + k)``, disjoint from the
demonstrations' ``(seed, k)``, so ``--split train`` measures unseen tasks of the train distribution.
Success is the environment's given goal classifiers on the final simulator state. The results
record the unipred-pddl version and git commit that produced them; each task is logged under
``unipred.eval`` as a tick ``progress=(tasks done, tasks)`` (stage ``eval``).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from unipred_pddl import git_commit, version
from unipred_pddl.learning.bilevel import BilevelConfig, BilevelPlanner
from unipred_pddl.learning.model import LearnedModel, ModelFolderError
from unipred_pddl.outputs import check_writable, write_text

if TYPE_CHECKING:
    from envs2d import Env

EVAL_OFFSET = 1_000_000
log = logging.getLogger("unipred.eval")


@dataclass(frozen=True)
class EvalConfig:
    split: str = "test"
    tasks: int = 50
    seed: int = 0
    bilevel: BilevelConfig = field(default_factory=BilevelConfig)


def evaluate_model(model: LearnedModel, env: Env, config: EvalConfig = EvalConfig(),
                   progress: Callable[[int, bool], None] | None = None) -> dict[str, Any]:
    if config.split not in ("train", "test"):
        raise ValueError(f"split must be 'train' or 'test', got {config.split!r}")
    planner = BilevelPlanner(model, env, config.bilevel)
    rows = []
    t0 = time.perf_counter()
    for k in range(config.tasks):
        rng = np.random.default_rng([config.seed, EVAL_OFFSET + k])
        task = env.sample_task(config.split, rng)
        res = planner.solve(task.init, task.goal, rng, task.name or f"task{k}")
        rows.append({"task": k, "name": task.name, "scenario": task.meta.get("scenario"), **res.to_json()})
        log.debug("task %d (%s): %s in %.1f s", k, task.name or f"task{k}", "solved" if res.solved else "failed",
                  rows[-1]["seconds"], extra={"stage": "eval", "progress": (k + 1, config.tasks)})
        if progress is not None:
            progress(k, res.solved)
    n = len(rows)
    solved = sum(r["solved"] for r in rows)
    log.info("%s: %d of %d tasks solved in %.1f s", config.split, solved, n, time.perf_counter() - t0,
             extra={"stage": "eval", "finished": True})
    by_scenario: dict[str, dict[str, int]] = {}
    for r in rows:
        key = str(r["scenario"] or "all")
        d = by_scenario.setdefault(key, {"tasks": 0, "solved": 0})
        d["tasks"] += 1
        d["solved"] += int(r["solved"])
    return {
        "env": model.env_name, "split": config.split, "tasks": n, "solved": solved,
        "success_rate": solved / n if n else 0.0,
        "mean_planning_s": float(np.mean([r["planning_seconds"] for r in rows])) if rows else 0.0,
        "mean_total_s": float(np.mean([r["seconds"] for r in rows])) if rows else 0.0,
        "mean_samples": float(np.mean([r["samples"] for r in rows])) if rows else 0.0,
        "by_scenario": by_scenario, "derived_aware": model.derived_aware,
        "config": {"seed": config.seed, "bilevel": asdict(config.bilevel)},
        "seconds": time.perf_counter() - t0, "unipred_version": version(), "git_commit": git_commit(),
        "per_task": rows,
    }


def markdown_table(results: dict[str, Any]) -> str:
    lines = ["| env | split | tasks | solved | success | mean planning s | mean total s |",
             "|---|---|---:|---:|---:|---:|---:|",
             f"| {results['env']} | {results['split']} | {results['tasks']} | {results['solved']} | "
             f"{100 * results['success_rate']:.1f}% | {results['mean_planning_s']:.3f} | "
             f"{results['mean_total_s']:.3f} |"]
    if len(results.get("by_scenario", {})) > 1:
        lines += ["", "| scenario | tasks | solved |", "|---|---:|---:|"]
        for k, v in sorted(results["by_scenario"].items()):
            lines.append(f"| {k} | {v['tasks']} | {v['solved']} |")
    return "\n".join(lines) + "\n"


def eval_file_stem(split: str, planner: str = "builtin") -> str:
    """The name (without ``.json`` / ``.md``) of an evaluation's files: ``eval_<split>`` for the
    built-in task planner (the name benchmarks and earlier runs read), ``eval_<split>_<planner>``
    for another one (``eval_test_fd``), so evaluating with Fast Downward keeps the built-in results."""
    return f"eval_{split}" if planner == "builtin" else f"eval_{split}_{planner}"


def open_run(run_dir: Path, env: Env | None = None, domain: str | None = None,
             announce: Callable[[str], None] | None = None) -> tuple[LearnedModel, Env]:
    """The model of a finished run folder and the environment to evaluate it in, checked against
    each other; the folder must be writable (before evaluating: the results must not be lost).
    Without ``env``, the environment the model records is built again (``api.model_env``;
    ``domain`` overrides the record, ``announce`` hears which environment is built)."""
    model_dir = run_dir / "model"
    if not (model_dir / "model.json").is_file():
        raise ModelFolderError(f"{run_dir}: no learned model (expected {model_dir}/model.json; "
                               "has `unipred learn` finished?)")
    check_writable(run_dir)
    if env is None:
        from unipred_pddl.api import model_env

        env = model_env(model_dir, domain, announce)
    model = LearnedModel.load(model_dir, env.classifiers())
    model.check_env(env)
    return model, env


def evaluate_run(run_dir: Path | str, config: EvalConfig = EvalConfig(), env: Env | None = None,
                 progress: Callable[[int, bool], None] | None = None, domain: str | None = None,
                 announce: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Evaluate ``RUN/model``; writes ``RUN/<stem>.json`` and ``RUN/<stem>.md`` (:func:`eval_file_stem`:
    ``eval_<split>`` with the built-in planner, ``eval_<split>_fd`` with Fast Downward).

    Without ``env``, the environment the model records is built again (``api.model_env``;
    ``domain`` overrides the record, ``announce`` hears which environment is built)."""
    run_dir = Path(run_dir)
    model, env = open_run(run_dir, env, domain, announce)
    res = evaluate_model(model, env, config, progress)
    stem = eval_file_stem(config.split, config.bilevel.planner)
    write_text(run_dir / f"{stem}.json", json.dumps(res, indent=1) + "\n")
    write_text(run_dir / f"{stem}.md", markdown_table(res))
    return res
