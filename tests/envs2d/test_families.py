"""Goal-shift task families (``Env.task_families``) and side effects (``Env.side_effects``): every
family of every env is deterministic, made of the env's goal predicates, and solved by the oracle."""

from __future__ import annotations

import numpy as np
import pytest

from envs2d import make_env
from envs2d.oracle import OracleSolver
from envs2d.world import feature_dicts, state_from_dicts

ENVS = ("table_clean", "blocks", "satellites", "tools", "packing")


@pytest.mark.parametrize("name", ENVS)
def test_the_oracle_solves_tasks_of_every_family(name: str) -> None:
    env = make_env(name)
    solver = OracleSolver(env)
    families = env.task_families()
    assert {"one-goal-atom", "goal-subset"} <= {f.name for f in families}
    goal_preds = {p.name for p in env.given_predicates}
    for fam in families:
        for k, task in enumerate(fam.tasks("test", 2, seed=0)):
            assert task.goal and {g[0] for g in task.goal} <= goal_preds
            assert task.meta["family"] == fam.name
            res = solver.solve(task, np.random.default_rng([0, k, 1]))
            assert env.goal_reached(res.states[-1], task.goal), (fam.name, k, res.reason)
            assert env.side_effects(task.init, res.states[-1]) == [], (fam.name, k)


@pytest.mark.parametrize("name", ENVS)
def test_families_are_deterministic_in_the_seed(name: str) -> None:
    env = make_env(name)
    for fam in env.task_families():
        a, b = fam.tasks("test", 2, seed=3), fam.tasks("test", 2, seed=3)
        assert [t.goal for t in a] == [t.goal for t in b]
        assert all(np.array_equal(x.init.vector(o), y.init.vector(o)) for x, y in zip(a, b, strict=True)
                   for o in x.init.objects)


def test_table_clean_families_shift_goal_and_start() -> None:
    env = make_env("table_clean")
    fams = {f.name: f for f in env.task_families()}
    for t in fams["clean-only"].tasks("test", 3):
        assert t.goal == (("clean", "table1"),)
    for t in fams["one-toy-in-box"].tasks("test", 3):
        assert len(t.goal) == 1 and t.goal[0][0] == "in-box" and not env.goal_reached(t.init, t.goal)
    for t in fams["start-toys-boxed"].tasks("test", 3):
        assert env.goal_reached(t.init, [g for g in t.goal if g[0] == "in-box"])
    for t in fams["start-holding-towel"].tasks("test", 3):
        assert t.init.get(t.init.obj("towel1"), "held") > 0.5
    for t in fams["goal-subset"].tasks("test", 5):
        assert 1 <= len(t.goal) < 5


def test_table_clean_side_effects_name_a_toy_on_the_floor_and_a_tipped_box() -> None:
    env = make_env("table_clean")
    task = env.sample_task("test", np.random.default_rng(0))
    w = feature_dicts(task.init)
    toy = next(o.name for o in task.init.objects_of_type("toy") if w[o.name]["held"] < 0.5)
    w[toy].update(x=-0.5, y=2.0, z=-0.8)
    w["box1"]["upright"] = 0.0
    final = state_from_dicts(task.init.objects, w, {t.name: t.feature_names for t in env.types},
                             dict(task.init.hidden))
    assert env.side_effects(task.init, task.init) == []
    effects = env.side_effects(task.init, final)
    assert f"{toy} on the floor" in effects and "box1 tipped over" in effects


def test_blocks_side_effects_name_a_block_on_the_floor() -> None:
    env = make_env("blocks")
    task = env.sample_task("test", np.random.default_rng(0))
    w = feature_dicts(task.init)
    w["b0"].update(x=-1.0, y=-2.5)
    final = state_from_dicts(task.init.objects, w, env.feature_names)
    assert env.side_effects(task.init, final) == ["b0 on the floor"]


def test_an_env_without_its_own_side_effects_reports_none() -> None:
    env = make_env("satellites")
    task = env.sample_task("test", np.random.default_rng(0))
    assert env.side_effects(task.init, task.init) == []
