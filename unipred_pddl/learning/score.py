"""The planning-driven selection score J(Ψ, D) (paper, Algorithm 1's EVALUATE).

For a candidate predicate set we ground the demonstration states, learn operators (intersection
rule), and for every demonstration task (abstract initial state from the classifiers, the
demonstration's goal):

1. **match**: the demonstrated skeleton must be a plan of the learned model — replayed from the
   abstract initial state every step's precondition holds (derived atoms by closure after every
   step) and the goal holds at the end. A model that does not admit the demonstration scores
   ``fail_penalty`` on the task.
2. **specificity**: ``log N`` where ``N`` counts the operator sequences of at most
   ``ceil((1 + slack) * |demo|)`` steps that reach the goal in the model (stopping at the first goal
   state). A uniformly chosen such plan is the demonstration with probability ``>= 1 / N``, so
   ``log N`` is the demonstration's negative log-likelihood under "any plan of the model": the same
   quantity predicators' expected-nodes score approximates by enumerating skeletons. Predicates
   that forbid what the demonstrator never did (wiping while a toy is on the table) lower it.
3. **branching along the demonstration**: ``path_weight * sum_t log |applicable(s_t)|`` over the
   abstract states of the replayed demonstration — the negative log-likelihood of the demonstrated
   skeleton under a uniform choice among applicable operators. It needs no search, so it stays
   informative where the counter runs out of budget (larger state spaces: Blocks), and there it
   also stands in for ``log N`` (scaled to the horizon);
4. **node expansions**: A* on the task with the learned model, ``expansion_weight * log1p(expanded)``.

J is the mean over tasks plus ``complexity_weight`` per selected dynamic predicate. Lower is
better. Identical abstract tasks (same initial atoms, goal and skeleton) are scored once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from unipred_pddl.logic import (
    And,
    Domain,
    GroundAtom,
    Problem,
    Task,
)

from .operators import AbstractDemos, DemoTask

if TYPE_CHECKING:
    from unipred_pddl.planning.grounding import GroundTask


@dataclass(frozen=True)
class ScoreConfig:
    fail_penalty: float = 50.0  # J of a task whose demonstration the model does not admit
    slack: float = 0.5  # plans up to (1 + slack) * |demo| steps are counted
    extra_steps: int = 2  # ... plus this many
    count_state_budget: int = 5000  # abstract states expanded by the counter per task
    expansion_weight: float = 0.1  # weight of log(1 + A* expansions)
    path_weight: float = 0.5  # weight of the branching along the demo
    complexity_weight: float = 0.05  # added per selected dynamic predicate
    search: Literal["gbfs", "astar"] = "astar"  # the planner of the expansion term
    heuristic: str = "hff"  # its heuristic
    node_limit: int = 5000  # its node budget per task
    time_limit: float = 10.0  # its time budget per task (s)
    max_tasks: int = 20  # distinct abstract demonstration tasks scored (first ones)


@dataclass(frozen=True)
class TaskScore:
    admitted: bool
    log_plans: float = 0.0
    log_path: float = 0.0
    expanded: int = 0
    weight: int = 1
    reason: str = ""

    def value(self, cfg: ScoreConfig) -> float:
        if not self.admitted:
            return cfg.fail_penalty
        return self.log_plans + cfg.path_weight * self.log_path + cfg.expansion_weight * math.log1p(self.expanded)


@dataclass
class ScoreResult:
    J: float
    tasks: list[TaskScore] = field(default_factory=list)

    @property
    def admitted_fraction(self) -> float:
        total = sum(t.weight for t in self.tasks)
        return sum(t.weight for t in self.tasks if t.admitted) / total if total else 0.0


def demo_problem(domain: Domain, task: DemoTask, init: frozenset[GroundAtom], name: str) -> Problem:
    return Problem(name, domain.name, task.objects, init, And(tuple(task.goal)))


def score_model(
    demos: AbstractDemos,
    domain: Domain,
    state_predicates: Sequence[str],
    n_dynamic: int,
    config: ScoreConfig = ScoreConfig(),
) -> ScoreResult:
    """J of a learned ``domain`` whose abstract states use ``state_predicates`` (grounded in
    ``demos``; atoms of axiom-defined predicates are left to the planner's closure)."""
    from unipred_pddl.planning import SearchConfig, ground, search_ground

    derived = {ax.predicate.name for ax in domain.axioms}
    init_names = [n for n in state_predicates if n not in derived]
    seen: dict[tuple, int] = {}
    order: list[tuple[tuple, int]] = []
    for i, task in enumerate(demos.tasks):
        init = demos.state(i, 0, init_names)
        key = (tuple(sorted(a.key for a in init)), tuple(sorted(g.key for g in task.goal)), task.steps)
        if key in seen:
            seen[key] += 1
            continue
        if len(order) >= config.max_tasks:
            continue
        seen[key] = 1
        order.append((key, i))
    results: list[TaskScore] = []
    for key, i in order:
        task = demos.tasks[i]
        init = demos.state(i, 0, init_names)
        gt = ground(Task(domain, demo_problem(domain, task, init, f"demo{i}")))
        admitted, why, log_path = _replay(gt, task)
        if not admitted:
            results.append(TaskScore(False, weight=seen[key], reason=why))
            continue
        horizon = math.ceil((1 + config.slack) * len(task.steps)) + config.extra_steps
        log_n = _log_count_plans(gt, horizon, config.count_state_budget)
        if log_n is None:  # too many abstract states to count: the path estimate, over the horizon
            log_n = log_path * horizon / max(1, len(task.steps))
        res = search_ground(gt, SearchConfig(config.search, config.heuristic,
                                             config.time_limit, config.node_limit))
        expanded = res.stats.expanded if res.solved else config.node_limit
        results.append(TaskScore(True, log_n, log_path, expanded, seen[key]))
    total = sum(r.weight for r in results)
    mean = sum(r.value(config) * r.weight for r in results) / total if total else config.fail_penalty
    return ScoreResult(mean + config.complexity_weight * n_dynamic, results)


def _replay(gt: GroundTask, task: DemoTask) -> tuple[bool, str, float]:
    """Whether the model admits the demonstrated skeleton, and sum_t log |applicable(s_t)|."""
    s = gt.init
    log_path = 0.0
    for k, (name, objs) in enumerate(task.steps):
        oi = gt.operator_index.get((name, tuple(objs)))
        if oi is None:
            return False, f"step {k} ({name} {' '.join(objs)}) is never applicable in the model", 0.0
        op = gt.operators[oi]
        if not op.applicable(s):
            return False, f"step {k} ({name} {' '.join(objs)}): precondition false", 0.0
        log_path += math.log(max(1, len(gt.applicable(s))))
        s = gt.successor(s, op)
    if not gt.is_goal(s):
        return False, "the demonstration does not reach the goal in the model", 0.0
    return True, "", log_path


def _log_count_plans(gt: GroundTask, horizon: int, budget: int) -> float | None:
    """log of the number of operator sequences of length <= horizon that reach the goal (stopping
    at the first goal state); None when more than ``budget`` abstract states would have to be
    expanded.

    Breadth first to the horizon (goal states are not expanded), then the counts layer by layer
    over the edge list: ``N_d(s) = 1`` for a goal state, else the sum of ``N_{d-1}`` over its
    successors (with multiplicity: two operators to the same state are two sequences). Floats:
    only the logarithm is needed, and the counts stay exact up to 2**53."""
    import numpy as np

    index = {gt.init: 0}
    states = [gt.init]
    src: list[int] = []
    dst: list[int] = []
    frontier = [gt.init]
    expanded = 0
    for _ in range(horizon):
        nxt = []
        for s in frontier:
            if gt.is_goal(s):
                continue
            if expanded >= budget:
                return None
            expanded += 1
            i = index[s]
            for op in gt.applicable(s):
                t = gt.successor(s, op)
                j = index.get(t)
                if j is None:
                    j = index[t] = len(states)
                    states.append(t)
                    nxt.append(t)
                src.append(i)
                dst.append(j)
        frontier = nxt
    goal = np.array([gt.is_goal(s) for s in states], dtype=bool)
    counts = goal.astype(np.float64)
    if src:
        s_arr, d_arr = np.asarray(src), np.asarray(dst)
        for _ in range(horizon):
            counts = np.where(goal, 1.0, np.bincount(s_arr, weights=counts[d_arr], minlength=len(states)))
    n = float(counts[0])
    return math.log(n) if n > 0 else 0.0
