"""The oracle bilevel planner: demonstrations and the "Oracle" row of the results, never learning.

Oracle PDDL + oracle classifiers give the abstract state; the built-in planner finds a skeleton;
each step is refined by sampling its parameters with the oracle sampler, simulating, and checking
that the next abstract state is the one the skeleton expects (on the basic atoms that a later
precondition or the goal reads, directly or through a derived predicate). A step
whose samples all fail sends the search back to resample the step before it; a refinement that
fails altogether is retried from the state reached by replanning.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from unipred_pddl.data import Action, ControllerSpec, Dataset, DemoSource, State, Trajectory
from unipred_pddl.logic import And, Domain, GroundAtom, Object, Predicate, PredicateKind, Problem, Task, TypeHierarchy

from .base import Env, EnvTask, GoalAtom, ground_atoms

if TYPE_CHECKING:
    from unipred_pddl.planning.grounding import GroundOperator, GroundTask
    from unipred_pddl.planning.search import PlanStep

AtomKey = tuple[str, ...]
"""A ground atom as ``(predicate, object names...)``, as the ground task indexes it."""


@dataclass(frozen=True)
class OracleConfig:
    samples_per_step: int = 12
    max_samples: int = 400  # per refinement of one skeleton
    max_replans: int = 3
    search: Literal["gbfs", "astar"] = "gbfs"
    heuristic: str = "hff"
    planner_time_limit: float = 20.0
    check: str = "full"  # "full": every basic atom as expected; "relevant": only those read later
    # Demonstrations vary the order of independent steps (random valid adjacent swaps of the
    # planner's skeleton), as different demonstrators would; a single fixed order would teach the
    # learner preconditions that are only artefacts of that order.
    reorder_swaps: int = 3  # swap attempts per skeleton step; 0 keeps the planner's order
    # The planner breaks ties between equally good choices at random, seeded from the task's rng
    # (``SearchConfig.random_seed``); None: the env's ``demo_random_ties``.
    random_ties: bool | None = None


@dataclass
class OracleResult:
    solved: bool
    actions: list[Action] = field(default_factory=list)
    states: list[State] = field(default_factory=list)  # simulator states, len(actions) + 1
    skeleton: tuple[tuple[str, tuple[str, ...]], ...] = ()
    samples: int = 0
    replans: int = 0
    seconds: float = 0.0
    reason: str = ""


@dataclass(frozen=True)
class Skeleton:
    """An abstract plan to refine, with what the refinement checks after each step.

    ``expected[i]`` holds the basic atoms true after ``i`` steps, ``relevant[i]`` those of them
    that a later precondition or the goal reads (directly or through a derived predicate), and
    ``universe`` every basic atom of the ground task."""

    ground: GroundTask
    steps: tuple[PlanStep, ...]
    expected: list[frozenset[AtomKey]]
    relevant: list[frozenset[AtomKey]]
    universe: frozenset[AtomKey]


class OracleSolver:
    """Oracle bilevel planning for one env."""

    def __init__(self, env: Env, config: OracleConfig | None = None) -> None:
        self.env = env
        self.config = config or OracleConfig()
        self.oracle = env.oracle()

    @cached_property
    def domain(self) -> Domain:
        from unipred_pddl.pddl_io import read_domain

        return read_domain(self.oracle.domain_path)

    @cached_property
    def _state_predicates(self) -> tuple[Predicate, ...]:
        """Predicates the oracle classifiers ground (all but the derived ones)."""
        preds = tuple(p for p in self.domain.predicates if p.kind is not PredicateKind.DERIVED)
        missing = [p.name for p in preds if p.name not in self.oracle.classifiers]
        if missing:
            raise ValueError(f"{self.env.name}: no oracle classifier for {', '.join(missing)}")
        return preds

    # -- abstraction ------------------------------------------------------------------------------
    def abstract(self, state: State) -> set[GoalAtom]:
        return ground_atoms(state, self._state_predicates, self.oracle.classifiers)

    def problem(self, objects: tuple[Object, ...], atoms: set[GoalAtom], goal: tuple[GoalAtom, ...],
                name: str = "task") -> Problem:
        by_name = {o.name: o for o in objects}
        dom = self.domain

        def ga(key: GoalAtom) -> GroundAtom:
            return GroundAtom(dom.predicate(key[0]), tuple(by_name[n] for n in key[1:]))

        return Problem(name, dom.name, tuple(objects), frozenset(ga(a) for a in sorted(atoms)),
                       And(tuple(ga(g) for g in goal)))

    def task(self, env_task: EnvTask, state: State | None = None) -> Task:
        s = env_task.init if state is None else state
        return Task(self.domain, self.problem(env_task.objects, self.abstract(s), env_task.goal,
                                              _pddl_name(env_task.name or "task")))

    # -- solving --------------------------------------------------------------------------------------
    def solve(self, env_task: EnvTask, rng: np.random.Generator) -> OracleResult:
        t0 = time.perf_counter()
        cfg = self.config
        state = env_task.init
        actions: list[Action] = []
        states: list[State] = [state]
        total = 0
        skeleton: tuple[tuple[str, tuple[str, ...]], ...] = ()
        for attempt in range(cfg.max_replans + 1):
            if self.env.goal_reached(state, env_task.goal):
                return OracleResult(True, actions, states, skeleton, total, attempt, time.perf_counter() - t0)
            plan = self._skeleton(env_task, state, rng)
            if plan is None:
                return OracleResult(False, actions, states, skeleton, total, attempt, time.perf_counter() - t0,
                                    "no abstract plan from the current state")
            skeleton = tuple((s.operator, s.objects) for s in plan.steps)
            ok, acts, sts, used = self._refine(state, plan, rng)
            total += used
            actions += acts
            states += sts[1:]
            state = states[-1]
            if ok and self.env.goal_reached(state, env_task.goal):
                return OracleResult(True, actions, states, skeleton, total, attempt, time.perf_counter() - t0)
        return OracleResult(False, actions, states, skeleton, total, cfg.max_replans, time.perf_counter() - t0,
                            "refinement failed")

    def _skeleton(self, env_task: EnvTask, state: State, rng: np.random.Generator | None = None) -> Skeleton | None:
        from unipred_pddl.planning import SearchConfig, ground, search_ground

        gt = ground(self.task(env_task, state))
        ties = self.env.demo_random_ties if self.config.random_ties is None else self.config.random_ties
        seed = int(rng.integers(2**31)) if ties and rng is not None else None
        res = search_ground(gt, SearchConfig(self.config.search, self.config.heuristic,
                                             self.config.planner_time_limit, random_seed=seed))
        if not res.solved or res.plan is None:
            return None
        basic = [(key, i) for key, i in gt.atom_index.items() if (gt.basic_mask >> i) & 1]
        ops = [gt.operators[gt.operator_index[(st.operator, st.objects)]] for st in res.plan]
        order = list(range(len(ops)))
        if rng is not None and self.config.reorder_swaps > 0 and len(ops) > 1:
            order = _reorder(gt, ops, rng, self.config.reorder_swaps * len(ops))
        ops = [ops[i] for i in order]
        steps = tuple(res.plan[i] for i in order)
        s = gt.init
        expected = [self._keys(s, basic)]
        for op in ops:
            s = gt.successor(s, op)
            expected.append(self._keys(s, basic))
        # after step i only the atoms that a later precondition or the goal reads are checked
        # (directly, or through a derived predicate): a satellite that no longer needs to see
        # its target may lose sight of it without spoiling the refinement
        relevant: list[frozenset[AtomKey]] = [frozenset()] * (len(ops) + 1)
        need = self._relevant(gt.goal_pos | gt.goal_neg, gt, basic)
        relevant[len(ops)] = need
        for i in range(len(ops) - 1, -1, -1):
            need = need | self._relevant(ops[i].pre_pos | ops[i].pre_neg, gt, basic)
            relevant[i] = need
        return Skeleton(gt, steps, expected, relevant, frozenset(k for k, _ in basic))

    @cached_property
    def _derived_sources(self) -> dict[str, frozenset[str]]:
        """For every derived predicate, the basic predicates it is computed from (transitively)."""
        from unipred_pddl.logic import predicates_in

        direct: dict[str, set[str]] = {}
        for ax in self.domain.axioms:
            direct.setdefault(ax.predicate.name, set()).update(p.name for p in predicates_in(ax.body))
        out: dict[str, frozenset[str]] = {}
        for name in direct:
            seen: set[str] = set()
            todo = [name]
            while todo:
                for q in direct.get(todo.pop(), ()):
                    if q not in seen:
                        seen.add(q)
                        todo.append(q)
            out[name] = frozenset(q for q in seen if q not in direct)
        return out

    def _relevant(self, mask: int, gt: GroundTask, basic: list[tuple[AtomKey, int]]) -> frozenset[AtomKey]:
        """The basic atoms that the atoms of ``mask`` read: themselves, or a derived atom's sources."""
        names = {i: key for key, i in gt.atom_index.items()}
        keys: set[AtomKey] = set()
        preds: set[str] = set()
        i = 0
        while mask:
            if mask & 1:
                key = names.get(i)
                if key is None:  # an auxiliary atom: compare everything
                    return frozenset(k for k, _ in basic)
                if (gt.basic_mask >> i) & 1:
                    keys.add(key)
                else:
                    preds |= self._derived_sources.get(key[0], frozenset())
            mask >>= 1
            i += 1
        return frozenset(keys | {k for k, _ in basic if k[0] in preds})

    @staticmethod
    def _keys(s: int, basic: list[tuple[AtomKey, int]]) -> frozenset[AtomKey]:
        return frozenset(k for k, i in basic if (s >> i) & 1)

    def _refine(self, state: State, plan: Skeleton, rng: np.random.Generator
                ) -> tuple[bool, list[Action], list[State], int]:
        """Depth-first sampling with backtracking; returns the longest refined prefix on failure."""
        from unipred_pddl.planning.refinement import refine_backtracking

        cfg = self.config

        def try_step(i: int, s: State, attempt: int) -> tuple[Action, State] | None:
            step = plan.steps[i]
            objs = tuple(s.obj(o) for o in step.objects)
            sample = self.oracle.samplers[step.operator](s, objs, rng)
            params = self.env.controller(step.operator).params.clip(sample.tolist())
            a = Action.make(step.operator, step.objects, params.tolist())
            s2 = self.env.step(s, a)
            rel = plan.relevant[i + 1] if cfg.check == "relevant" else plan.universe
            return (a, s2) if (self.abstract(s2) & rel) == (plan.expected[i + 1] & rel) else None

        return refine_backtracking(state, len(plan.steps), try_step, cfg.samples_per_step, cfg.max_samples)


