"""Goal-count, hAdd and hFF over a :class:`GroundTask`, informative with derived atoms and negation.

The relaxation works on *facts*: one per atom ("p holds") and, for every atom that some
condition needs false, one more ("not-p holds"). Relaxed rules, each with a precondition set of
facts and a set of effect facts:

- an operator: its positive and negative precondition literals as facts; its adds give ``p``, its
  deletes give ``not-p`` (a conditional effect is one more rule whose precondition also has the
  effect condition), at the operator's cost;
- a ground axiom rule ``d <- pos & ~neg`` (auxiliary atoms for disjunctions included): a
  zero-cost rule. So a derived goal such as ``forall toy: not on(toy, table)`` is reached only
  once every ``not-on(toy, table)`` fact has been reached, i.e. after removing every toy;
- **negated derived atoms**: ``not-d`` is a fact that holds initially when ``d`` is false in the
  evaluated state, and it is also reachable by zero-cost rules that falsify every ground rule of
  ``d``: ``not-d <- nb_1, ..., nb_k`` with ``nb_j <- not-l`` for each literal ``l`` of rule ``j``'s
  body (``not-(not-q)`` is ``q``). For a derived atom on a positive cycle (recursive axioms,
  e.g. ``upstream``), a rule whose body has an atom of that cycle cannot be falsified soundly by
  this scheme, so that clause is dropped (treated as falsifiable for free): the relaxation then
  stays an over-approximation, an infinite value still proves a dead end, and hAdd/hFF still
  count the cost of breaking the non-recursive support of ``d``.

In a state the initial facts are the true atoms (derived ones included: states are closed) and
``not-p`` for each needed ``p`` that is false. hAdd is the generalised Dijkstra exploration with
summed precondition costs; hFF extracts a relaxed plan from hAdd's best supporters and counts its
distinct operators (preferred operators: those of the relaxed plan applicable in the state).
Goal-count counts unsatisfied goal literals (an auxiliary goal atom for a disjunction counts 1).
``hadd+hff`` returns hAdd and exposes both values (one exploration) for searches that keep one
open list per value. Only rules backward-relevant to the goal are kept (values are unchanged).

Setting up the relaxation is linear in the ground task; it reads the clock of the deadline it
is given every ``CHECK_STRIDE`` operators (``DeadlineExceeded``: "during heuristic set-up").
"""

from __future__ import annotations

import heapq
import math
import random
from collections.abc import Callable
from typing import cast

from .bitset import bits
from .deadline import CHECK_STRIDE, Deadline
from .grounding import GroundTask

INF = math.inf


class GoalCount:
    name = "goalcount"

    def __init__(self, gt: GroundTask) -> None:
        self.pos, self.neg = gt.goal_pos, gt.goal_neg
        self.dead = not gt.goal_satisfiable

    def __call__(self, s: int) -> float:
        if self.dead:
            return INF
        return (self.pos & ~s).bit_count() + (self.neg & s).bit_count()


