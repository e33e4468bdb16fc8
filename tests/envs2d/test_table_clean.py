"""Table Clean physics: the constraints the paper states hold in simulation, not just in the PDDL."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from env_scripts import holds, run

from envs2d import EnvTask, make_env
from envs2d.oracle import OracleSolver
from envs2d.table_clean import ORACLE_CLASSIFIERS, TableCleanEnv
from unipred_pddl.data import State

ENV = TableCleanEnv()
SOLVER = OracleSolver(ENV)
_run = partial(run, ENV)
_holds = partial(holds, ORACLE_CLASSIFIERS)


def _train(seed: int = 0) -> EnvTask:
    return ENV.sample_task("train", np.random.default_rng(seed))


def _holding_towel_box_far(seed: int = 0) -> State:
    t = _train(seed)
    y = t.init.get("box1", "y")
    s = _run(t.init, ("pull-box", ("robby", "box1"), (2 * (y - 1.0),)),
             ("pick-towel-from-box", ("robby", "towel1", "box1"), (0.0, 0.0)))
    assert _holds(s, "holding-towel", "robby", "towel1") and _holds(s, "near", "robby", "box1")
    s = _run(s, ("push-box", ("robby", "box1"), (2 * (7.2 - s.get("box1", "y")),)))
    assert not _holds(s, "near", "robby", "box1")
    return s


def test_wiping_with_toys_on_the_table_sweeps_them_off() -> None:
    for seed in range(3):
        s = _holding_towel_box_far(seed)
        assert _holds(s, "on-table", "toy1", "table1") and _holds(s, "on-table", "toy2", "table1")
        after = _run(s, ("wipe-table", ("robby", "towel1", "table1"), (0.6, 0.1)))
        swept = [t for t in ("toy1", "toy2") if not _holds(after, "on-table", t, "table1")]
        assert swept, "the towel pushed no toy off the table"
        for t in swept:  # on the floor: neither on the table nor in the box, and out of reach
            assert not _holds(after, "in-box", t, "box1")
            again = _run(after, ("pick-toy-from-table", ("robby", t, "table1"), (0.0, 0.0)))
            assert not _holds(again, "holding-toy", "robby", t)


def test_wiping_is_blocked_while_the_box_is_near() -> None:
    t = _train(1)
    y = t.init.get("box1", "y")
    s = _run(t.init, ("pick-toy-from-table", ("robby", "toy1", "table1"), (0, 0)),
             ("place-toy-in-box", ("robby", "toy1", "box1"), (-0.5, -0.5)),
             ("pick-toy-from-table", ("robby", "toy2", "table1"), (0, 0)),
             ("place-toy-in-box", ("robby", "toy2", "box1"), (0.5, 0.5)),
             ("pull-box", ("robby", "box1"), (2 * (y - 1.0),)),
             ("pick-towel-from-box", ("robby", "towel1", "box1"), (0.0, 0.0)))
    assert _holds(s, "near", "robby", "box1")
    blocked = _run(s, ("wipe-table", ("robby", "towel1", "table1"), (0.6, 0.1)))
    assert blocked.get("table1", "dirt") > 0.3
    pushed = _run(s, ("push-box", ("robby", "box1"), (2 * (7.2 - s.get("box1", "y")),)),
                  ("wipe-table", ("robby", "towel1", "table1"), (0.6, 0.1)))
    assert pushed.get("table1", "dirt") == 0.0 and not ENV.goal_reached(pushed, t.goal)  # towel in hand
    stored = _run(pushed, ("pull-box", ("robby", "box1"), (2 * (pushed.get("box1", "y") - 1.0),)),
                  ("place-towel-in-box", ("robby", "towel1", "box1"), (0.0, 0.0)))
    assert ENV.goal_reached(stored, t.goal)


def test_the_towel_needs_the_box_near() -> None:
    t = _train(2)
    assert not _holds(t.init, "near", "robby", "box1")
    rng = np.random.default_rng(0)
    space = ENV.controller("pick-towel-from-box").params
    for _ in range(30):
        s = _run(t.init, ("pick-towel-from-box", ("robby", "towel1", "box1"), tuple(space.sample(rng))))
        assert not _holds(s, "holding-towel", "robby", "towel1")
    s = _holding_towel_box_far(2)
    s2 = _run(s, ("place-towel-in-box", ("robby", "towel1", "box1"), (0.0, 0.0)))
    assert not _holds(s2, "towel-in-box", "towel1", "box1")


@pytest.mark.parametrize(("speed", "upright"), [(1.0, 1.0), (12.2, 1.0), (16.0, 0.0)])
def test_pushing_the_box_slides_it_with_friction(speed: float, upright: float) -> None:
    t = _train(3)
    y = t.init.get("box1", "y")
    near = _run(t.init, ("pull-box", ("robby", "box1"), (2 * (y - 1.0),)))
    s = _run(near, ("push-box", ("robby", "box1"), (speed,)))
    assert s.get("box1", "upright") == upright
    dy = s.get("box1", "y") - near.get("box1", "y")
    if upright:
        assert dy == pytest.approx(speed / 2, rel=0.05)  # damped slide covers speed / 2
        assert s.get("towel1", "y") - near.get("towel1", "y") == pytest.approx(dy, abs=1e-4)  # carried


def test_a_toy_dropped_on_the_wall_lands_outside() -> None:
    t = _train(4)
    s = _run(t.init, ("pick-toy-from-table", ("robby", "toy1", "table1"), (0.0, 0.0)))
    good = _run(s, ("place-toy-in-box", ("robby", "toy1", "box1"), (0.2, 0.0)))
    bad = _run(s, ("place-toy-in-box", ("robby", "toy1", "box1"), (0.95, 0.0)))
    assert _holds(good, "in-box", "toy1", "box1") and not _holds(bad, "in-box", "toy1", "box1")
    assert _holds(bad, "hand-empty", "robby")


def test_a_grasp_far_from_the_centre_misses() -> None:
    t = _train(5)
    ok = _run(t.init, ("pick-toy-from-table", ("robby", "toy2", "table1"), (0.05, 0.0)))
    miss = _run(t.init, ("pick-toy-from-table", ("robby", "toy2", "table1"), (0.45, 0.45)))
    assert _holds(ok, "holding-toy", "robby", "toy2") and not _holds(miss, "holding-toy", "robby", "toy2")


def test_test_scenarios_cover_held_objects_and_boxed_toys() -> None:
    seen = set()
    for k in range(30):
        task = ENV.sample_task("test", np.random.default_rng([7, k]))
        atoms = SOLVER.abstract(task.init)
        if any(a[0] == "holding-towel" for a in atoms):
            seen.add("towel")
        if any(a[0] == "holding-toy" for a in atoms):
            seen.add("toy")
        if any(a[0] == "in-box" for a in atoms):
            seen.add("boxed")
        if ("near", "robby", "box1") in atoms:
            seen.add("near")
    assert seen == {"towel", "toy", "boxed", "near"}


def test_image_mode_observations() -> None:
    env = make_env("table_clean_image")
    task = env.sample_task("train", np.random.default_rng(0))
    obs = env.observe(task.init)
    assert obs.image is None  # crops only, unless asked for
    full = make_env("table_clean_image", keep_image=True).observe(task.init).image
    assert full is not None and full.ndim == 3
    assert env.render(task.init).size[0] == 256
    assert set(obs.crops) == {o.name for o in obs.objects}
    assert all(c.shape == (32, 32, 3) for c in obs.crops.values())
    assert "held" not in env.feature_names["toy"] and "grip" not in env.feature_names["robot"]
    assert env.observe(task.init).equal(obs)  # deterministic given the simulator state
    other = env.observe(env.sample_task("train", np.random.default_rng(1)).init)
    assert not np.array_equal(other.crops["box1"], obs.crops["box1"])
    res = OracleSolver(env).solve(task, np.random.default_rng(0))
    assert res.solved
    traj = env.trajectory(task, res.actions)
    assert all(len(s.crops) == len(s.objects) for s in traj.states)
    # the held towel shows in the robot's crop: it changes when the robot grasps it
    i = next(k for k, a in enumerate(res.actions) if a.controller == "pick-towel-from-box")
    before, after = traj.states[i].crops["robby"], traj.states[i + 1].crops["robby"]
    assert not np.array_equal(before, after)