def _pddl_name(s: str) -> str:
    out = "".join(c if c.isalnum() or c in "-_" else "-" for c in s)
    return out if out and out[0].isalpha() else "t" + out


PROBE_SEED = 7_919  # the probes of demonstration ``i`` draw from ``(seed, PROBE_SEED, i)``


ControllerPools = list[tuple[ControllerSpec, list[list[Object]]]]
"""Each controller that ``objects`` fit, with the objects of each of its argument types."""


def controller_pools(env: Env, objects: tuple[Object, ...]) -> ControllerPools:
    """The controllers of ``env`` that ``objects`` fit, with the objects of each argument type."""
    h = TypeHierarchy(env.types)
    out = []
    for c in env.controllers:
        pools = [[o for o in objects if h.is_subtype(o.type, t)] for t in c.arg_types]
        if all(pools):
            out.append((c, pools))
    return out


def probe_action(fitting: ControllerPools, rng: np.random.Generator) -> Action | None:
    """A random ground controller: a controller of ``fitting`` drawn uniformly, then distinct
    objects of its argument types and parameters uniform in its box (None when no draw of 20 has
    distinct objects, or nothing fits)."""
    for _ in range(20):  # a draw with a repeated object is redrawn
        if not fitting:
            return None
        c, pools = fitting[int(rng.integers(len(fitting)))]
        args = [p[int(rng.integers(len(p)))].name for p in pools]
        if len(set(args)) == len(args):
            return Action(c.name, tuple(args), tuple(float(x) for x in c.params.sample(rng)))
    return None


