"""Built-in forward search: lazy and eager GBFS (with preferred operators) and A*, on closed bitset states.

Every generated state is the derived closure of its basic atoms (``GroundTask.successor``), so
preconditions, goals and heuristics always see up-to-date derived atoms. Ties are broken first in,
first out (successors in the fixed order of ``GroundTask.applicable``), so runs are deterministic.

One :class:`~.deadline.Deadline` covers grounding, heuristic set-up and search. The searches read
the clock before every expansion and before every heuristic evaluation (one hAdd evaluation on a
large task costs milliseconds, and one expansion can generate thousands of successors), so they
stop within one evaluation of the limit; the result is then ``timeout`` with the phase in its
reason. A node limit gives ``budget-exhausted``.
"""

from __future__ import annotations

import heapq
import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

from ..logic import Task
from .deadline import Deadline, DeadlineExceeded
from .grounding import GroundTask, ground
from .heuristics import HAdd, RelaxedExploration, make_heuristic

Status = Literal["solved", "unsolvable", "budget-exhausted", "timeout"]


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
    heuristic: str = "hadd+hff"
    time_limit: float | None = 60.0
    node_limit: int | None = None
    preferred: bool = True  # GBFS with hFF: a second open list for preferred successors
    lazy: bool = True  # GBFS: evaluate a state when it is expanded, not when it is generated
    boost: int = 1000  # preferred-list priority boost whenever a better heuristic value is found
    # break ties at random with this seed (None: fixed orders): lazy GBFS shuffles every expanded
    # state's successors (preferred ones still first), as Fast Downward's randomize_successors,
    # and a relaxed-exploration heuristic picks among equally cheap supporters at random
    random_seed: int | None = None


def plan(
    task: Task,
    search: Literal["gbfs", "astar"] = "gbfs",
    heuristic: str = "hadd+hff",
    time_limit: float | None = 60.0,
    node_limit: int | None = None,
    preferred: bool = True,
    lazy: bool = True,
    deadline: Deadline | None = None,
) -> PlanResult:
    """Ground ``task`` and search it; the time limit covers grounding, heuristic set-up and search.

    ``deadline`` (one started by the caller, e.g. before reading the files) replaces
    ``time_limit``. When it passes, the result is ``timeout`` and its reason names the phase
    ("time limit 5 s reached during grounding (reachability)").

    The default is lazy GBFS alternating hAdd and hFF open lists (both from one relaxed
    exploration) with preferred operators. On the 90 small benchmark pairs, 20 s limit each:
    ``hadd+hff`` 90 solved (20 s in all), ``hadd`` 90 (14-22 s), ``hff`` 88 (69 s; misses tidybot
    p02 and optical-telegraphs p03); ``hadd+hff`` also solves optical-telegraphs p04/p05 and
    termes p03, which ``hadd`` does not within 60 s.
    """
    if deadline is None:
        deadline = Deadline(time_limit)
    t0 = time.perf_counter()
    try:
        gt = ground(task, deadline)
    except DeadlineExceeded as e:
        stats = SearchStats(ground_seconds=time.perf_counter() - t0, total_seconds=time.perf_counter() - t0)
        return PlanResult("timeout", None, None, stats, str(e))
    t1 = time.perf_counter()
    config = SearchConfig(search, heuristic, deadline.remaining(), node_limit, preferred, lazy)
    res = search_ground(gt, config, deadline)
    res.stats.ground_seconds = t1 - t0
    res.stats.total_seconds = time.perf_counter() - t0
    return res


def search_ground(gt: GroundTask, config: SearchConfig = SearchConfig(),
                  deadline: Deadline | None = None) -> PlanResult:
    """Search a grounded task; ``deadline`` (else one of ``config.time_limit`` from now) covers the
    heuristic's set-up and the search."""
    t0 = time.perf_counter()
    if deadline is None:
        deadline = Deadline(config.time_limit)
    stats = SearchStats(atoms=gt.stats.reachable_atoms, operators=len(gt.operators),
                        axiom_rules=gt.stats.axiom_rules)
    if config.search not in ("gbfs", "astar"):
        raise ValueError(f"unknown search {config.search!r}; choose gbfs or astar")
    cost_type = "cost" if config.search == "astar" and gt.uses_costs else "unit"
    try:
        deadline.check("heuristic set-up")
        h = make_heuristic(config.heuristic, gt, cost_type, deadline)
        explorer = getattr(h, "rx", None)
        if config.random_seed is not None and isinstance(explorer, RelaxedExploration):
            explorer.break_ties_at_random(config.random_seed)
        deadline.check("heuristic set-up")
        if config.search == "gbfs":
            res = (_lazy_gbfs if config.lazy else _gbfs)(gt, h, config, stats, deadline)
        else:
            res = _astar(gt, h, config, stats, deadline)
    except DeadlineExceeded as e:
        res = PlanResult("timeout", None, None, stats, str(e))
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


def _budget(stats: SearchStats, config: SearchConfig, deadline: Deadline) -> str | None:
    """Why the search must stop before the next expansion (node limit), or None; raises
    ``DeadlineExceeded`` once the deadline passed."""
    deadline.check("search")
    if config.node_limit is not None and stats.expanded >= config.node_limit:
        return f"node limit {config.node_limit} reached"
    return None


@runtime_checkable
class MultiValued(Protocol):
    """A heuristic that, once called on a state, also exposes several values for it (``hadd+hff``):
    the lazy search keeps one open list per value."""

    values: tuple[float, ...]


