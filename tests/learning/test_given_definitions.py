"""A given goal that quantifies over the world: selection defines it by a derived form.

The lamps world (test-only, built from unipred_pddl.data types): a robot and lamps (feature
``on``); the controller ``switch-on(?r - robot, ?l - lamp)`` turns one lamp on; the given 0-ary goal
``all-lit`` holds when every lamp is on. A scripted demonstrator switches on the lamps that are off,
in a random order. No controller changes ``all-lit`` consistently (only the last switch makes it
true), so without a definition no operator reaches it; with one, ``all-lit := every-lamp-lit``
over the invented ``lit(?l)`` and the planners reach it through ``lit``, for any number of lamps.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from unipred_pddl.data import Action, ControllerSpec, Dataset, GivenDomain, State, Trajectory
from unipred_pddl.learning.effects import ControllerEffect, EffectHypothesis, EffectKind
from unipred_pddl.learning.learned_predicate import LearnedPredicate, register_classifier_class
from unipred_pddl.learning.model import LearnedModel
from unipred_pddl.learning.pipeline import ground_demos, learn_from_pool
from unipred_pddl.learning.samplers import SamplerConfig
from unipred_pddl.learning.selection import SelectionConfig, Selector
from unipred_pddl.logic import Object, Predicate, PredicateKind, Type, Variable

ROBOT = Type("robot", ("object",), ("x",))
LAMP = Type("lamp", ("object",), ("on",))
TYPES = (ROBOT, LAMP)
FN = {t.name: t.feature_names for t in TYPES}
CONTROLLERS = (ControllerSpec("switch-on", ("robot", "lamp")),)
ALL_LIT = Predicate("all-lit", (), PredicateKind.GOAL)
GOAL = (("all-lit",),)
FAST = SamplerConfig(epochs=5)


def all_lit(state: State, objs: tuple[Object, ...]) -> bool:
    return all(state.get(o, "on") > 0.5 for o in state.objects if o.type == "lamp")


def _state(objs: tuple[Object, ...], on: dict[str, float]) -> State:
    return State(objs, {o.name: np.asarray([0.0] if o.type == "robot" else [on[o.name]], np.float32)
                        for o in objs}, FN)


def initial(rng: np.random.Generator, n_lamps: int) -> State:
    objs = (Object("r", ("robot",)), *(Object(f"l{i}", ("lamp",)) for i in range(n_lamps)))
    on = {f"l{i}": float(rng.random() < 0.4) for i in range(n_lamps)}
    on[f"l{int(rng.integers(n_lamps))}"] = 0.0  # at least one lamp is off: the goal is not reached yet
    return _state(objs, on)


def step(state: State, action: Action) -> State:
    on = {o.name: state.get(o, "on") for o in state.objects if o.type == "lamp"}
    if action.controller == "switch-on":
        on[action.objects[1]] = 1.0
    return _state(state.objects, on)


def demos(n: int, seed: int = 0) -> Dataset:
    """The scripted demonstrator: every lamp that is off, switched on in a random order."""
    rng = np.random.default_rng(seed)
    trajs = []
    for k in range(n):
        s = initial(rng, 2 + k % 2)
        off = [o.name for o in s.objects if o.type == "lamp" and s.get(o, "on") < 0.5]
        states, actions = [s], []
        for name in rng.permutation(off):
            actions.append(Action("switch-on", ("r", str(name))))
            states.append(step(states[-1], actions[-1]))
        trajs.append(Trajectory(s.objects, tuple(states), tuple(actions), GOAL))
    return Dataset("lamps", TYPES, trajs, CONTROLLERS)


@register_classifier_class
class LampOn:
    """The invented "lit" predicate's classifier (a threshold on the observed feature)."""

    def holds(self, state: State, objs: tuple[Object, ...]) -> bool:
        return state.get(objs[0], "on") > 0.5

    def save(self, path: Path) -> None:
        Path(path).write_text(json.dumps({"lamp_on": True}))

    @staticmethod
    def load(path: Path) -> LampOn:
        return LampOn()


def pool() -> list[LearnedPredicate]:
    lit = Predicate("lit", (Variable("?x0", ("lamp",)),), PredicateKind.BASIC)
    hyp = EffectHypothesis(("lamp",), (ControllerEffect("switch-on", EffectKind.ADD, (1,)),))
    return [LearnedPredicate(lit, hyp, LampOn(), 0.0)]


