"""The methods an experiment compares, and the registry a new one joins.

A method is a class with a ``name`` that can ``train`` in a cell folder (resumable: a finished
training is loaded, not redone) and ``evaluate`` on sampled tasks. Most methods only define
``solve`` (one task, closed loop in the simulator) and inherit ``evaluate``; learned methods
override ``evaluate`` to plan with their model. ``register_method(cls)`` (also usable as a class
decorator) makes a method known by its name, so ``unipred experiment --methods NAME`` runs it
without any change to the runner.

Built-in methods:

* ``unipred``: the learning pipeline as ``unipred learn`` runs it (offline proposer, derived-aware
  selection), evaluated by bilevel planning;
* ``no-derived-aware``: the same with ``selection.derived_aware = False`` (the prior-work ablation);
* ``unipred-probes``: the same with 10 probes per demonstration (``data.probes``; not the paper's
  setting, see :class:`UniPredProbes`);
* ``ivntr``: see :class:`IVNTR`;
* ``unipred-llm``: the LLM proposer; skipped (with its reason) unless an endpoint is configured;
* ``gnn-bc`` and ``transformer-bc`` (``experiment.bc``): behaviour cloning of the demonstrations;
* ``random``: random valid ground controllers, no training;
* ``oracle``: the environment's oracle bilevel planner (``envs2d.oracle``), an upper bound and a
  check of the task sets; evaluation only.
"""

from __future__ import annotations

import copy
import os
import time
from abc import ABC
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    from envs2d.base import Env, EnvTask
    from envs2d.oracle import OracleSolver
    from unipred_pddl.learning.bilevel import BilevelConfig
    from unipred_pddl.learning.config import LearnConfig

EVAL_OFFSET = 1_000_000  # task k of an evaluation is seeded (seed, EVAL_OFFSET + k), as `unipred eval`


@dataclass(frozen=True)
class Cell:
    """One (domain, seed, method) of a grid: its settings and its folder."""

    domain: str
    method: str
    seed: int
    demos: int
    tasks: int
    budget: float  # seconds per task (a learned method's overall planning deadline, or a rollout's limit)
    folder: Path
    learn: Mapping[str, Any] = field(default_factory=dict)  # LearnConfig overrides (a tree, as TOML)
    method_learn: Mapping[str, Any] = field(default_factory=dict)  # this method's own overrides, laid on top
    max_steps: int = 100  # actions a random rollout may take

    def spec(self) -> dict[str, Any]:
        """What the cell's results depend on (``cell.json`` records it; a change recomputes nothing)."""
        return {"domain": self.domain, "method": self.method, "seed": self.seed, "demos": self.demos,
                "tasks": self.tasks, "budget": self.budget, "learn": _plain(self.learn),
                "method_learn": _plain(self.method_learn), "max_steps": self.max_steps}

    def to_json(self) -> dict[str, Any]:
        return {**self.spec(), "folder": str(self.folder)}

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> Cell:
        return Cell(str(d["domain"]), str(d["method"]), int(d["seed"]), int(d["demos"]), int(d["tasks"]),
                    float(d["budget"]), Path(d["folder"]), dict(d.get("learn", {})), dict(d.get("method_learn", {})),
                    int(d.get("max_steps", 100)))

    def env(self) -> Env:
        from envs2d.registry import make_env

        return make_env(self.domain)


def _plain(tree: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _plain(v) if isinstance(v, Mapping) else v for k, v in sorted(tree.items())}


@dataclass
class TaskResult:
    """One task of an evaluation."""

    solved: bool
    seconds: float = 0.0  # everything: planning, refinement, execution
    planning_seconds: float = 0.0  # task planning (for a method without a planner: choosing actions)
    actions: int = 0
    reason: str = ""  # why it failed ("" when solved)


