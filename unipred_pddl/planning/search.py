"""Built-in forward search: eager GBFS (with preferred operators) and A*, on closed bitset states.

Every generated state is the derived closure of its basic atoms (``GroundTask.successor``), so
preconditions, goals and heuristics always see up-to-date derived atoms. Ties are broken first in,
first out (successors in the fixed order of ``GroundTask.applicable``), so runs are deterministic.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from ..logic import Task
from .grounding import GroundTask, ground
from .heuristics import HFF, make_heuristic

Status = Literal["solved", "unsolvable", "budget-exhausted"]


@dataclass(frozen=True, slots=True)
class PlanStep:
    operator: str
    objects: tuple[str, ...] = ()

    def __str__(self) -> str:
        return "(" + " ".join((self.operator, *self.objects)) + ")"


@dataclass
class SearchStats:
    expanded: int = 0
    generated: int = 0
    evaluated: int = 0
    ground_seconds: float = 0.0
    search_seconds: float = 0.0
    total_seconds: float = 0.0
    atoms: int = 0
    operators: int = 0
    axiom_rules: int = 0
    initial_h: float = math.nan

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class PlanResult:
    status: Status
    plan: tuple[PlanStep, ...] | None
    cost: float | None
    stats: SearchStats = field(default_factory=SearchStats)
    reason: str = ""

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    def __len__(self) -> int:
        return len(self.plan or ())


@dataclass(frozen=True)
class SearchConfig:
    search: Literal["gbfs", "astar"] = "gbfs"
    heuristic: str = "hff"
    time_limit: float | None = 60.0
    node_limit: int | None = None
    preferred: bool = True  # GBFS with hFF: a second open list for preferred successors


def plan(
    task: Task,
    search: Literal["gbfs", "astar"] = "gbfs",
    heuristic: str = "hff",
    time_limit: float | None = 60.0,
    node_limit: int | None = None,
    preferred: bool = True,
) -> PlanResult:
    """Ground ``task`` and search it; the time limit covers grounding and search."""
    t0 = time.perf_counter()
    gt = ground(task)
    t1 = time.perf_counter()
    remaining = None if time_limit is None else max(0.0, time_limit - (t1 - t0))
    res = search_ground(gt, SearchConfig(search, heuristic, remaining, node_limit, preferred))
    res.stats.ground_seconds = t1 - t0
    res.stats.total_seconds = time.perf_counter() - t0
    return res


def search_ground(gt: GroundTask, config: SearchConfig = SearchConfig()) -> PlanResult:
    t0 = time.perf_counter()
    stats = SearchStats(atoms=gt.stats.reachable_atoms, operators=len(gt.operators),
                        axiom_rules=gt.stats.axiom_rules)
    cost_type = "cost" if config.search == "astar" and gt.uses_costs else "unit"
    h = make_heuristic(config.heuristic, gt, cost_type)
    deadline = None if config.time_limit is None else t0 + config.time_limit
    if config.search == "gbfs":
        res = _gbfs(gt, h, config, stats, deadline)
    elif config.search == "astar":
        res = _astar(gt, h, config, stats, deadline)
    else:
        raise ValueError(f"unknown search {config.search!r}; choose gbfs or astar")
    stats.search_seconds = time.perf_counter() - t0
    stats.total_seconds = stats.search_seconds
    return res


def _extract(
    gt: GroundTask, parents: dict[int, tuple[int, int]], s: int
) -> tuple[tuple[PlanStep, ...], float]:
    steps = []
    while True:
        p, o = parents[s]
        if o < 0:
            break
        steps.append(o)
        s = p
    steps.reverse()
    ops = gt.operators
    return tuple(PlanStep(ops[o].name, ops[o].objects) for o in steps), sum(ops[o].cost for o in steps)


def _budget(stats: SearchStats, config: SearchConfig, deadline: float | None) -> str | None:
    if config.node_limit is not None and stats.expanded >= config.node_limit:
        return f"node limit {config.node_limit} reached"
    if deadline is not None and stats.expanded % 64 == 0 and time.perf_counter() > deadline:
        return f"time limit {config.time_limit:.1f} s reached"
    return None


def _gbfs(gt: GroundTask, h: Callable[[int], float], config: SearchConfig, stats: SearchStats,
          deadline: float | None) -> PlanResult:
    ops = gt.operators
    op_pos = {id(op): i for i, op in enumerate(ops)}
    use_pref = config.preferred and isinstance(h, HFF)
    s0 = gt.init
    parents: dict[int, tuple[int, int]] = {s0: (s0, -1)}
    if gt.is_goal(s0):
        return PlanResult("solved", (), 0, stats)
    h0 = h(s0)
    stats.evaluated += 1
    stats.initial_h = h0
    if h0 == math.inf:
        return PlanResult("unsolvable", None, None, stats, "the goal is unreachable even in the relaxation")
    tick = 0
    main: list[tuple[float, int, int]] = [(h0, 0, s0)]
    pref: list[tuple[float, int, int]] = []
    pref_of: dict[int, list[int]] = {s0: list(h.preferred) if use_pref else []}
    turn = 0
    while main or pref:
        why = _budget(stats, config, deadline)
        if why:
            return PlanResult("budget-exhausted", None, None, stats, why)
        turn ^= 1
        q = pref if (use_pref and pref and (turn or not main)) else main
        if not q:
            q = main
        _, _, s = heapq.heappop(q)
        preferred_here = set(pref_of.pop(s, ())) if use_pref else set()
        stats.expanded += 1
        for op in gt.applicable(s):
            t = gt.successor(s, op)
            stats.generated += 1
            if t in parents:
                continue
            oi = op_pos[id(op)]
            parents[t] = (s, oi)
            if gt.is_goal(t):
                steps, cost = _extract(gt, parents, t)
                return PlanResult("solved", steps, cost, stats)
            ht = h(t)
            stats.evaluated += 1
            if ht == math.inf:
                continue
            tick += 1
            heapq.heappush(main, (ht, tick, t))
            if use_pref:
                pref_of[t] = h.preferred  # type: ignore[attr-defined]
                if oi in preferred_here:
                    heapq.heappush(pref, (ht, tick, t))
    return PlanResult("unsolvable", None, None, stats, "search space exhausted")


def _astar(gt: GroundTask, h: Callable[[int], float], config: SearchConfig, stats: SearchStats,
           deadline: float | None) -> PlanResult:
    ops = gt.operators
    op_pos = {id(op): i for i, op in enumerate(ops)}
    s0 = gt.init
    h0 = h(s0)
    stats.evaluated += 1
    stats.initial_h = h0
    if h0 == math.inf:
        return PlanResult("unsolvable", None, None, stats, "the goal is unreachable even in the relaxation")
    g: dict[int, float] = {s0: 0}
    hval: dict[int, float] = {s0: h0}
    parents: dict[int, tuple[int, int]] = {s0: (s0, -1)}
    tick = 0
    heap: list[tuple[float, float, int, int]] = [(h0, h0, 0, s0)]
    closed: set[int] = set()
    while heap:
        why = _budget(stats, config, deadline)
        if why:
            return PlanResult("budget-exhausted", None, None, stats, why)
        f, hs, _, s = heapq.heappop(heap)
        if s in closed or f > g[s] + hs:
            continue
        if gt.is_goal(s):
            steps, cost = _extract(gt, parents, s)
            return PlanResult("solved", steps, cost, stats)
        closed.add(s)
        stats.expanded += 1
        gs = g[s]
        for op in gt.applicable(s):
            t = gt.successor(s, op)
            stats.generated += 1
            gt_ = gs + op.cost
            old = g.get(t)
            if old is not None and old <= gt_:
                continue
            if t in closed:
                closed.discard(t)  # reopen (inconsistent heuristics)
            g[t] = gt_
            parents[t] = (s, op_pos[id(op)])
            ht = hval.get(t)
            if ht is None:
                ht = h(t)
                stats.evaluated += 1
                hval[t] = ht
            if ht == math.inf:
                continue
            tick += 1
            heapq.heappush(heap, (gt_ + ht, ht, tick, t))
    return PlanResult("unsolvable", None, None, stats, "search space exhausted")
