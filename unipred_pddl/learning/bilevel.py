"""Bilevel planning with a learned model, and closed-loop execution (paper, "Inference and
closed-loop planning").

1. ground the observed state with the learned classifiers → abstract state (derived atoms by the
   planner's stratified closure);
2. task planning: the built-in planner, or Fast Downward on the exported PDDL → skeleton, and the
   abstract states it expects after every step;
3. refinement in the simulator (``env.step``): per step, draw parameters from the learned sampler
   (its conditional mean first, then the parameters' marginal mean, then draws), simulate, and
   accept when the observed next abstract state is as planned (``BilevelConfig.step_check``:
   equal to the expected one on the atoms the task can reach; with ``"plan"``, such that the rest
   of the skeleton is still a plan of the model from it, SeSamE's check of the atoms later steps
   need; the default ``"expected-first"`` asks for the expected state in a step's first draws and
   for the rest of the plan in as many more, so a step keeps to the expected state where a draw
   reaches it and an atom no later step reads cannot block a plan); a step whose draws all fail
   backtracks to redraw the step before it;
4. closed-loop execution: the refined actions run in the world one at a time (``world_step``,
   the simulator by default); after each, the state is observed and re-grounded, and a state not
   as planned (the same check) triggers replanning from where the world is;
5. failure memory: when a skeleton's step ``k`` cannot be refined, the refined prefix runs and
   the ground step ``k`` is excluded (``planning.exclusion``) from the next skeletons planned from
   the abstract state it failed in, so replanning tries another skeleton instead of the planner's
   first choice again (failure discovery in the spirit of SeSamE). With
   ``BilevelConfig.failure_scope = "local-state"`` (the default) it is moreover excluded, at any
   position of later skeletons, wherever the atoms over its own objects are as they were where it
   failed (``planning.exclusion.exclude_in_local_states``): a shot at a target the satellite does
   not see stays excluded after the satellite flies elsewhere, not only where it first failed, and
   is allowed again once the satellite sees the target. When no skeleton avoids the excluded
   steps, the planner excludes only the steps that failed in the current abstract state, and when
   none avoids those either, it plans without exclusions.

One wall-clock deadline per task (``BilevelConfig.time_limit``, in the spirit of Fast Downward's
``--overall-time-limit``) covers all of it: grounding and every skeleton's search get the time that
remains (a skeleton's search at most ``planner_time_limit``), each parameter sample first checks
the clock, and when the deadline passes the task fails with a reason starting ``timeout:``.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from unipred_pddl.data import Action, GoalAtom, Simulator, State
from unipred_pddl.logic import Task
from unipred_pddl.planning.deadline import Deadline, DeadlineExceeded

from .model import LearnedModel

if TYPE_CHECKING:
    from unipred_pddl.planning.grounding import GroundTask


@dataclass(frozen=True)
class BilevelConfig:
    planner: Literal["builtin", "fd"] = "builtin"  # task planner: the built-in one or Fast Downward
    search: Literal["gbfs", "astar"] = "gbfs"  # built-in planner: gbfs or astar
    heuristic: str = "hff"  # its heuristic
    planner_time_limit: float = 20.0  # seconds per skeleton
    # seconds per task, overall: skeleton planning, refinement and replanning together (None: no
    # overall limit, only planner_time_limit per skeleton); a refined plan already executing is
    # not interrupted, the next planning or sample after the limit fails the task ("timeout: ...")
    time_limit: float | None = None
    samples_per_step: int = 10  # parameter samples tried per step before backtracking
    max_samples: int = 300  # per refinement of one skeleton
    # new skeletons after a failed refinement. Each failure excludes one ground step, so a scene the
    # classifiers misread in several places needs several (Satellites at test size, tasks held out
    # from evaluation: 60 % -> 73 % and 80 % -> 83 % of 30 from 3 to 10); time_limit bounds the cost
    max_replans: int = 10
    # exclude a step that could not be refined from the next skeletons planned where it failed
    exclude_failed_steps: bool = True
    # where a failed step stays excluded: "abstract-state" (as the first step from the abstract
    # state it failed in) or "local-state" (also anywhere the atoms over its objects are as there)
    failure_scope: Literal["abstract-state", "local-state"] = "local-state"
    # when a simulated or executed step is as planned: "expected" (the observed abstract state is
    # the expected one on every atom), "plan" (the rest of the skeleton is still a plan of the
    # model from the observed abstract state: every later precondition and the goal hold when its
    # steps are applied there, so an atom no later step and no goal reads may differ) or
    # "expected-first" (a step's first samples_per_step draws must give the expected state, as
    # many more only keep the rest a plan; execution replans when the rest is no longer a plan).
    # "plan" alone accepts the first draw that keeps the plan, also one that knocks an object the
    # goal does not mention off the table (Table Clean, tasks held out from evaluation: toys on
    # the floor after 15-35 % of the goal-shift tasks that leave them out, 0 % with the expected
    # state); the
    # expected state alone rejects a step whose unneeded atom no draw produces (a learned
    # "pointing at it until calibrated" that an already calibrated satellite never shows)
    step_check: Literal["expected", "plan", "expected-first"] = "expected-first"
    max_actions: int = 80  # executed in the world per episode


@dataclass
class EpisodeResult:
    solved: bool
    actions: list[Action] = field(default_factory=list)
    replans: int = 0
    samples: int = 0
    planning_seconds: float = 0.0  # task planning (all skeletons)
    seconds: float = 0.0  # everything: grounding, planning, refinement, execution
    skeletons: list[list[tuple[str, tuple[str, ...]]]] = field(default_factory=list)
    reason: str = ""

    def to_json(self) -> dict:
        return {"solved": self.solved, "actions": len(self.actions), "replans": self.replans,
                "samples": self.samples, "planning_seconds": self.planning_seconds, "seconds": self.seconds,
                "skeleton": [[n, list(o)] for n, o in (self.skeletons[-1] if self.skeletons else [])],
                "reason": self.reason}


@dataclass
class Skeleton:
    steps: list[tuple[str, tuple[str, ...]]]
    expected: list[frozenset[tuple[str, ...]]]  # abstract state (atom keys) before step i / at the end
    universe: frozenset[tuple[str, ...]]  # the atom keys the expectations speak about
    seconds: float
    ground: GroundTask | None = None  # the task it was planned in (to replay the rest: ``rest_is_plan``)

    def rest_is_plan(self, i: int, observed: frozenset[tuple[str, ...]]) -> bool:
        """Whether steps ``i``, ``i + 1``, ... still reach the goal in the model from the abstract
        state ``observed`` (basic atom keys; derived atoms by the model's closure)."""
        gt = self.ground
        if gt is None:
            raise ValueError("a skeleton without its ground task cannot replay its rest")
        s = 0
        for key in observed & self.universe:
            s |= 1 << gt.atom_index[key]
        s = gt.close(s)
        for name, objs in self.steps[i:]:
            op = gt.operators[gt.operator_index[(name, objs)]]
            if not op.applicable(s):
                return False
            s = gt.successor(s, op)
        return gt.is_goal(s)

    def as_planned(self, i: int, observed: frozenset[tuple[str, ...]], check: str) -> bool:
        """Whether the abstract state ``observed`` after step ``i - 1`` is as the skeleton needs."""
        if check == "plan":
            return self.rest_is_plan(i, observed)
        return (observed & self.universe) == self.expected[i]


@dataclass(frozen=True)
class _Failure:
    step: tuple[str, tuple[str, ...]]
    abstract: frozenset[tuple[str, ...]]  # the abstract state it failed in


class _FailureMemory:
    """The ground steps that could not be refined, and where (``BilevelConfig.failure_scope``)."""

    def __init__(self, scope: str) -> None:
        self.scope = scope
        self.failures: list[_Failure] = []

    def add(self, step: tuple[str, tuple[str, ...]], abstract: frozenset[tuple[str, ...]]) -> None:
        self.failures.append(_Failure(step, abstract))

    def first_steps(self, abstract: frozenset[tuple[str, ...]]) -> set[tuple[str, tuple[str, ...]]]:
        """Steps excluded as the first step from ``abstract``: those that failed there."""
        return {f.step for f in self.failures if f.abstract == abstract}

    def local(self) -> list[tuple[str, tuple[str, ...], frozenset[tuple[str, ...]]]]:
        """Steps excluded wherever their local state is the one they failed in."""
        return [(*f.step, f.abstract) for f in self.failures] if self.scope == "local-state" else []


class BilevelPlanner:
    """Plans with a ``LearnedModel`` in an environment (``env.step`` simulates, ``env.observe``
    gives what the classifiers see, ``env.goal_reached`` checks the given goal classifiers)."""

    def __init__(self, model: LearnedModel, env: Simulator, config: BilevelConfig = BilevelConfig()) -> None:
        model.check_env(env)
        self.model = model
        self.env = env
        self.config = config

    # -- abstraction ------------------------------------------------------------------------------
    def abstract(self, state: State) -> frozenset[tuple[str, ...]]:
        return frozenset(a.key for a in self.model.ground(self.env.observe(state)))

    # -- task planning ----------------------------------------------------------------------------
    def skeleton(self, state: State, goal: Sequence[Sequence[str]], name: str = "task",
                 exclude: Iterable[tuple[str, tuple[str, ...]]] = (),
                 deadline: Deadline | None = None,
                 exclude_local: Iterable[tuple[str, tuple[str, ...], frozenset[tuple[str, ...]]]] = ()
                 ) -> Skeleton | None:
        """A skeleton from ``state`` whose first step is none of the ground steps ``exclude`` and
        that takes no step of ``exclude_local`` (step and the atoms where it failed) where that
        step's local state is the failed one (None: no plan).
        ``deadline`` (the task's overall one) bounds grounding, and the search gets what remains of
        it, at most ``planner_time_limit``; ``DeadlineExceeded`` once it passed."""
        from unipred_pddl.planning import SearchConfig, ground, search_ground
        from unipred_pddl.planning.exclusion import exclude_in_local_states, exclude_steps

        overall = deadline if deadline is not None else Deadline.unlimited()
        t0 = time.perf_counter()
        overall.check("skeleton planning")
        # local states first: the first-step marker of exclude_steps is no atom of the learned model
        task = exclude_steps(exclude_in_local_states(self.model.task(self.env.observe(state), goal, name),
                                                     exclude_local), exclude)
        gt = ground(task, overall)
        left = overall.remaining()
        limit = self.config.planner_time_limit if left is None else min(self.config.planner_time_limit, left)
        if self.config.planner == "fd":
            steps = self._fd_plan(task, limit)
        else:
            res = search_ground(gt, SearchConfig(self.config.search, self.config.heuristic, limit))
            steps = [(s.operator, tuple(s.objects)) for s in res.plan] if res.solved and res.plan is not None \
                else None
        if steps is None:
            # a search cut short by the overall deadline is a timeout, not a task without a plan
            overall.check("skeleton planning")
            return None
        basic = [(key, i) for key, i in gt.atom_index.items() if (gt.basic_mask >> i) & 1]
        s = gt.init
        expected = [frozenset(k for k, i in basic if (s >> i) & 1)]
        for name_, objs in steps:
            oi = gt.operator_index.get((name_, objs))
            if oi is None or not gt.operators[oi].applicable(s):
                return None  # an external plan the model does not accept
            s = gt.successor(s, gt.operators[oi])
            expected.append(frozenset(k for k, i in basic if (s >> i) & 1))
        return Skeleton(steps, expected, frozenset(k for k, _ in basic), time.perf_counter() - t0, gt)

    def _fd_plan(self, task: Task, limit: float) -> list[tuple[str, tuple[str, ...]]] | None:
        from unipred_pddl.pddl_io import write_domain, write_problem
        from unipred_pddl.planning.fd import solve_files

        with tempfile.TemporaryDirectory(prefix="unipred-bilevel-") as tmp:
            d, p = Path(tmp) / "domain.pddl", Path(tmp) / "problem.pddl"
            d.write_text(write_domain(task.domain))
            p.write_text(write_problem(task.problem, task.domain))
            res = solve_files(d, p, timeout=limit)
        if res.status != "solved":
            return None
        return [(n, tuple(o)) for n, o in res.plan]

    # -- refinement -------------------------------------------------------------------------------
    def refine(self, state: State, sk: Skeleton, rng: np.random.Generator, deadline: Deadline | None = None
               ) -> tuple[bool, list[Action], list[State], int]:
        """Depth-first sampling with backtracking; on failure the longest refined prefix. It
        stops, as failed, once ``deadline`` passed (asked before every sample: one simulation is
        the overrun)."""
        from unipred_pddl.planning.refinement import refine_backtracking

        k = self.config.samples_per_step
        per_step = 2 * k if self.config.step_check == "expected-first" else k

        def check_of(attempt: int) -> str:
            if self.config.step_check == "expected-first":
                return "expected" if attempt < k else "plan"
            return self.config.step_check

        def try_step(i: int, s: State, attempt: int) -> tuple[Action, State] | None:
            name, objs = sk.steps[i]
            spec = self.env.controller(name)
            sampler = self.model.samplers.get(name)
            obs = self.env.observe(s)
            # the second round of "expected-first" draws starts the sampler's sequence again
            draw = attempt % k if self.config.step_check == "expected-first" else attempt
            params = spec.params.sample(rng) if sampler is None else sampler.propose(obs, objs, rng, draw)
            a = Action.make(name, objs, spec.params.clip(params))
            s2 = self.env.step(s, a)
            return (a, s2) if sk.as_planned(i + 1, self.abstract(s2), check_of(attempt)) else None

        return refine_backtracking(state, len(sk.steps), try_step, per_step,
                                   self.config.max_samples, None if deadline is None else deadline.expired)

    # -- closed loop ------------------------------------------------------------------------------
    def solve(self, init: State, goal: Sequence[GoalAtom], rng: np.random.Generator, name: str = "task",
              world_step: Callable[[State, Action], State] | None = None) -> EpisodeResult:
        cfg = self.config
        world = world_step or self.env.step
        t0 = time.perf_counter()
        deadline = Deadline(cfg.time_limit)
        out = EpisodeResult(False)
        try:
            self._episode(init, goal, rng, name, world, deadline, out)
        except DeadlineExceeded as e:
            out.solved = False
            out.reason = f"timeout: {e}"
        if out.solved:
            out.reason = ""
        out.seconds = time.perf_counter() - t0
        return out

    def _episode(self, init: State, goal: Sequence[GoalAtom], rng: np.random.Generator, name: str,
                 world: Callable[[State, Action], State], deadline: Deadline, out: EpisodeResult) -> None:
        """Plan, refine, execute and replan into ``out``; ``DeadlineExceeded`` when ``deadline`` passes."""
        cfg = self.config
        state = init
        failed = _FailureMemory(cfg.failure_scope)
        for attempt in range(cfg.max_replans + 1):
            out.replans = attempt
            if self.env.goal_reached(state, goal):
                out.solved = True
                break
            here = self.abstract(state)
            first, local = failed.first_steps(here), failed.local()
            sk = self.skeleton(state, goal, name, first, deadline, local)
            if sk is None and local:  # none avoids them all: only the steps that failed right here
                sk = self.skeleton(state, goal, name, first, deadline)
            if sk is None and first:  # none avoids those: try the old ones
                sk = self.skeleton(state, goal, name, deadline=deadline)
            if sk is None:
                out.reason = "no abstract plan from the current state"
                break
            out.planning_seconds += sk.seconds
            out.skeletons.append(sk.steps)
            ok, acts, _, used = self.refine(state, sk, rng, deadline)
            out.samples += used
            if not ok:
                deadline.check("refinement")  # cut short by the deadline: nothing of it is executed
            # the step after the longest refined prefix could not be refined where the prefix ends
            stuck = sk.steps[len(acts)] if cfg.exclude_failed_steps and not ok and len(acts) < len(sk.steps) \
                else None
            if not acts:
                if stuck is not None:
                    failed.add(stuck, here)
                out.reason = f"could not refine step 0 ({sk.steps[0][0]})" if sk.steps else "empty plan"
                continue
            for i, a in enumerate(acts):
                if len(out.actions) >= cfg.max_actions:
                    out.reason = f"executed {cfg.max_actions} actions"
                    break
                state = world(state, a)
                out.actions.append(a)
                # a step refined as expected runs as expected in a deterministic world; one accepted
                # by the second round only keeps the plan, so execution asks no more than that
                check = "expected" if cfg.step_check == "expected" else "plan"
                if not sk.as_planned(i + 1, self.abstract(state), check):
                    out.reason = f"after {a.controller}: the world differs from the plan; replanning"
                    break
            else:
                if ok and self.env.goal_reached(state, goal):
                    out.solved = True
                    break
                if not ok:
                    out.reason = "refinement failed part-way; replanning"
                    if stuck is not None:  # the world is where the prefix was planned to end
                        failed.add(stuck, self.abstract(state))
            if len(out.actions) >= cfg.max_actions:
                break
        else:
            out.solved = self.env.goal_reached(state, goal)
