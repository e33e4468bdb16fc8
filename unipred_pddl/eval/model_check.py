"""Check a learned model against the oracle on states the oracle reaches and perturbations of them.

States: the oracle's rollouts of ``tasks`` test tasks (task ``k`` seeded ``(seed, CHECK_OFFSET +
k)``), and from every rollout state a random walk of up to ``walk`` valid oracle controller
executions (a random ground controller the oracle's operators allow, its parameters from the
oracle sampler, kept while the next state is the one the oracle's operator predicts).

On every state and for every ground controller (a controller with typed objects):

- applicability: the learned model's operator applies (its precondition holds on the learned
  classifiers' abstract state, derived atoms by closure) against the oracle's (the oracle PDDL's
  operator on the oracle classifiers' abstract state); precision and recall per controller,
  positive = applicable;

and on every valid transition (state, ground controller, next state) of the rollouts and walks:

- given effects: the given goal atoms of the learned model's predicted next abstract state equal
  those of the actual next state (learned predicates are compared with the oracle's only through
  the given predicates both share);
- effect consistency: the learned model's predicted next abstract state (given and learned basic
  atoms) equals the learned classifiers' reading of the actual next state.

Effects are scored on transitions where the learned operator applies (``predicted``). This module
and ``eval.families`` are where the oracle is read in evaluation; learning never reads it.
Results: ``RUN/eval_model_check.json`` and ``.md``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from unipred_pddl import git_commit, version
from unipred_pddl.data import Action, State
from unipred_pddl.eval.learned import open_run
from unipred_pddl.learning.model import LearnedModel
from unipred_pddl.logic import And, Domain, GroundAtom, Object, PredicateKind, Problem, Task
from unipred_pddl.outputs import write_text

if TYPE_CHECKING:
    from envs2d import Env
    from envs2d.oracle import OracleSolver
    from unipred_pddl.planning.grounding import GroundTask

CHECK_OFFSET = 3_000_000
CHECK_TASKS = 10
WALK = 3
GroundController = tuple[str, tuple[str, ...]]
Key = tuple[str, ...]


class AbstractView(Protocol):
    """A symbolic model of an env: a PDDL domain and the abstract states of simulator states."""

    @property
    def domain(self) -> Domain: ...

    def atoms_many(self, states: Sequence[State]) -> list[frozenset[GroundAtom]]:
        """The non-derived atoms of each state (the grounding computes the derived ones)."""
        ...


@dataclass
class LearnedView:
    """A learned model reading the env's observations."""

    model: LearnedModel
    env: Env

    @property
    def domain(self) -> Domain:
        return self.model.domain

    def atoms_many(self, states: Sequence[State]) -> list[frozenset[GroundAtom]]:
        return self.model.ground_many([self.env.observe(s) for s in states])


@dataclass
class OracleView:
    """The oracle PDDL with the oracle classifiers (on the simulator state); ``domain`` may be
    replaced (tests break an operator of it)."""

    solver: OracleSolver
    domain_override: Domain | None = None

    @property
    def domain(self) -> Domain:
        return self.domain_override if self.domain_override is not None else self.solver.domain

    def atoms_many(self, states: Sequence[State]) -> list[frozenset[GroundAtom]]:
        dom = self.domain
        out = []
        for s in states:
            by_name = {o.name: o for o in s.objects}
            out.append(frozenset(GroundAtom(dom.predicate(k[0]), tuple(by_name[n] for n in k[1:]))
                                 for k in self.solver.abstract(s)))
        return out


def ground_at(domain: Domain, objects: Sequence[Object], atoms: Iterable[GroundAtom]) -> GroundTask:
    """The ground task with ``atoms`` as its initial state (and an empty goal)."""
    from unipred_pddl.planning import ground

    return ground(Task(domain, Problem("check", domain.name, tuple(objects), frozenset(atoms), And(()))))


def applicable(gt: GroundTask) -> set[GroundController]:
    return {(op.name, op.objects) for op in gt.operators if op.applicable(gt.init)}


def ground_controllers(env: Env, objects: Sequence[Object]) -> list[GroundController]:
    out = []
    for c in env.controllers:
        pools = [[o.name for o in objects if t in o.types] for t in c.arg_types]
        out += [(c.name, tuple(combo)) for combo in product(*pools)]
    return out


def _keys(gt: GroundTask, s: int, names: set[str]) -> frozenset[Key]:
    return frozenset(k for k, i in gt.atom_index.items() if k[0] in names and (s >> i) & 1)


