"""Evaluate a learned model on goal-shift task families, with the oracle's success beside it.

A family (``envs2d.families``, ``Env.task_families``) is a named task generator over the env's
standard initial-state samplers with other goals made of the env's goal predicates, or with one
initial-state scenario forced. For every task of a family the learned model plans and acts
(bilevel planning, as in ``unipred eval``) and the oracle solves the same task; both final states
are checked by the goal classifiers (success) and by ``Env.side_effects(init, final)`` (what the
task would not want: a toy on the floor, a box tipped over). The side-effect rate is the fraction
of tasks with any side effect. Task ``k`` is seeded ``(seed, FAMILY_OFFSET + k)``.

Results: ``RUN/eval_family_<name>.json`` per family (``eval_family_<name>_fd.json`` with Fast
Downward) and ``RUN/eval_families.md`` (``eval_families_fd.md``), the table of every family run.
``docs/evaluation.md`` describes the families.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from unipred_pddl import git_commit, version
from unipred_pddl.errors import InputError
from unipred_pddl.eval.learned import open_run
from unipred_pddl.learning.bilevel import BilevelConfig, BilevelPlanner
from unipred_pddl.learning.model import LearnedModel
from unipred_pddl.outputs import write_text

if TYPE_CHECKING:
    from envs2d import Env
    from envs2d.families import TaskFamily

log = logging.getLogger("unipred.eval")
FAMILY_TASKS = 30


def family_file_stem(name: str, planner: str = "builtin") -> str:
    """``eval_family_<name>`` (built-in planner) or ``eval_family_<name>_<planner>``."""
    return f"eval_family_{name}" if planner == "builtin" else f"eval_family_{name}_{planner}"


def summary_file_stem(planner: str = "builtin") -> str:
    return "eval_families" if planner == "builtin" else f"eval_families_{planner}"


def select_families(env: Env, names: Sequence[str]) -> list[TaskFamily]:
    """The env's families named in ``names`` (``all``: every one), in the env's order;
    ``InputError`` naming the known families for an unknown name."""
    families = env.task_families()
    known = {f.name: f for f in families}
    if "all" in names:
        return families
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"{env.name} has no task family {', '.join(map(repr, unknown))} "
                         f"(families: {', '.join(known)}, or all)")
    return [known[n] for n in dict.fromkeys(names)]


def _final(env: Env, init: Any, actions: Sequence[Any]) -> Any:
    state = init
    for a in actions:
        state = env.step(state, a)
    return state


def evaluate_family(model: LearnedModel, env: Env, family: TaskFamily, tasks: int = FAMILY_TASKS,
                    split: str = "test", seed: int = 0, bilevel: BilevelConfig | None = None,
                    oracle: bool = True, progress: Callable[[int, bool], None] | None = None) -> dict[str, Any]:
    """The learned model (and, with ``oracle``, the oracle) on ``tasks`` tasks of ``family``."""
    from envs2d.oracle import OracleSolver

    bilevel = bilevel or BilevelConfig()
    planner = BilevelPlanner(model, env, bilevel)
    solver = OracleSolver(env) if oracle else None
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for k, task in enumerate(family.tasks(split, tasks, seed)):
        rng = np.random.default_rng([seed, k])
        res = planner.solve(task.init, task.goal, rng, task.name or f"task{k}")
        final = _final(env, task.init, res.actions)
        row: dict[str, Any] = {"task": k, "name": task.name, "goal": [list(g) for g in task.goal],
                               "solved": env.goal_reached(final, task.goal), "planner_solved": res.solved,
                               "side_effects": env.side_effects(task.init, final), "actions": len(res.actions),
                               "seconds": res.seconds, "reason": res.reason}
        if solver is not None:
            ores = solver.solve(task, np.random.default_rng([seed, k, 1]))
            ofinal = ores.states[-1]
            row["oracle"] = {"solved": env.goal_reached(ofinal, task.goal),
                             "side_effects": env.side_effects(task.init, ofinal), "actions": len(ores.actions),
                             "seconds": ores.seconds, "reason": ores.reason}
        rows.append(row)
        log.debug("%s task %d: %s", family.name, k, "solved" if row["solved"] else "failed",
                  extra={"stage": "eval", "progress": (k + 1, tasks)})
        if progress is not None:
            progress(k, bool(row["solved"]))
    n = len(rows)

    def rate(xs: list[bool]) -> float:
        return sum(xs) / len(xs) if xs else 0.0

    out: dict[str, Any] = {
        "env": model.env_name, "family": family.name, "description": family.description, "split": split,
        "tasks": n, "solved": sum(r["solved"] for r in rows), "success_rate": rate([r["solved"] for r in rows]),
        "side_effect_rate": rate([bool(r["side_effects"]) for r in rows]),
    }
    if solver is not None:
        out["oracle_success_rate"] = rate([r["oracle"]["solved"] for r in rows])
        out["oracle_side_effect_rate"] = rate([bool(r["oracle"]["side_effects"]) for r in rows])
    out.update({"config": {"seed": seed, "bilevel": asdict(bilevel)}, "seconds": time.perf_counter() - t0,
                "unipred_version": version(), "git_commit": git_commit(), "per_task": rows})
    log.info("family %s: learned %d of %d solved", family.name, out["solved"], n,
             extra={"stage": "eval", "finished": True})
    return out


def families_markdown(results: Sequence[dict[str, Any]]) -> str:
    lines = ["| env | family | tasks | learned success | oracle success | learned side effects | "
             "oracle side effects |", "|---|---|---:|---:|---:|---:|---:|"]
    for r in results:
        o = f"{100 * r['oracle_success_rate']:.0f}%" if "oracle_success_rate" in r else "-"
        os_ = f"{100 * r['oracle_side_effect_rate']:.0f}%" if "oracle_side_effect_rate" in r else "-"
        lines.append(f"| {r['env']} | {r['family']} | {r['tasks']} | {100 * r['success_rate']:.0f}% | {o} | "
                     f"{100 * r['side_effect_rate']:.0f}% | {os_} |")
    return "\n".join(lines) + "\n"


def families_rich_table(results: Sequence[dict[str, Any]]) -> Any:
    """The results as a ``rich.table.Table`` (learned and oracle success side by side)."""
    from rich.table import Table

    table = Table(title="goal-shift task families")
    for col in ("family", "tasks", "learned success", "oracle success", "learned side effects",
                "oracle side effects"):
        table.add_column(col, justify="left" if col == "family" else "right")
    for r in results:
        table.add_row(r["family"], str(r["tasks"]), f"{100 * r['success_rate']:.0f}%",
                      f"{100 * r['oracle_success_rate']:.0f}%" if "oracle_success_rate" in r else "-",
                      f"{100 * r['side_effect_rate']:.0f}%",
                      f"{100 * r['oracle_side_effect_rate']:.0f}%" if "oracle_side_effect_rate" in r else "-")
    return table


def evaluate_families_run(run_dir: Path | str, families: Sequence[str], tasks: int = FAMILY_TASKS,
                          split: str = "test", seed: int = 0, bilevel: BilevelConfig | None = None,
                          env: Env | None = None, domain: str | None = None,
                          progress: Callable[[str, int, bool], None] | None = None) -> list[dict[str, Any]]:
    """The families named in ``families`` (``all``) on ``RUN/model``; writes one
    ``RUN/eval_family_<name>.json`` per family and ``RUN/eval_families.md``."""
    bilevel = bilevel or BilevelConfig()
    run_dir = Path(run_dir)
    model, env = open_run(run_dir, env, domain)
    results = []
    for fam in select_families(env, families):
        def tick(k: int, ok: bool, name: str = fam.name) -> None:
            if progress is not None:
                progress(name, k, ok)

        res = evaluate_family(model, env, fam, tasks, split, seed, bilevel, progress=tick)
        write_text(run_dir / f"{family_file_stem(fam.name, bilevel.planner)}.json", json.dumps(res, indent=1) + "\n")
        results.append(res)
    write_text(run_dir / f"{summary_file_stem(bilevel.planner)}.md", families_markdown(results))
    return results


def oracle_families(domains: Sequence[str], tasks: int = FAMILY_TASKS, split: str = "test",
                    seed: int = 0) -> list[dict[str, Any]]:
    """The oracle alone on ``tasks`` tasks of every family of each env: success, side-effect rate."""
    from envs2d.oracle import OracleSolver
    from envs2d.registry import make_env

    rows = []
    for name in domains:
        env = make_env(name)
        solver = OracleSolver(env)
        for fam in env.task_families():
            t0 = time.perf_counter()
            ok = side = 0
            for k, task in enumerate(fam.tasks(split, tasks, seed)):
                res = solver.solve(task, np.random.default_rng([seed, k, 1]))
                ok += env.goal_reached(res.states[-1], task.goal)
                side += bool(env.side_effects(task.init, res.states[-1]))
            rows.append({"env": name, "family": fam.name, "tasks": tasks, "oracle_success_rate": ok / tasks,
                         "oracle_side_effect_rate": side / tasks, "seconds": time.perf_counter() - t0})
    return rows


def main(argv: list[str] | None = None) -> None:
    """``python -m unipred_pddl.eval.families [DOMAIN ...]``: the oracle's success on every family
    (a family the oracle does not solve at 95% or more is not a family)."""
    import argparse

    ap = argparse.ArgumentParser(description="oracle success on every goal-shift task family")
    ap.add_argument("domains", nargs="*", default=["table_clean", "blocks", "satellites", "tools", "packing"])
    ap.add_argument("--tasks", type=int, default=FAMILY_TASKS)
    ap.add_argument("--split", default="test")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print("| env | family | tasks | oracle success | oracle side effects | s |")
    print("|---|---|---:|---:|---:|---:|")
    for r in oracle_families(args.domains, args.tasks, args.split, args.seed):
        print(f"| {r['env']} | {r['family']} | {r['tasks']} | {100 * r['oracle_success_rate']:.0f}% | "
              f"{100 * r['oracle_side_effect_rate']:.0f}% | {r['seconds']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