GIVEN = GivenDomain("lamps", TYPES, CONTROLLERS, (ALL_LIT,), {"all-lit": all_lit})


@dataclass
class Task:
    init: State
    goal: tuple[tuple[str, ...], ...]
    name: str = "lamps"


class LampSim:
    """The lamps world as bilevel planning sees it (``data.Simulator``)."""

    name = "lamps"
    types = TYPES

    def controller(self, name: str) -> ControllerSpec:
        return next(c for c in CONTROLLERS if c.name == name)

    def observe(self, state: State) -> State:
        return state

    def step(self, state: State, action: Action) -> State:
        return step(state, action)

    def goal_reached(self, state: State, goal: Iterable[Sequence[str]]) -> bool:
        return all(all_lit(state, ()) for g in goal if g[0] == "all-lit")


def test_tasks(n: int, lamps: int = 5) -> list[Task]:
    rng = np.random.default_rng(7)
    return [Task(initial(rng, lamps), GOAL, f"lamps{i}") for i in range(n)]


test_tasks.__test__ = False  # type: ignore[attr-defined]  # a helper, not a test


@pytest.fixture(scope="module")
def learned() -> tuple[Dataset, tuple, tuple]:
    ds = demos(6)
    on = learn_from_pool(ds, GIVEN, pool(), SelectionConfig(), FAST)
    off = learn_from_pool(ds, GIVEN, pool(), SelectionConfig(define_given=False), FAST)
    return ds, on, off


def _effect_names(model: LearnedModel) -> set[str]:
    return {a.predicate.name for o in model.domain.operators for e in o.effects for a in (*e.add, *e.delete)}


def test_without_a_definition_nothing_reaches_the_quantified_goal(learned) -> None:
    _, _, (model, sel) = learned
    assert sel.definitions == []
    assert "all-lit" not in _effect_names(model)  # no controller makes it true consistently
    assert not model.domain.axioms or "all-lit" not in {a.predicate.name for a in model.domain.axioms}
    for t in test_tasks(2):
        assert model.plan(t.init, t.goal, time_limit=5) is None
        assert not model.solve(LampSim(), t).solved


def test_selection_defines_the_goal_by_every_lamp_lit(learned) -> None:
    _, (model, sel), _ = learned
    assert sel.basic == ["lit"]
    assert [(d.name, d.base.name, d.form, d.argument) for d in sel.definitions] == [("all-lit", "lit", "forall", 0)]
    axioms = {a.predicate.name: a for a in model.domain.axioms}
    assert "all-lit" in axioms and axioms["all-lit"].predicate.kind is PredicateKind.DERIVED
    assert "all-lit" not in _effect_names(model)  # PDDL: a derived predicate is in no effect
    pddl = model.domain_pddl()
    assert "(:derived (all-lit)" in pddl and "(forall (?x0 - lamp) (lit ?x0))" in pddl
    s = test_tasks(1)[0].init
    assert "all-lit" not in {a.predicate.name for a in model.ground(s)}  # by closure, never init


def test_planners_solve_tasks_with_more_lamps_than_in_training(learned, tmp_path) -> None:
    from unipred_pddl.pddl_io import read_task
    from unipred_pddl.planning import plan, validate_plan
    from unipred_pddl.planning.fd import solve_files

    _, (model, _), _ = learned
    tasks = test_tasks(3, lamps=5)
    for t in tasks:
        steps = model.plan(t.init, t.goal, time_limit=5)
        off = {o.name for o in t.init.objects if o.type == "lamp" and t.init.get(o, "on") < 0.5}
        assert steps is not None and {objs[1] for _, objs in steps} == off
        res = model.solve(LampSim(), t)
        assert res.solved, res.reason
    paths = model.export_pddl(tmp_path / "pddl", [(t.name, t.init, t.goal) for t in tasks])
    for prob in paths[1:]:
        task = read_task(paths[0], prob)
        ours = plan(task, search="astar", heuristic="hff", time_limit=10)
        assert ours.solved and ours.plan is not None
        fd = solve_files(paths[0], prob, timeout=60)
        assert fd.status == "solved", fd.message
        assert validate_plan(task, list(fd.plan)).valid