@dataclass
class _Counts:
    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0
    transitions: int = 0
    predicted: int = 0
    given_ok: int = 0
    consistent: int = 0
    given_errors: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        def ratio(a: int, b: int) -> float | None:
            return a / b if b else None

        return {"tp": self.tp, "fp": self.fp, "fn": self.fn, "tn": self.tn,
                "precision": ratio(self.tp, self.tp + self.fp), "recall": ratio(self.tp, self.tp + self.fn),
                "transitions": self.transitions, "predicted": self.predicted,
                "given_effect_accuracy": ratio(self.given_ok, self.predicted),
                "effect_consistency": ratio(self.consistent, self.predicted),
                "given_effect_errors": self.given_errors[:5]}


def collect_states(env: Env, solver: OracleSolver, oracle_view: AbstractView, tasks: int, seed: int,
                   walk: int = WALK) -> tuple[list[State], list[tuple[int, GroundController, int]], dict[str, int]]:
    """Oracle rollout states of ``tasks`` test tasks and random walks of valid oracle executions
    from them: the states, the valid transitions ``(i, controller, j)`` between them, and counts."""
    states: list[State] = []
    transitions: list[tuple[int, GroundController, int]] = []
    info = {"tasks": tasks, "solved": 0, "rollout_states": 0, "walk_states": 0, "walk_failures": 0}
    samplers = env.oracle().samplers
    dom = oracle_view.domain
    fluent = {p.name for p in dom.predicates if p.kind is not PredicateKind.DERIVED}
    for k in range(tasks):
        rng = np.random.default_rng([seed, CHECK_OFFSET + k])
        task = env.sample_task("test", rng)
        res = solver.solve(task, rng)
        info["solved"] += int(res.solved)
        base = len(states)
        states += res.states
        info["rollout_states"] += len(res.states)
        transitions += [(base + i, (a.controller, a.objects), base + i + 1) for i, a in enumerate(res.actions)]
        for i in range(len(res.states)):
            cur = base + i
            for _ in range(walk):
                s = states[cur]
                gt = ground_at(dom, s.objects, oracle_view.atoms_many([s])[0])
                ops = sorted(op for op in applicable(gt))
                if not ops:
                    break
                name, objs = ops[int(rng.integers(len(ops)))]
                op = gt.operators[gt.operator_index[(name, objs)]]
                expected = _keys(gt, gt.successor(gt.init, op), fluent)
                sample = samplers[name](s, tuple(s.obj(o) for o in objs), rng)
                params = env.controller(name).params.clip(sample.tolist())
                s2 = env.step(s, Action.make(name, objs, params.tolist()))
                got = frozenset(k for k in solver.abstract(s2) if k[0] in fluent)
                if got != expected:
                    info["walk_failures"] += 1
                    break
                states.append(s2)
                transitions.append((cur, (name, objs), len(states) - 1))
                info["walk_states"] += 1
                cur = len(states) - 1
    return states, transitions, info