def collect_probes(env: Env, objects: tuple[Object, ...], states: list[State], k: int,
                   rng: np.random.Generator, origin: int, walk: int = 1) -> list[Trajectory]:
    """``k`` tries of random ground controllers (``probe_action``) from the states of one
    demonstration, each a one-step trajectory of observations with an empty goal, whatever the
    controller did. The tries come in walks of ``walk``: the first from a state of the
    demonstration drawn uniformly from its simulator ``states``, each next one from the state the
    previous one left (so later tries reach states the demonstrator never visited)."""
    fitting = controller_pools(env, objects)
    out = []
    state, t = states[0], 0
    for i in range(k):
        if i % walk == 0:
            t = int(rng.integers(len(states)))
            state = states[t]
        a = probe_action(fitting, rng)
        if a is None:
            break
        s2 = env.step(state, a)
        out.append(Trajectory(objects, (env.observe(state), env.observe(s2)), (a,), (),
                              {"demonstration": origin, "state": t, "step": i % walk}))
        state = s2
    return out


def collect_demos(env: Env, split: str, n: int, seed: int, config: OracleConfig | None = None,
                  progress: Callable[[], object] | None = None, probes: int = 0,
                  probe_walk: int = 1) -> tuple[Dataset, dict[str, Any]]:
    """``n`` solved oracle demonstrations of ``split`` tasks; task ``k`` is seeded ``(seed, k)``.

    Unsolved tasks are skipped and counted (the oracle should solve all of them). With ``probes``
    > 0, each demonstration also gets that many probes in walks of ``probe_walk`` tries
    (``collect_probes``, ``Dataset.probes``); the demonstrations are the same with or without them.
    """
    solver = OracleSolver(env, config)
    ds = env.empty_dataset(split=split, seed=seed, source="oracle")
    failed = 0
    k = 0
    t0 = time.perf_counter()
    while len(ds.trajectories) < n:
        rng = np.random.default_rng([seed, k])
        task = env.sample_task(split, rng)
        res = solver.solve(task, rng)
        if res.solved:
            states = [env.observe(s) for s in res.states]
            ds.trajectories.append(Trajectory(task.objects, tuple(states), tuple(res.actions), task.goal,
                                              {"task_seed": [seed, k], "split": split, "task": task.name,
                                               "samples": res.samples}))
            if probes > 0:
                i = len(ds.trajectories) - 1
                ds.probes.extend(collect_probes(env, task.objects, list(res.states), probes,
                                                np.random.default_rng([seed, PROBE_SEED, i]), i, probe_walk))
            if progress is not None:
                progress()
        else:
            failed += 1
        k += 1
        if failed > max(10, n):
            raise RuntimeError(f"the {env.name} oracle failed on {failed} of {k} tasks")
    stats = {"tasks": k, "failed": failed, "seconds": time.perf_counter() - t0}
    if probes > 0:
        stats["probes"] = len(ds.probes)
    return ds, stats