class Method(ABC):
    """A method of the comparison. Subclasses set ``name`` and define ``solve`` (or ``evaluate``);
    a method that learns also defines ``train``."""

    name: ClassVar[str]
    description: ClassVar[str] = ""

    def skip_reason(self, cell: Cell) -> str | None:
        """Why the cell cannot run here (it is recorded as ``skipped``), or None."""
        return None

    def train(self, cell: Cell) -> dict[str, Any]:
        """Learn into ``cell.folder``; returns metrics (``tau_*_s``, ``classifier_trainings``). Must be
        resumable: a finished training is loaded, not redone. By default: nothing to learn."""
        return {}

    def evaluation_settings(self, cell: Cell) -> dict[str, Any]:
        """What besides the task set decides the outcome of an evaluation (e.g. the planner's
        settings), as plain JSON. A done cell evaluated with other settings is evaluated again
        (what it learned is kept). By default: nothing."""
        return {}

    def solve(self, cell: Cell, env: Env, task: EnvTask, rng: np.random.Generator, budget: float) -> TaskResult:
        """Solve one task in the simulator within ``budget`` seconds."""
        raise NotImplementedError(f"method {self.name} defines neither solve nor evaluate")

    def evaluate(self, cell: Cell, split: str, tasks: int, seed: int, budget: float) -> dict[str, Any]:
        """``tasks`` sampled ``split`` tasks (task ``k`` seeded ``(seed, EVAL_OFFSET + k)``), each solved
        by ``solve``; returns ``success_rate``, ``mean_planning_s`` and ``per_task``."""
        env = cell.env()
        rows = []
        for k in range(tasks):
            rng = np.random.default_rng([seed, EVAL_OFFSET + k])
            task = env.sample_task(split, rng)
            r = self.solve(cell, env, task, rng, budget)
            rows.append({"task": k, "name": task.name, "solved": bool(r.solved), "seconds": r.seconds,
                         "planning_seconds": r.planning_seconds, "actions": r.actions,
                         "reason": "" if r.solved else r.reason})
        return summarize(split, rows)