def test_a_saved_model_keeps_the_definition(learned, tmp_path) -> None:
    _, (model, sel), _ = learned
    model.save(tmp_path / "m")
    back = LearnedModel.load(tmp_path / "m", {"all-lit": all_lit})
    assert back.domain_pddl() == model.domain_pddl()
    assert [d.defines for d in back.derived] == ["all-lit"]
    t = test_tasks(1)[0]
    assert back.plan(t.init, t.goal, time_limit=5) == model.plan(t.init, t.goal, time_limit=5)
    from unipred_pddl.learning.selection import SelectionResult

    again = SelectionResult.from_json(sel.to_json(), [ALL_LIT, *(b.predicate for b in pool())])
    assert again.definitions == sel.definitions


def test_only_a_form_that_agrees_defines_the_goal() -> None:
    """Agreement is measured on the data: a goal classifier that never holds has nothing to agree
    on, one that also holds with one lamp off agrees too rarely, and "some lamp is off" is the
    form ∃l. ¬lit(l)."""
    ds = demos(6)

    def n_off(s: State) -> int:
        return sum(s.get(o, "on") < 0.5 for o in s.objects if o.type == "lamp")

    def forms(classifier: object) -> list[tuple[str, int | None]]:
        given = GivenDomain("lamps", TYPES, CONTROLLERS, (ALL_LIT,), {"all-lit": classifier})  # type: ignore[dict-item]
        sel = Selector("lamps", TYPES, CONTROLLERS, ground_demos(ds, given, pool()), given.given_predicates, pool())
        return [(d.form, d.argument) for d in sel.definitions(["lit"])]

    assert forms(all_lit) == [("forall", 0)]
    assert forms(lambda s, o: False) == []
    assert forms(lambda s, o: n_off(s) <= 1) == []
    assert forms(lambda s, o: not all_lit(s, o)) == [("exists-not", 0)]
    assert forms(all_lit) and not Selector("lamps", TYPES, CONTROLLERS, ground_demos(ds, GIVEN, pool()),
                                           GIVEN.given_predicates, pool(),
                                           SelectionConfig(define_given=False)).definitions(["lit"])


def test_a_run_folder_records_the_definition_and_bilevel_fd_solves(tmp_path) -> None:
    from unipred_pddl.learning.bilevel import BilevelConfig
    from unipred_pddl.learning.config import DataConfig, LearnConfig
    from unipred_pddl.learning.pipeline import run_pipeline

    demos(6).save(tmp_path / "data")
    cfg = LearnConfig(data=DataConfig(domain="lamps", data=str(tmp_path / "data")), samplers=FAST)
    model = run_pipeline(tmp_path / "run", cfg, GIVEN, invent=lambda *a: (pool(), {"classifier_trainings": 1}))
    stage = json.loads((tmp_path / "run" / "stages" / "selection.json").read_text())
    assert stage["definitions"] == [{"name": "all-lit", "base": "lit", "form": "forall", "argument": 0,
                                     "defines": "all-lit"}]
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["given_definitions"] == {"all-lit": "every-lamp-lit"}
    log = (tmp_path / "run" / "log.txt").read_text()
    assert "all-lit defined as every-lamp-lit" in log and "all-lit := every-lamp-lit" in log
    t = test_tasks(1, lamps=6)[0]
    res = model.solve(LampSim(), t, config=BilevelConfig(planner="fd"))
    assert res.solved, res.reason


@dataclass
class _View:
    """The learned model as the model check reads it (``eval.model_check.AbstractView``)."""

    model: LearnedModel

    @property
    def domain(self):  # type: ignore[no-untyped-def]
        return self.model.domain

    def atoms_many(self, states: Sequence[State]) -> list:
        return self.model.ground_many(states)


def test_the_model_check_reads_a_defined_goal_from_the_closure(learned) -> None:
    """Checked against itself, the defined model predicts every given effect: the next state's
    ``all-lit`` is derived, not grounded, and the check reads it from the closure."""
    from unipred_pddl.eval.model_check import check_model

    ds, (model, _), _ = learned
    env = type("LampsEnv", (), {"given_predicates": (ALL_LIT,), "controllers": CONTROLLERS})()
    states, transitions = [], []
    for tr in ds.trajectories:
        for k, a in enumerate(tr.actions):
            transitions.append((len(states), (a.controller, tuple(a.objects)), len(states) + 1))
            states += [tr.states[k], tr.states[k + 1]]
    res = check_model(_View(model), _View(model), env, states, transitions)  # type: ignore[arg-type]
    total = res["total"]
    assert total["predicted"] == len(transitions) > 0
    assert total["given_effect_accuracy"] == 1.0 and total["effect_consistency"] == 1.0