def bench(domains: list[str], tasks: int = 50, seed: int = 0) -> list[dict[str, Any]]:
    """Oracle success on ``tasks`` train and test tasks per domain, and demonstrations per second."""
    from .registry import make_env

    rows = []
    for name in domains:
        env = make_env(name)
        solver = OracleSolver(env)
        row: dict[str, Any] = {"domain": name}
        for split in ("train", "test"):
            t0 = time.perf_counter()
            solved, steps = 0, 0
            for k in range(tasks):
                rng = np.random.default_rng([seed, k])
                res = solver.solve(env.sample_task(split, rng), rng)
                solved += res.solved
                steps += len(res.actions)
            dt = time.perf_counter() - t0
            row[f"{split}_success"] = solved / tasks
            row[f"{split}_demos_per_s"] = tasks / dt
            row[f"{split}_mean_len"] = steps / tasks
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description="oracle success and demonstration speed per domain")
    ap.add_argument("domains", nargs="*", default=["table_clean", "table_clean_image", "blocks", "satellites",
                                                    "tools", "packing"])
    ap.add_argument("--tasks", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print("| domain | train success | test success | train demos/s | test demos/s | train len | test len |")
    print("|---|---|---|---|---|---|---|")
    for r in bench(args.domains, args.tasks, args.seed):
        print(f"| {r['domain']} | {r['train_success']:.0%} | {r['test_success']:.0%} | "
              f"{r['train_demos_per_s']:.1f} | {r['test_demos_per_s']:.1f} | {r['train_mean_len']:.1f} | "
              f"{r['test_mean_len']:.1f} |", flush=True)


def _reorder(gt: GroundTask, ops: list[GroundOperator], rng: np.random.Generator, attempts: int) -> list[int]:
    """A random valid reordering of a plan: adjacent swaps kept when the plan still reaches the goal."""

    def valid(order: list[int]) -> bool:
        s = gt.init
        for i in order:
            if not ops[i].applicable(s):
                return False
            s = gt.successor(s, ops[i])
        return gt.is_goal(s)

    order = list(range(len(ops)))
    for _ in range(attempts):
        k = int(rng.integers(len(order) - 1))
        cand = [*order[:k], order[k + 1], order[k], *order[k + 2:]]
        if valid(cand):
            order = cand
    return order


if __name__ == "__main__":
    main()



def demo_source(env: Env, config: OracleConfig | None = None) -> DemoSource:
    """Oracle demonstrations of ``env`` as the learning pipeline asks for them (``split, n, seed``)."""

    def demos(split: str, n: int, seed: int, probes: int = 0, probe_walk: int = 1) -> tuple[Dataset, dict[str, object]]:
        return collect_demos(env, split, n, seed, config, probes=probes, probe_walk=probe_walk)

    return demos
