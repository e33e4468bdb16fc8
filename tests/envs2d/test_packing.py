"""Packing: fit checks in pymunk, region widths only in the image, splits, its PDDL, its pictures
(the contract every env meets is tested in test_envs.py)."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from env_scripts import seeded_task

from envs2d.base import EnvTask
from envs2d.oracle import OracleSolver, collect_demos
from envs2d.packing import CROP, NARROW, PX_PER_UNIT, WIDE, PackingEnv
from unipred_pddl.data import Action, State
from unipred_pddl.logic import PredicateKind
from unipred_pddl.pddl_io import read_domain

ENV = PackingEnv()
_task = partial(seeded_task, ENV)


def test_splits_differ_as_described() -> None:
    train = [_task("train", k)[0] for k in range(30)]
    test = [_task("test", k)[0] for k in range(30)]

    def sizes(tasks: list[EnvTask]) -> set[tuple[int, int]]:
        return {(len(t.init.objects_of_type("box")), len(t.init.objects_of_type("item"))) for t in tasks}

    assert sizes(train) <= {(2, 2), (2, 3)}
    assert sizes(test) <= {(3, 4), (3, 5), (3, 6)} and len(sizes(test)) >= 2
    packed = ENV.classifiers()["packed"]
    n_prepacked = [sum(packed(t.init, (i,)) for i in t.init.objects_of_type("item")) for t in test]
    assert all(not any(packed(t.init, (i,)) for i in t.init.objects_of_type("item")) for t in train)
    assert 0 in n_prepacked and 1 in n_prepacked
    # test plans are longer
    solver = OracleSolver(ENV)
    lens = {s: np.mean([len(solver.solve(*_task(s, k)).actions) for k in range(4)]) for s in ("train", "test")}
    assert lens["test"] > lens["train"] + 2


def test_region_capacity_is_in_the_image_not_the_features() -> None:
    assert "width" not in " ".join(n for t in ENV.types for n in t.feature_names)
    for k in range(10):
        task, _ = _task("test", k)
        obs = ENV.observe(task.init)
        assert obs.hidden == {} and obs.image is None
        for o in obs.objects:
            if o.type != "robot":
                assert obs.crops[o.name].shape == (CROP, CROP, 3)
        for b in obs.objects_of_type("box"):
            # the light interior pixels along the box's middle row measure both region widths
            row = obs.crops[b.name][CROP // 2].astype(int)
            light = (row.sum(axis=1) > 3 * 225).astype(int)
            runs = np.diff(np.flatnonzero(np.diff(np.r_[0, light, 0])))[::2] / PX_PER_UNIT
            left, right = ENV.region_widths(task.init, b)
            if not ENV._items_in(task.init, b):
                assert len(runs) == 2
                assert abs(runs[0] - left) <= 0.15 and abs(runs[1] - right) <= 0.15
            for w in (left, right):
                assert w >= WIDE or w < NARROW


def _holding(split: str = "train", k: int = 0) -> tuple[State, str]:
    task, _ = _task(split, k)
    s = task.init
    item = next(i.name for i in s.objects_of_type("item") if ENV.oracle().classifiers["on-table"](s, (i,)))
    s2 = ENV.step(s, Action.make("pick", ("robot", item), (0.0, 0.0)))
    assert s2.get(item, "held") == 1.0
    return s2, item


def test_fit_checks() -> None:
    ocls = ENV.oracle().classifiers
    for k in range(20):
        s, item = _holding("train", k)
        for b in s.objects_of_type("box"):
            for side in ("left", "right"):
                wide = ocls[f"{side}-wide"](s, (b,))
                w, _ = s.hidden["size"][item]
                # right against the divider in a narrow region never fits; centred in a wide one does
                left_room, right_room = ENV.region_widths(s, b)
                room = left_room if side == "left" else right_room
                dx = 0.05 + room / 2 if wide else 0.05 + w / 2 + 0.01
                s2 = ENV.step(s, Action.make(f"place-{side}", ("robot", item, b.name), (dx, 0.0)))
                assert (s2.get(item, "held") == 0.0) == wide, (k, b.name, side, room, w)
                if wide:
                    assert ocls[f"in-{side}"](s2, (s2.obj(item), b)) and ENV.classifiers()["packed"](
                        s2, (s2.obj(item),))
                    # the occupied region takes no second item
                    other = next((i.name for i in s2.objects_of_type("item")
                                  if ocls["on-table"](s2, (i,))), None)
                    if other is not None:
                        s3 = ENV.step(s2, Action.make("pick", ("robot", other), (0.0, 0.0)))
                        s4 = ENV.step(s3, Action.make(f"place-{side}", ("robot", other, b.name), (dx, 0.0)))
                        assert s4.get(other, "held") == 1.0
                        # and the divider cannot move through the packed item
                        widen = "widen-right" if side == "left" else "widen-left"
                        s5 = ENV.step(s2, Action.make(widen, ("robot", b.name),
                                                      (s2.get(item, "x") - s2.get(b, "x"),)))
                        assert s5.equal(s2)
    # a grasp outside the item fails
    task, _ = _task("train", 0)
    item = task.init.objects_of_type("item")[0].name
    assert ENV.step(task.init, Action.make("pick", ("robot", item), (0.79, 0.0))).equal(task.init)


def test_widening_the_narrow_region_makes_both_regions_wide() -> None:
    ocls = ENV.oracle().classifiers
    rng = np.random.default_rng(0)
    widened = 0
    for k in range(10):
        task, _ = _task("train", k)
        s = task.init
        for b in s.objects_of_type("box"):
            left_wide, right_wide = ocls["left-wide"](s, (b,)), ocls["right-wide"](s, (b,))
            assert left_wide or right_wide  # at most one region is narrow
            if left_wide and right_wide:
                continue
            side = "left" if not left_wide else "right"
            p = ENV.oracle().samplers[f"widen-{side}"](s, (s.obj("robot"), b), rng)
            s2 = ENV.step(s, Action.make(f"widen-{side}", ("robot", b.name), p))
            assert ocls["left-wide"](s2, (b,)) and ocls["right-wide"](s2, (b,))
            widened += 1
            # pushing the divider the other way, or out of the box, fails
            other = "right" if side == "left" else "left"
            assert ENV.step(s, Action.make(f"widen-{other}", ("robot", b.name), p)).equal(s)
            assert ENV.step(s, Action.make(f"widen-{side}", ("robot", b.name), (2.8 if side == "left" else -2.8,))
                            ).equal(s)
    assert widened > 0


def test_given_and_derived_predicates() -> None:
    assert {p.name: p.kind for p in ENV.partial_domain().predicates} == {"packed": PredicateKind.GOAL}
    oracle = read_domain(ENV.oracle_pddl_path)
    assert {p.name for p in oracle.predicates if p.kind is PredicateKind.DERIVED} == {"left-empty", "right-empty"}


def test_demonstrations_carry_crops_and_use_every_controller() -> None:
    ds, stats = collect_demos(ENV, "train", 30, 0)  # widen-right is the rarest (3 of 30)
    assert stats["failed"] == 0 and len(ds) == 30
    used = {a.controller for tr in ds for a in tr.actions}
    assert used == {c.name for c in ENV.controllers}
    s = ds.trajectories[0].states[0]
    assert s.hidden == {} and set(s.crops) == {o.name for o in s.objects if o.type != "robot"}


def test_render() -> None:
    task, _ = _task("test", 2)
    img = ENV.render(task.init)
    assert img.size == (240, 100)
    assert len({tuple(p) for p in np.asarray(img).reshape(-1, 3)}) > 5
    assert ENV.render(task.init, scale=30).size == (720, 300)
    with pytest.raises(ValueError, match="simulator state"):
        ENV.render(ENV.observe(task.init))


def test_the_demonstrator_breaks_its_planners_ties_at_random() -> None:
    """With the planner's fixed order the demonstrations fill left regions first and widen a narrow
    left region whenever they can; with random tie-breaking (the env's default) both sides are
    demonstrated alike."""
    from collections import Counter

    from envs2d.oracle import OracleConfig

    def counts(random_ties: bool | None) -> Counter[str]:
        ds, stats = collect_demos(ENV, "train", 50, 0, OracleConfig(random_ties=random_ties))
        assert stats["failed"] == 0
        return Counter(a.controller for tr in ds for a in tr.actions)

    fixed, default = counts(False), counts(None)
    assert fixed["widen-right"] * 3 < fixed["widen-left"]
    widened = default["widen-left"] + default["widen-right"]
    assert min(default["widen-left"], default["widen-right"]) >= widened / 3
    assert min(default["place-left"], default["place-right"]) >= 0.4 * (default["place-left"] + default["place-right"])


def test_observed_crops_leave_the_robot_out() -> None:
    """Moving only the robot changes no crop (the robot's own body is filtered out of them)."""
    task, _ = _task("test", 0)
    s = task.init
    moved = s.with_features({"robot": {"x": s.get(s.obj("robot"), "x") + 3.0, "y": 7.3}})
    a, b = ENV.observe(s), ENV.observe(moved)
    assert all(np.array_equal(a.crops[n], b.crops[n]) for n in a.crops)
    assert not np.array_equal(np.asarray(ENV.render(s)), np.asarray(ENV.render(moved)))  # figures show it