def check_model(learned: AbstractView, oracle: AbstractView, env: Env, states: Sequence[State],
                transitions: Sequence[tuple[int, GroundController, int]],
                learned_basic: Iterable[str] | None = None) -> dict[str, Any]:
    """Applicability precision/recall and effect accuracy of ``learned`` against ``oracle``.

    ``learned_basic``: the learned model's own basic predicates (for effect consistency; by
    default every non-derived predicate of its domain)."""
    ldom = learned.domain
    goal_names = {p.name for p in env.given_predicates if p.kind is PredicateKind.GOAL}
    own = set(learned_basic) if learned_basic is not None else \
        {p.name for p in ldom.predicates if p.kind is not PredicateKind.DERIVED}
    own |= goal_names
    defined = {p.name for p in ldom.predicates if p.kind is PredicateKind.DERIVED} & goal_names
    l_atoms = learned.atoms_many(states)
    o_atoms = oracle.atoms_many(states)
    counts: dict[str, _Counts] = {c.name: _Counts() for c in env.controllers}
    l_ground: dict[int, GroundTask] = {}
    for i, s in enumerate(states):
        gl = ground_at(ldom, s.objects, l_atoms[i])
        go = ground_at(oracle.domain, s.objects, o_atoms[i])
        l_ground[i] = gl
        al, ao = applicable(gl), applicable(go)
        for gc in ground_controllers(env, s.objects):
            c = counts[gc[0]]
            if gc in al:
                if gc in ao:
                    c.tp += 1
                else:
                    c.fp += 1
            elif gc in ao:
                c.fn += 1
            else:
                c.tn += 1
    for i, gc, j in transitions:
        c = counts[gc[0]]
        c.transitions += 1
        gl = l_ground[i]
        idx = gl.operator_index.get(gc)
        if idx is None or not gl.operators[idx].applicable(gl.init):
            continue
        c.predicted += 1
        succ = gl.successor(gl.init, gl.operators[idx])
        pred_given = _keys(gl, succ, goal_names)
        # a given goal predicate the model defines by a derived form is not among the grounded
        # atoms (PDDL derives it): read it from the closed state of the next state's grounding
        closed = _keys(l_ground[j], l_ground[j].init, defined) if defined else frozenset()
        actual_given = frozenset(a.key for a in l_atoms[j] if a.predicate.name in goal_names) | closed
        if pred_given == actual_given:
            c.given_ok += 1
        else:
            c.given_errors.append({"controller": [gc[0], *gc[1]], "predicted_only": sorted(pred_given - actual_given),
                                   "actual_only": sorted(actual_given - pred_given)})
        if _keys(gl, succ, own) == frozenset(a.key for a in l_atoms[j] if a.predicate.name in own) | closed:
            c.consistent += 1
    per = {name: c.to_json() for name, c in counts.items()}
    total = _Counts()
    for c in counts.values():
        for f in ("tp", "fp", "fn", "tn", "transitions", "predicted", "given_ok", "consistent"):
            setattr(total, f, getattr(total, f) + getattr(c, f))
    return {"states": len(states), "transitions": len(transitions), "per_controller": per,
            "total": {k: v for k, v in total.to_json().items() if k != "given_effect_errors"}}


def check_model_run(run_dir: Path | str, tasks: int = CHECK_TASKS, seed: int = 0, env: Env | None = None,
                    domain: str | None = None, walk: int = WALK) -> dict[str, Any]:
    """``unipred eval RUN --check-model``: writes ``RUN/eval_model_check.json`` and returns it."""
    from envs2d.oracle import OracleSolver

    run_dir = Path(run_dir)
    model, env = open_run(run_dir, env, domain)
    t0 = time.perf_counter()
    solver = OracleSolver(env)
    oracle = OracleView(solver)
    states, transitions, info = collect_states(env, solver, oracle, tasks, seed, walk)
    res = check_model(LearnedView(model, env), oracle, env, states, transitions,
                      [b.name for b in model.basics])
    res = {"env": model.env_name, **info, **res, "config": {"seed": seed, "tasks": tasks, "walk": walk},
           "seconds": time.perf_counter() - t0, "unipred_version": version(), "git_commit": git_commit()}
    write_text(run_dir / "eval_model_check.json", json.dumps(res, indent=1) + "\n")
    write_text(run_dir / "eval_model_check.md", check_markdown(res))
    return res


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f}%"


def check_markdown(res: dict[str, Any]) -> str:
    lines = ["| controller | precision | recall | tp | fp | fn | transitions | predicted | given effects | "
             "effect consistency |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, c in [*res["per_controller"].items(), ("all", res["total"])]:
        lines.append(f"| {name} | {_pct(c['precision'])} | {_pct(c['recall'])} | {c['tp']} | {c['fp']} | "
                     f"{c['fn']} | {c['transitions']} | {c['predicted']} | {_pct(c['given_effect_accuracy'])} | "
                     f"{_pct(c['effect_consistency'])} |")
    return "\n".join(lines) + "\n"


def check_rich_tables(res: dict[str, Any]) -> list[Any]:
    from rich.table import Table

    table = Table(title=f"model check against the oracle ({res['states']} states, {res['transitions']} "
                        "transitions)")
    cols = ("controller", "precision", "recall", "tp", "fp", "fn", "transitions", "predicted", "given effects",
            "effect consistency")
    for col in cols:
        table.add_column(col, justify="left" if col == "controller" else "right")
    for name, c in [*res["per_controller"].items(), ("all", res["total"])]:
        table.add_row(name, _pct(c["precision"]), _pct(c["recall"]), str(c["tp"]), str(c["fp"]), str(c["fn"]),
                      str(c["transitions"]), str(c["predicted"]), _pct(c["given_effect_accuracy"]),
                      _pct(c["effect_consistency"]))
    return [table]
