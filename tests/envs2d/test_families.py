"""Goal-shift task families (``Env.task_families``) and side effects (``Env.side_effects``): every
family of every env is deterministic, made of the env's goal predicates, and solved by the oracle."""

from __future__ import annotations

import numpy as np
import pytest

from envs2d import make_env
from envs2d.oracle import OracleSolver
from envs2d.world import feature_dicts, state_from_dicts
from unipred_pddl.data import Action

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


def test_satellites_families_shift_goal_and_start() -> None:
    env = make_env("satellites")
    fams = {f.name: f for f in env.task_families()}
    for t in fams["one-instrument"].tasks("test", 4):
        assert len({g[0] for g in t.goal}) == 1 and len(t.goal) == 3
        assert not any(t.init.get(o, "calibrated") > 0.5 for o in t.init.objects_of_type("satellite"))
    for t in fams["every-reading-one-target"].tasks("test", 4):
        assert len(t.goal) >= 2 and len({g[1] for g in t.goal}) == 1 and len({g[0] for g in t.goal}) == len(t.goal)
    for t in fams["start-calibrated"].tasks("test", 3):
        assert all(t.init.get(o, "calibrated") > 0.5 for o in t.init.objects_of_type("satellite"))
        assert not env.goal_reached(t.init, t.goal)


def test_satellites_report_no_side_effects_after_an_episode() -> None:
    # nothing a satellite does is undone or unwanted: an oracle episode that shoots chemicals,
    # calibrates and takes readings reports nothing
    env = make_env("satellites")
    task = env.sample_task("test", np.random.default_rng(0))
    res = OracleSolver(env).solve(task, np.random.default_rng(1))
    assert env.goal_reached(res.states[-1], task.goal)
    assert env.side_effects(task.init, task.init) == [] and env.side_effects(task.init, res.states[-1]) == []


def test_tools_side_effects_name_an_item_left_loose_on_a_board() -> None:
    env = make_env("tools")
    task = env.sample_task("test", np.random.default_rng(0))
    item = next(o for o in task.init.objects if o.type in ("bolt", "screw", "nail"))
    handle = task.init.hidden["rects"][item.name][0]
    state = env.step(task.init, Action.make(f"pick-{item.type}", ["robot", item], [handle.cx, handle.cy]))
    state = env.step(state, Action.make(f"place-{item.type}", ["robot", item, "board1"], [0.0, 0.0]))
    assert state.get(item, "held") < 0.5 and state.get(item, "x") == pytest.approx(state.get("board1", "x"))
    assert env.side_effects(task.init, task.init) == []
    assert env.side_effects(task.init, state) == [f"{item.name} loose on board1"]
    # fastened there, or loose from the start: nothing to report
    assert env.side_effects(task.init, state.with_features({item.name: {"fastened": 1.0}})) == []
    assert env.side_effects(state, state) == []


def test_packing_families_shift_the_start() -> None:
    from envs2d.packing import NARROW, WIDE

    env = make_env("packing")
    fams = {f.name: f for f in env.task_families()}
    for t in fams["start-holding"].tasks("test", 3):
        held = [o for o in t.init.objects_of_type("item") if t.init.get(o, "held") > 0.5]
        assert len(held) == 1 and t.init.get("robot", "hand_empty") < 0.5
        assert not env.goal_reached(t.init, [("packed", held[0].name)])
    for split in ("train", "test"):
        for t in fams["start-one-packed"].tasks(split, 3):
            assert sum(env.goal_reached(t.init, [g]) for g in t.goal) == 1
        for t in fams["dividers-to-move"].tasks(split, 3):
            widths = [env.region_widths(t.init, b) for b in t.init.objects_of_type("box")]
            assert all(min(w) < NARROW for w in widths)
            assert len(t.goal) > sum(x >= WIDE for w in widths for x in w)
            assert not any(env.goal_reached(t.init, [g]) for g in t.goal)


def test_the_oracle_solves_packing_families_on_train_starts() -> None:
    # train has no pre-packed items and its own box count: the shifted starts must be solvable there too
    env = make_env("packing")
    solver = OracleSolver(env)
    fams = {f.name: f for f in env.task_families()}
    for name in ("start-holding", "start-one-packed", "dividers-to-move"):
        for k, task in enumerate(fams[name].tasks("train", 2, seed=1)):
            res = solver.solve(task, np.random.default_rng([1, k, 1]))
            assert env.goal_reached(res.states[-1], task.goal), (name, k, res.reason)
            assert env.side_effects(task.init, res.states[-1]) == [], (name, k)


def test_the_oracle_solves_every_start_holding_task() -> None:
    # with an item in hand no divider can move and nothing puts the item back on the table: the
    # family keeps only starts where the other items still fit once the held one is placed
    env = make_env("packing")
    solver = OracleSolver(env)
    fam = next(f for f in env.task_families() if f.name == "start-holding")
    for k, task in enumerate(fam.tasks("test", 12)):
        res = solver.solve(task, np.random.default_rng([0, k, 1]))
        assert env.goal_reached(res.states[-1], task.goal), (k, res.reason)


def test_packing_side_effects_name_two_items_in_one_region() -> None:
    from envs2d.packing import WIDE

    env = make_env("packing")
    task = env.sample_task("test", np.random.default_rng(0))
    init = task.init
    box = init.objects_of_type("box")[0]
    left, _ = env.region_widths(init, box)
    side = "left" if left >= WIDE else "right"
    div = init.get(box, "x") + init.get(box, "divider_offset")
    loose = [o for o in init.objects_of_type("item") if not env.goal_reached(init, [("packed", o.name)])]
    a, b = loose[:2]
    step = -1.0 if side == "left" else 1.0
    # two item centres in the same region (the side effect reads where items are, not how they fit)
    crowded = init.with_features({a.name: {"x": div + step * 0.3, "y": init.get(box, "y")},
                                  b.name: {"x": div + step * 1.2, "y": init.get(box, "y")}})
    apart = init.with_features({a.name: {"x": div - 0.3, "y": init.get(box, "y")},
                                b.name: {"x": div + 0.3, "y": init.get(box, "y")}})
    assert env.side_effects(init, init) == [] and env.side_effects(init, apart) == []
    assert env.side_effects(init, crowded) == [f"two items in the {side} region of {box.name}"]
    assert env.side_effects(crowded, crowded) == []
