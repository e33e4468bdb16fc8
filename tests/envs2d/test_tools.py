"""Tools: point-set compatibility, grasps, placements and fastening in physics, splits, its PDDL.

Oracle solving, determinism, the generic partial-PDDL checks and the dataset round trip are the
contract suite's (test_envs.py)."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from env_scripts import seeded_task

from envs2d.oracle import collect_demos
from envs2d.tools import ITEMS, TIP_WIDTHS, TOOLS, ToolsEnv, head_width, tip_width
from unipred_pddl.data import Action, State
from unipred_pddl.logic import PredicateKind
from unipred_pddl.pddl_io import read_domain

ENV = ToolsEnv()
_task = partial(seeded_task, ENV)


@pytest.mark.parametrize("split", ["train", "test"])
def test_plans_pick_place_and_fasten(split: str) -> None:
    ds, stats = collect_demos(ENV, split, 5, 3)  # the tasks and oracle seeds of _task(split, k)
    assert stats["failed"] == 0
    for tr in ds:
        assert {a.controller.split("-")[0] for a in tr.actions} >= {"pick", "place", "fasten"}


def test_splits_differ_as_described() -> None:
    def counts(split: str) -> set[tuple[int, int]]:
        out = set()
        for k in range(30):
            task, _ = _task(split, k)
            n_items = sum(o.type in ITEMS for o in task.objects)
            n_boards = sum(o.type == "contraption" for o in task.objects)
            assert len(task.goal) == n_items
            out.add((n_items, n_boards))
        return out

    assert counts("train") == {(2, 2)}
    assert counts("test") == {(2, 3), (3, 3)}


def test_every_object_has_an_outline_that_moves_with_it() -> None:
    task, _ = _task("train", 0)
    s = task.init
    for o in s.objects:
        assert s.points[o.name].shape == (48, 2)
    sd = s.objects_of_type("screwdriver")[0]
    s2 = ENV.step(s, Action.make("pick-screwdriver", ("robot", sd.name), (0.0, 0.5)))
    assert s2.get(sd, "held") == 1.0
    moved = s2.points[sd.name] - s.points[sd.name]
    np.testing.assert_allclose(moved, np.broadcast_to(moved[0], moved.shape), atol=1e-5)
    # learning's view keeps every outline (the simulator's rectangles stay behind)
    assert set(ENV.observe(s).points) == {o.name for o in s.objects}


def test_fits_reads_only_point_sets() -> None:
    fits = ENV.classifiers()["fits"]
    seen = set()
    for k in range(20):
        task, _ = _task("test", k)
        obs = ENV.observe(task.init)
        rects = task.init.hidden["rects"]
        for sd in obs.objects_of_type("screwdriver"):
            assert min(abs(tip_width(obs.points[sd.name]) - w) for w in TIP_WIDTHS) < 1e-3
            for sc in obs.objects_of_type("screw"):
                truth = abs(rects[sd.name][1].width - rects[sc.name][0].width) < 1e-9
                assert fits(obs, (sd, sc)) == truth
                assert abs(head_width(obs.points[sc.name]) - rects[sc.name][0].width) < 1e-3
                seen.add(truth)
        # every screw fits one of the two screwdrivers
        for sc in obs.objects_of_type("screw"):
            assert any(fits(obs, (sd, sc)) for sd in obs.objects_of_type("screwdriver"))
    assert seen == {True, False}


def _holding_first_item(kind: str) -> tuple[State, str, str]:
    for k in range(40):
        task, _ = _task("train", k)
        items = [o.name for o in task.objects if o.type == kind]
        if items:
            s = ENV.step(task.init, Action.make(f"pick-{kind}", ("robot", items[0]), (0.0, 0.0)))
            assert s.get(items[0], "held") == 1.0
            return s, items[0], task.goal[[g[1] for g in task.goal].index(items[0])][2]
    raise AssertionError(f"no {kind} in 40 train tasks")


def test_bad_parameters_fail() -> None:
    task, _ = _task("train", 0)
    s = task.init
    hammer = s.objects_of_type("hammer")[0].name
    # grasping the hammer by its head (not the handle) fails; by the handle works
    assert ENV.step(s, Action.make("pick-hammer", ("robot", hammer), (0.4, 0.7))).equal(s)
    assert not ENV.step(s, Action.make("pick-hammer", ("robot", hammer), (0.0, -0.2))).equal(s)
    # placing off the board fails, on it works; fastening needs the tip close to the item
    s, bolt, board = _holding_first_item("bolt")
    assert ENV.step(s, Action.make("place-bolt", ("robot", bolt, board), (1.9, 0.0))).equal(s)
    s = ENV.step(s, Action.make("place-bolt", ("robot", bolt, board), (0.0, 0.0)))
    assert ENV.oracle().classifiers["bolt-placed"](s, (s.obj(bolt), s.obj(board)))
    wrench = s.objects_of_type("wrench")[0].name
    s = ENV.step(s, Action.make("pick-wrench", ("robot", wrench), (0.0, -0.3)))
    assert ENV.step(s, Action.make("fasten-bolt", ("robot", wrench, bolt, board), (0.3, 0.0))).equal(s)
    s = ENV.step(s, Action.make("fasten-bolt", ("robot", wrench, bolt, board), (0.05, 0.0)))
    assert ENV.classifiers()["bolt-fastened"](s, (s.obj(bolt), s.obj(board)))
    # a tool is put down only on free table space; a seated item cannot be picked again
    bx, by = s.get(board, "x"), s.get(board, "y")
    assert ENV.step(s, Action.make("put-down-wrench", ("robot", wrench), (bx, by))).equal(s)
    spot = ENV.oracle().samplers["put-down-wrench"](s, (s.obj("robot"), s.obj(wrench)), np.random.default_rng(0))
    s = ENV.step(s, Action.make("put-down-wrench", ("robot", wrench), spot))
    assert s.get("robot", "hand_empty") == 1.0
    assert ENV.step(s, Action.make("pick-bolt", ("robot", bolt), (0.0, 0.2))).equal(s)


def test_wrong_screwdriver_does_not_fasten() -> None:
    s, screw, board = _holding_first_item("screw")
    s = ENV.step(s, Action.make("place-screw", ("robot", screw, board), (0.0, 0.0)))
    fits = ENV.classifiers()["fits"]
    for sd in s.objects_of_type("screwdriver"):
        t = ENV.step(s, Action.make("pick-screwdriver", ("robot", sd.name), (0.0, 0.5)))
        t2 = ENV.step(t, Action.make("fasten-screw", ("robot", sd.name, screw, board), (0.0, 0.0)))
        assert (t2.get(screw, "fastened") == 1.0) == fits(s, (sd, s.obj(screw)))


def test_given_and_derived_predicates_and_typed_controllers() -> None:
    kinds = {p.name: p.kind for p in ENV.partial_domain().predicates}
    assert kinds == {"fits": PredicateKind.STATIC, **{f"{i}-fastened": PredicateKind.GOAL for i in ITEMS}}
    oracle = read_domain(ENV.oracle_pddl_path)
    assert {p.name for p in oracle.predicates if p.kind is PredicateKind.DERIVED} == {
        f"{i}-loose" for i in ITEMS}
    assert {p.name for p in ENV.given_predicates if p.kind is PredicateKind.STATIC} == {"fits"}
    assert len(ENV.controllers) == 15 and {c.arg_types[1] for c in ENV.controllers} == {*ITEMS, *TOOLS}


def test_render() -> None:
    task, _ = _task("test", 2)
    img = ENV.render(task.init)
    assert img.size == (600, 360)
    assert len({tuple(p) for p in np.asarray(img).reshape(-1, 3)}) > 4
    assert ENV.render(ENV.observe(task.init)).size == (600, 360)