class RelaxedExploration:
    """Shared machinery of hAdd and hFF: facts, rules, per-state exploration."""

    def __init__(self, gt: GroundTask, cost_type: str = "unit", deadline: Deadline | None = None) -> None:
        self.gt = gt
        deadline = deadline if deadline is not None else Deadline.unlimited()
        n = gt.n_atoms
        ops = gt.operators
        strata_rules: list[tuple[int, int, int, bool]] = []  # head, pos, neg, head-on-cycle
        cyclic: set[int] = set()
        for st in gt.closure.strata:
            cyclic |= st.cyclic_atoms
        rules_of: dict[int, list[tuple[int, int]]] = {}
        for st in gt.closure.strata:
            for h, pos, neg in st.rules:
                strata_rules.append((h, pos, neg, h in cyclic))
                rules_of.setdefault(h, []).append((pos, neg))
        derived = set(rules_of) | set(bits(gt.derived_mask))

        # which atoms are needed false (closure over the not-d rules)
        need: set[int] = set()
        seeds = [op.pre_neg for op in ops] + [ce.neg for op in ops for ce in op.cond_effects]
        seeds += [gt.goal_neg] + [neg for _, _, neg, _ in strata_rules]
        work = [a for m in seeds for a in bits(m)]
        while work:
            a = work.pop()
            if a in need:
                continue
            need.add(a)
            if a in derived:
                for pos, _ in rules_of.get(a, ()):
                    if a in cyclic and pos & _mask(cyclic):
                        continue
                    work.extend(bits(pos))
        self.neg_fact = {a: n + k for k, a in enumerate(sorted(need))}
        n_facts = n + len(need)
        pre: list[tuple[int, ...]] = []
        eff: list[tuple[int, ...]] = []
        cost: list[float] = []
        opid: list[int] = []
        neg_fact = self.neg_fact

        def lits(pos: int, neg: int) -> tuple[int, ...]:
            return tuple(bits(pos)) + tuple(neg_fact[a] for a in bits(neg))

        def effs(add: int, delete: int) -> tuple[int, ...]:
            return tuple(bits(add)) + tuple(neg_fact[a] for a in bits(delete) if a in neg_fact)

        self.op_cost: list[float] = []
        for i, op in enumerate(ops):
            if not i & (CHECK_STRIDE - 1):
                deadline.check("heuristic set-up")
            c = 1.0 if cost_type == "unit" else (op.cost + 1.0 if cost_type == "plusone" else float(op.cost))
            self.op_cost.append(c)
            p = lits(op.pre_pos, op.pre_neg)
            e = effs(op.add, op.delete)
            if e:
                pre.append(p)
                eff.append(e)
                cost.append(c)
                opid.append(i)
            for ce in op.cond_effects:
                e2 = effs(ce.add, ce.delete)
                if e2:
                    pre.append(tuple(dict.fromkeys(p + lits(ce.pos, ce.neg))))
                    eff.append(e2)
                    cost.append(c)
                    opid.append(i)
        for h, pos, neg, _ in strata_rules:
            pre.append(lits(pos, neg))
            eff.append((h,))
            cost.append(0.0)
            opid.append(-1)
        cyc_mask = _mask(cyclic)
        for a in sorted(need):
            if a not in derived:
                continue
            clauses: list[int] = []
            for pos, neg in rules_of.get(a, ()):
                if a in cyclic and pos & cyc_mask:
                    continue
                negs = tuple(neg_fact[x] for x in bits(pos)) + tuple(bits(neg))
                if len(negs) == 1:
                    clauses.append(negs[0])
                    continue
                nb = n_facts
                n_facts += 1
                clauses.append(nb)
                for f in negs:
                    pre.append((f,))
                    eff.append((nb,))
                    cost.append(0.0)
                    opid.append(-1)
            pre.append(tuple(dict.fromkeys(clauses)))
            eff.append((neg_fact[a],))
            cost.append(0.0)
            opid.append(-1)
        self.goal_fact = n_facts
        n_facts += 1
        self.goal_facts = lits(gt.goal_pos, gt.goal_neg)
        pre.append(self.goal_facts)
        eff.append((self.goal_fact,))
        cost.append(0.0)
        opid.append(-1)
        self.n_facts = n_facts
        deadline.check("heuristic set-up")
        pre, eff, cost, opid = _relevant_rules(n_facts, self.goal_fact, pre, eff, cost, opid)
        self.hmax = False  # True: max instead of sum over preconditions (facts pop in cost order)
        self.int_costs = all(float(c).is_integer() for c in cost)
        if self.int_costs:
            cost = [int(c) for c in cost]
            self.op_cost = [int(c) for c in self.op_cost]
        self.pre, self.eff, self.cost, self.opid = pre, eff, cost, opid
        self.pre_count = [len(p) for p in pre]
        self.free_rules = [r for r, p in enumerate(pre) if not p]
        watch: list[list[int]] = [[] for _ in range(n_facts)]
        for r, p in enumerate(pre):
            for f in p:
                watch[f].append(r)
        self.watch = watch
        self.neg_items = sorted(self.neg_fact.items())
        self.dead = not gt.goal_satisfiable
        self.best: list[int] = []
        self.fcost: list[float] = []
        # with ``break_ties_at_random``: facts of equal cost are explored in a random order, so the
        # first of several equally cheap supporters of a fact, which the relaxed plan and the
        # preferred operators follow, is a random one rather than the one of the lowest atom
        # (integer costs; with other costs only the state's own facts are shuffled)
        self.tie_rng: random.Random | None = None

    def break_ties_at_random(self, seed: int) -> None:
        self.tie_rng = random.Random(seed)

    def explore(self, s: int) -> float:
        """hAdd value of ``s``; leaves per-fact costs and best supporters for extraction.

        Facts of cost 0 (true in ``s``, or reached by zero-cost rules from those) are processed
        first from a plain FIFO list; only costlier facts go through the heap.
        """
        if self.dead:
            return INF
        nf = self.n_facts
        fcost = [INF] * nf
        best = [-1] * nf
        closed = bytearray(nf)
        cnt = self.pre_count[:]
        acc: list[float] = [0] * len(cnt)
        rcost, reff, watch = self.cost, self.eff, self.watch
        zero: list[int] = []
        bs = bin(s)[:1:-1]
        i = bs.find("1")
        while i >= 0:
            fcost[i] = 0.0
            zero.append(i)
            i = bs.find("1", i + 1)
        lb = len(bs)
        for a, f in self.neg_items:
            if a >= lb or bs[a] == "0":
                fcost[f] = 0.0
                zero.append(f)
        if self.tie_rng is not None:
            self.tie_rng.shuffle(zero)
        heap: list[tuple[float, int]] = []
        push, pop = heapq.heappush, heapq.heappop
        for r in self.free_rules:
            c = rcost[r]
            for e in reff[r]:
                if c < fcost[e]:
                    fcost[e] = c
                    best[e] = r
                    if c == 0:
                        zero.append(e)
                    else:
                        push(heap, (c, e))
        goal = self.goal_fact
        for f in zero:  # grows while iterating: zero-cost consequences join the end
            if closed[f]:
                continue
            closed[f] = 1
            if f == goal:
                self.fcost, self.best = fcost, best
                return 0.0
            for r in watch[f]:
                k = cnt[r] - 1
                cnt[r] = k
                if k == 0:
                    nc = acc[r] + rcost[r]
                    for e in reff[r]:
                        if nc < fcost[e]:
                            fcost[e] = nc
                            best[e] = r
                            if nc == 0:
                                zero.append(e)
                            else:
                                push(heap, (nc, e))
        if self.int_costs:
            # integer rule costs (__init__ converted them) sum to integers
            return self._buckets(heap, fcost, best, closed, cnt, cast("list[int]", acc))
        hmax = self.hmax
        while heap:
            c, f = pop(heap)
            if closed[f]:
                continue
            closed[f] = 1
            if f == goal:
                break
            for r in watch[f]:
                acc[r] += c
                k = cnt[r] - 1
                cnt[r] = k
                if k == 0:
                    nc = (c if hmax else acc[r]) + rcost[r]
                    for e in reff[r]:
                        if nc < fcost[e]:
                            fcost[e] = nc
                            best[e] = r
                            push(heap, (nc, e))
        self.fcost, self.best = fcost, best
        return fcost[goal]

    def _buckets(self, heap: list[tuple[float, int]], fcost: list[float], best: list[int],
                 closed: bytearray, cnt: list[int], acc: list[int]) -> float:
        """The costly phase with integer costs: buckets per cost value (a dict, so large or
        sparse costs stay cheap) and a small heap of the distinct costs still pending."""
        rcost = cast("list[int]", self.cost)  # int_costs: __init__ made every rule cost an int
        reff, watch, goal = self.eff, self.watch, self.goal_fact
        hmax = self.hmax
        buckets: dict[int, list[int]] = {}
        for c, f in heap:
            lst = buckets.get(int(c))
            if lst is None:
                buckets[int(c)] = [f]
            else:
                lst.append(f)
        keys = list(buckets)
        heapq.heapify(keys)
        while keys:
            c = heapq.heappop(keys)
            if self.tie_rng is not None:
                self.tie_rng.shuffle(buckets[c])
            for f in buckets[c]:  # the list may grow while iterating (zero-cost rules)
                if closed[f] or fcost[f] < c:
                    continue
                closed[f] = 1
                if f == goal:
                    self.fcost, self.best = fcost, best
                    return fcost[goal]
                for r in watch[f]:
                    acc[r] += c
                    k = cnt[r] - 1
                    cnt[r] = k
                    if k == 0:
                        nc = (c if hmax else acc[r]) + rcost[r]
                        for e in reff[r]:
                            if nc < fcost[e]:
                                fcost[e] = nc
                                best[e] = r
                                lst = buckets.get(nc)
                                if lst is None:
                                    buckets[nc] = [e]  # nc > c: bucket c exists while in use
                                    heapq.heappush(keys, nc)
                                else:
                                    lst.append(e)
            del buckets[c]
        self.fcost, self.best = fcost, best
        return fcost[goal]

    def relaxed_plan(self) -> set[int]:
        """Operator indices of the relaxed plan from the last exploration's best supporters."""
        best, pre, opid = self.best, self.pre, self.opid
        plan: set[int] = set()
        seen = bytearray(self.n_facts)
        stack = list(self.goal_facts)
        used_rule = set()
        while stack:
            f = stack.pop()
            if seen[f]:
                continue
            seen[f] = 1
            r = best[f]
            if r < 0 or r in used_rule:
                continue
            used_rule.add(r)
            o = opid[r]
            if o >= 0:
                plan.add(o)
            stack.extend(pre[r])
        return plan