def summarize(split: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """An evaluation's results from its per-task rows (``solved``, ``planning_seconds``, ``reason``)."""
    n = len(rows)
    solved = sum(bool(r["solved"]) for r in rows)
    return {"split": split, "tasks": n, "solved": solved, "success_rate": solved / n if n else 0.0,
            "mean_planning_s": float(np.mean([r["planning_seconds"] for r in rows])) if rows else 0.0,
            "mean_total_s": float(np.mean([r["seconds"] for r in rows])) if rows else 0.0,
            "per_task": rows}


# -- the registry ------------------------------------------------------------------------------------------

_REGISTRY: dict[str, type[Method]] = {}


def register_method(cls: type[Method]) -> type[Method]:
    """Make ``cls`` known by ``cls.name`` (a later registration of the same name replaces it);
    returns ``cls``, so it also works as a class decorator."""
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name:
        raise ValueError(f"{cls.__name__}: a method needs a non-empty class attribute `name`")
    _REGISTRY[name] = cls
    return cls


def method_names() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def get_method(name: str) -> Method:
    """A new instance of the method registered as ``name``."""
    try:
        return _REGISTRY[name]()
    except KeyError:
        raise KeyError(f"unknown method {name!r} (known: {', '.join(_REGISTRY)})") from None


# -- learned methods -------------------------------------------------------------------------------------

def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` laid on ``base``, tables merged key by key (neither is changed)."""
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


class LearnedMethod(Method):
    """The learning pipeline in the cell folder (the folder is a ``unipred learn`` run folder), then
    bilevel planning with the learned model. ``settings`` are the config options the method fixes;
    the experiment's ``learn`` table lies under them, its per-method table over them."""

    settings: ClassVar[Mapping[str, Any]] = {}

    def learn_tree(self, cell: Cell) -> dict[str, Any]:
        tree = merge(merge(cell.learn, self.settings), cell.method_learn)
        tree["seed"] = cell.seed
        tree = merge(tree, {"data": {"domain": cell.domain, "demos": cell.demos}})
        return tree

    def learn_config(self, cell: Cell) -> LearnConfig:
        from unipred_pddl.learning.config import LearnConfig
        from unipred_pddl.learning.config_io import config_from_json

        return config_from_json(LearnConfig, self.learn_tree(cell))

    def train(self, cell: Cell) -> dict[str, Any]:
        from unipred_pddl.api import learn

        run = learn(self.learn_config(cell), cell.folder, cell.env())
        return run.metrics

    @staticmethod
    def bilevel_config(budget: float) -> BilevelConfig:
        """The planner settings of a task: ``budget`` bounds the whole task (skeleton planning,
        refinement, replanning), and so each skeleton's search."""
        from unipred_pddl.learning.bilevel import BilevelConfig

        return BilevelConfig(planner_time_limit=budget, time_limit=budget)

    def evaluation_settings(self, cell: Cell) -> dict[str, Any]:
        from dataclasses import asdict

        return {"planner": asdict(self.bilevel_config(cell.budget))}

    def evaluate(self, cell: Cell, split: str, tasks: int, seed: int, budget: float) -> dict[str, Any]:
        from unipred_pddl.eval.learned import EvalConfig, evaluate_model
        from unipred_pddl.learning.model import LearnedModel

        env = cell.env()
        model = LearnedModel.load(cell.folder / "model", env.classifiers())
        model.check_env(env)
        res = evaluate_model(model, env, EvalConfig(split, tasks, seed, self.bilevel_config(budget)))
        return summarize(split, [{"task": r["task"], "name": r["name"], "solved": r["solved"],
                                  "seconds": r["seconds"], "planning_seconds": r["planning_seconds"],
                                  "actions": r["actions"], "reason": r["reason"]} for r in res["per_task"]])


@register_method
class UniPred(LearnedMethod):
    name = "unipred"
    description = "UniPred: offline proposer, effect-supervised classifiers, derived-aware selection"
    settings: ClassVar[Mapping[str, Any]] = {"proposer": {"name": "offline"}, "selection": {"derived_aware": True}}


@register_method
class NoDerivedAware(LearnedMethod):
    name = "no-derived-aware"
    description = "UniPred without derived-aware selection (selection.derived_aware = false)"
    settings: ClassVar[Mapping[str, Any]] = {"proposer": {"name": "offline"},
                                             "selection": {"derived_aware": False}}


@register_method
class UniPredProbes(LearnedMethod):
    """UniPred with ten probes per demonstration (``data.probes``): controller tries recorded
    whatever they did, from which operators drop preconditions the tries show unneeded. Not the
    paper's setting (successful demonstrations only), so not in the paper's grid; a column to
    report beside it."""

    name = "unipred-probes"
    description = "UniPred with 10 probes per demonstration (controller tries; not the paper's setting)"
    settings: ClassVar[Mapping[str, Any]] = {"proposer": {"name": "offline"}, "selection": {"derived_aware": True},
                                             "data": {"probes": 10}}


@register_method
class IVNTR(LearnedMethod):
    """The IVNTR stand-in: the ``enumerate`` proposer (bottom-up enumeration of effect hypotheses,
    each checked by training a neural classifier on it, as IVNTR does) with selection that is not
    derived-aware. It differs from IVNTR itself: predicate selection, operator learning, samplers
    and the bilevel planner are ours, and none of IVNTR's own search (its tree expansion over
    effect vectors and its guidance) is implemented."""

    name = "ivntr"
    description = "IVNTR stand-in: enumerated effect hypotheses + neural classifiers, no derived-aware selection"
    settings: ClassVar[Mapping[str, Any]] = {"proposer": {"name": "enumerate"},
                                             "selection": {"derived_aware": False}}


@register_method
class UniPredLLM(LearnedMethod):
    name = "unipred-llm"
    description = "UniPred with the LLM proposer (needs an OpenAI-compatible endpoint)"
    settings: ClassVar[Mapping[str, Any]] = {"proposer": {"name": "llm"}, "selection": {"derived_aware": True}}

    def skip_reason(self, cell: Cell) -> str | None:
        endpoint = self.learn_tree(cell).get("proposer", {}).get("endpoint", {}) or {}
        if endpoint.get("base_url") or os.environ.get("UNIPRED_LLM_BASE_URL"):
            return None
        return ("no LLM endpoint configured (set UNIPRED_LLM_BASE_URL, or learn.proposer.endpoint.base_url "
                "in the experiment config)")


# -- methods without learning ------------------------------------------------------------------------------

@register_method
class RandomMethod(Method):
    """Random valid ground controllers (a controller, objects of its argument types, parameters drawn
    uniformly from its box) until the goal holds, ``cell.max_steps`` actions or the time budget."""

    name = "random"
    description = "random valid ground controllers with uniformly sampled parameters"

    def solve(self, cell: Cell, env: Env, task: EnvTask, rng: np.random.Generator, budget: float) -> TaskResult:
        from unipred_pddl.data import Action

        t0 = time.perf_counter()
        state = task.init
        for step in range(cell.max_steps):
            if env.goal_reached(state, task.goal):
                return TaskResult(True, time.perf_counter() - t0, time.perf_counter() - t0, step)
            if time.perf_counter() - t0 > budget:
                return TaskResult(False, time.perf_counter() - t0, time.perf_counter() - t0, step,
                                  f"time budget of {budget:g} s")
            choices = []
            for c in env.controllers:
                pools = [[o for o in state.objects if t in o.types] for t in c.arg_types]
                if all(pools):
                    choices.append((c, pools))
            if not choices:
                return TaskResult(False, time.perf_counter() - t0, time.perf_counter() - t0, step,
                                  "no applicable controller")
            c, pools = choices[int(rng.integers(len(choices)))]
            objs = [p[int(rng.integers(len(p)))] for p in pools]
            state = env.step(state, Action.make(c.name, objs, c.params.sample(rng)))
        solved = env.goal_reached(state, task.goal)
        secs = time.perf_counter() - t0
        return TaskResult(solved, secs, secs, cell.max_steps, "" if solved else f"executed {cell.max_steps} actions")


@register_method
class OracleMethod(Method):
    """The environment's oracle bilevel planner (oracle PDDL, classifiers and samplers): the upper
    bound of the comparison and a check that the task sets are solvable. Never trains."""

    name = "oracle"
    description = "the environment's oracle bilevel planner (upper bound)"

    def __init__(self) -> None:
        self._solvers: dict[tuple[int, float], OracleSolver] = {}

    def solve(self, cell: Cell, env: Env, task: EnvTask, rng: np.random.Generator, budget: float) -> TaskResult:
        from envs2d.oracle import OracleConfig, OracleSolver

        key = (id(env), budget)
        if key not in self._solvers:
            self._solvers = {key: OracleSolver(env, OracleConfig(planner_time_limit=budget))}
        res = self._solvers[key].solve(task, rng)
        return TaskResult(res.solved, res.seconds, res.seconds, len(res.actions), res.reason)


def failure_cause(reason: str) -> str:
    """A short cause for a failed task's reason: no-plan, refinement, execution, action-limit,
    timeout, or the reason's first words."""
    r = reason.lower()
    # "timeout" first: a deadline's reason names the phase it cut short ("... during refinement")
    for key, cause in (("timeout", "timeout"), ("no abstract plan", "no-plan"), ("refine", "refinement"),
                       ("differs from the plan", "execution"), ("actions", "action-limit"), ("budget", "timeout"),
                       ("time", "timeout"), ("no applicable", "no-controller")):
        if key in r:
            return cause
    words = "".join(ch if ch.isalnum() else "-" for ch in r).strip("-").split("-")
    return "-".join(w for w in words if w)[:24] or "unknown"


def method_folder(out: Path, domain: str, method: str, seed: int) -> Path:
    return out / domain / method / f"seed{seed}"