def _gbfs(gt: GroundTask, h: Callable[[int], float], config: SearchConfig, stats: SearchStats,
          deadline: Deadline) -> PlanResult:
    """Eager GBFS: successors are evaluated when generated; the goal test is on generation."""
    ops = gt.operators
    op_pos = {id(op): i for i, op in enumerate(ops)}
    pref_h = h if config.preferred and isinstance(h, HAdd) else None  # leaves preferred operators
    use_pref = pref_h is not None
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
    open_ = _Alternation(2 if use_pref else 1)
    open_.push(0, (h0, 0, s0))
    pref_of: dict[int, list[int]] = {s0: list(pref_h.preferred) if pref_h is not None else []}
    best_h = h0
    while True:
        why = _budget(stats, config, deadline)
        if why:
            return PlanResult("budget-exhausted", None, None, stats, why)
        item = open_.pop()
        if item is None:
            break
        s = item[2]
        preferred_here = pref_of.pop(s, None)
        if preferred_here is None and use_pref:
            continue  # already expanded (it was in both lists)
        pset = set(preferred_here or ())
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
            deadline.check("search")
            ht = h(t)
            stats.evaluated += 1
            if ht == math.inf:
                continue
            if ht < best_h:
                best_h = ht
                if use_pref:
                    open_.boost(1, config.boost)
            tick += 1
            open_.push(0, (ht, tick, t))
            if pref_h is not None:
                pref_of[t] = pref_h.preferred
                if oi in pset:
                    open_.push(1, (ht, tick, t))
    return PlanResult("unsolvable", None, None, stats, "search space exhausted")


class _Alternation:
    """Fast Downward's alternation open list: pop from the list with the lowest priority counter;
    a boost lowers the preferred list's counter so it is used for a while after progress."""

    def __init__(self, n: int) -> None:
        self.lists: list[list[tuple]] = [[] for _ in range(n)]
        self.prio = [0] * n

    def push(self, i: int, item: tuple) -> None:
        heapq.heappush(self.lists[i], item)

    def pop(self) -> tuple | None:
        best = -1
        for i, lst in enumerate(self.lists):
            if lst and (best < 0 or self.prio[i] < self.prio[best]):
                best = i
        if best < 0:
            return None
        self.prio[best] += 1
        return heapq.heappop(self.lists[best])

    def boost(self, i: int, amount: int) -> None:
        self.prio[i] -= amount


def _lazy_gbfs(gt: GroundTask, h: Callable[[int], float], config: SearchConfig, stats: SearchStats,
               deadline: Deadline) -> PlanResult:
    """Lazy GBFS: successors enter the open lists with their parent's value and are generated and
    evaluated only when popped; preferred successors go first and into boosted preferred lists.
    A heuristic with several ``values`` (``hadd+hff``) gets one regular and one preferred list
    per value, alternated."""
    ops = gt.operators
    op_pos = {id(op): i for i, op in enumerate(ops)}
    pref_h = h if config.preferred and isinstance(h, HAdd) else None  # leaves preferred operators
    use_pref = pref_h is not None
    multi_h = h if isinstance(h, MultiValued) else None
    k = len(multi_h.values) if multi_h is not None else 1
    s0 = gt.init
    parents: dict[int, tuple[int, int]] = {}
    if gt.is_goal(s0):
        return PlanResult("solved", (), 0, stats)
    shuffle = None if config.random_seed is None else random.Random(config.random_seed)
    open_ = _Alternation(2 * k if use_pref else k)
    open_.push(0, (0.0, 0, s0, -1))
    best = [math.inf] * k
    tick = 0
    while True:
        why = _budget(stats, config, deadline)
        if why:
            return PlanResult("budget-exhausted", None, None, stats, why)
        item = open_.pop()
        if item is None:
            break
        _, _, p, oi = item
        if oi >= 0:
            t = gt.successor(p, ops[oi])
            stats.generated += 1
        else:
            t = p
        if t in parents:
            continue
        parents[t] = (p, oi)
        if gt.is_goal(t):
            steps, cost = _extract(gt, parents, t)
            return PlanResult("solved", steps, cost, stats)
        ht = h(t)
        stats.evaluated += 1
        if oi < 0:
            stats.initial_h = ht
        if ht == math.inf:
            continue
        stats.expanded += 1
        vals = multi_h.values if multi_h is not None else (ht,)
        progress = False
        for i, v in enumerate(vals):
            if v < best[i]:
                best[i] = v
                progress = True
        if progress and use_pref:
            for i in range(k, 2 * k):
                open_.boost(i, config.boost)
        pref = set(pref_h.preferred) if pref_h is not None else set()
        succ = gt.applicable(t)
        if shuffle is not None:
            shuffle.shuffle(succ)
        if pref:
            succ = [op for op in succ if op_pos[id(op)] in pref] + [op for op in succ if op_pos[id(op)] not in pref]
        for op in succ:
            j = op_pos[id(op)]
            tick += 1
            for i, v in enumerate(vals):
                open_.push(i, (v, tick, t, j))
                if j in pref:
                    open_.push(k + i, (v, tick, t, j))
    if stats.evaluated == 1 and best[0] == math.inf:
        return PlanResult("unsolvable", None, None, stats, "the goal is unreachable even in the relaxation")
    return PlanResult("unsolvable", None, None, stats, "search space exhausted")


def _astar(gt: GroundTask, h: Callable[[int], float], config: SearchConfig, stats: SearchStats,
           deadline: Deadline) -> PlanResult:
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
                deadline.check("search")
                ht = h(t)
                stats.evaluated += 1
                hval[t] = ht
            if ht == math.inf:
                continue
            tick += 1
            heapq.heappush(heap, (gt_ + ht, ht, tick, t))
    return PlanResult("unsolvable", None, None, stats, "search space exhausted")