class HAdd:
    """hAdd; ``preferred`` holds the applicable operators of the relaxed plan hAdd's supporters give."""

    name = "hadd"

    def __init__(self, gt: GroundTask, cost_type: str = "unit", deadline: Deadline | None = None) -> None:
        self.rx = RelaxedExploration(gt, cost_type, deadline)
        self.gt = gt
        self.preferred: list[int] = []

    def __call__(self, s: int) -> float:
        h = self.rx.explore(s)
        self.preferred = [] if h == INF else self._preferred(s, self.rx.relaxed_plan())
        return h

    def _preferred(self, s: int, plan: set[int]) -> list[int]:
        ops = self.gt.operators
        return sorted(o for o in plan if ops[o].applicable(s))


class HFF(HAdd):
    """hFF: the cost of the relaxed plan extracted from hAdd's best supporters."""

    name = "hff"

    def __call__(self, s: int) -> float:
        h = self.rx.explore(s)
        if h == INF:
            self.preferred = []
            return INF
        plan = self.rx.relaxed_plan()
        self.preferred = self._preferred(s, plan)
        oc = self.rx.op_cost
        return sum(oc[o] for o in plan)


class HMax:
    """hmax: admissible (the relaxation over-approximates, axioms cost 0), for optimal A*."""

    name = "hmax"

    def __init__(self, gt: GroundTask, cost_type: str = "unit", deadline: Deadline | None = None) -> None:
        self.rx = RelaxedExploration(gt, cost_type, deadline)
        self.rx.hmax = True

    def __call__(self, s: int) -> float:
        return self.rx.explore(s)


class Blind:
    """0 in goal states, else the cheapest action cost (A* with it is uniform-cost search)."""

    name = "blind"

    def __init__(self, gt: GroundTask) -> None:
        self.gt = gt
        self.dead = not gt.goal_satisfiable
        self.min_cost = min((float(op.cost) for op in gt.operators), default=0.0)

    def __call__(self, s: int) -> float:
        if self.dead:
            return INF
        return 0.0 if self.gt.is_goal(s) else self.min_cost


class HAddFF(HAdd):
    """hAdd and hFF from one exploration: ``values == (hadd, hff)``; called, it returns hAdd.

    Searches that understand ``values`` keep one open list per value (Fast Downward's
    alternation of several heuristics) at the price of a single relaxed exploration.
    """

    name = "hadd+hff"

    def __init__(self, gt: GroundTask, cost_type: str = "unit", deadline: Deadline | None = None) -> None:
        super().__init__(gt, cost_type, deadline)
        self.values: tuple[float, ...] = (INF, INF)

    def __call__(self, s: int) -> float:
        h = self.rx.explore(s)
        if h == INF:
            self.preferred = []
            self.values = (INF, INF)
            return INF
        plan = self.rx.relaxed_plan()
        self.preferred = self._preferred(s, plan)
        oc = self.rx.op_cost
        self.values = (h, sum(oc[o] for o in plan))
        return h


HEURISTICS: dict[str, Callable[..., Callable[[int], float]]] = {
    "hadd+hff": HAddFF,
    "blind": lambda gt, cost_type="unit", deadline=None: Blind(gt),
    "goalcount": lambda gt, cost_type="unit", deadline=None: GoalCount(gt),
    "hadd": HAdd,
    "hff": HFF,
    "hmax": HMax,
}


def make_heuristic(name: str, gt: GroundTask, cost_type: str = "unit",
                   deadline: Deadline | None = None) -> Callable[[int], float]:
    try:
        factory = HEURISTICS[name]
    except KeyError:
        raise ValueError(f"unknown heuristic {name!r}; choose one of {', '.join(HEURISTICS)}") from None
    return factory(gt, cost_type, deadline)


def _relevant_rules(
    n_facts: int, goal: int, pre: list[tuple[int, ...]], eff: list[tuple[int, ...]], cost: list[float],
    opid: list[int],
) -> tuple[list[tuple[int, ...]], list[tuple[int, ...]], list[float], list[int]]:
    """Only rules that can contribute to the goal: backward relevance from the goal fact; each
    kept rule's effects are trimmed to relevant facts (values are unchanged, work is not)."""
    achievers: list[list[int]] = [[] for _ in range(n_facts)]
    for r, es in enumerate(eff):
        for e in es:
            achievers[e].append(r)
    relevant = bytearray(n_facts)
    relevant[goal] = 1
    stack = [goal]
    used = bytearray(len(pre))
    while stack:
        f = stack.pop()
        for r in achievers[f]:
            if used[r]:
                continue
            used[r] = 1
            for q in pre[r]:
                if not relevant[q]:
                    relevant[q] = 1
                    stack.append(q)
    keep = [r for r in range(len(pre)) if used[r]]
    return ([pre[r] for r in keep], [tuple(e for e in eff[r] if relevant[e]) for r in keep],
            [cost[r] for r in keep], [opid[r] for r in keep])


def _mask(atoms: set[int]) -> int:
    m = 0
    for a in atoms:
        m |= 1 << a
    return m
