"""Blocks physics: unsupported blocks fall, grasps need the right offset, towers of pairs as goals."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from env_scripts import holds, run

from envs2d.blocks import ORACLE_CLASSIFIERS, BlocksEnv
from unipred_pddl.data import State

ENV = BlocksEnv()
_run = partial(run, ENV)
_holds = partial(holds, ORACLE_CLASSIFIERS)


def _two_on_table() -> tuple[State, str, str]:
    """A task state with two clear blocks standing on the table."""
    for k in range(50):
        task = ENV.sample_task("train", np.random.default_rng([9, k]))
        s = task.init
        free = [b.name for b in s.objects_of_type("block") if _holds(s, "ontable", b.name)
                and not any(_holds(s, "on", o.name, b.name) for o in s.objects_of_type("block"))]
        if len(free) >= 2:
            return s, free[0], free[1]
    raise AssertionError("no task with two clear table blocks")


def test_stacking_off_centre_falls_and_centred_stays() -> None:
    s, a, b = _two_on_table()
    held = _run(s, ("pick-from-table", ("robby", a), (0.0,)))
    assert _holds(held, "holding", "robby", a)
    ok = _run(held, ("stack", ("robby", a, b), (0.3,)))
    assert _holds(ok, "on", a, b) and ok.get(a, "y") == pytest.approx(s.get(b, "y") + 1.0, abs=1e-5)
    fell = _run(held, ("stack", ("robby", a, b), (0.8,)))
    assert not _holds(fell, "on", a, b) and not _holds(fell, "holding", "robby", a)
    assert fell.get(a, "y") < s.get(b, "y") + 1.0 - 0.1  # it came down beside the tower
    assert _holds(fell, "hand-empty", "robby")


def test_putting_down_on_a_block_is_not_on_the_table() -> None:
    s, a, b = _two_on_table()
    held = _run(s, ("pick-from-table", ("robby", a), (0.0,)))
    onto = _run(held, ("put-on-table", ("robby", a), (s.get(b, "x") + 0.1,)))
    assert not _holds(onto, "ontable", a) and _holds(onto, "on", a, b)
    off = _run(held, ("put-on-table", ("robby", a), (s.get(b, "x") + 0.7,)))
    assert not _holds(off, "on", a, b) and off.get(a, "y") < s.get(b, "y") + 0.9  # tipped over the edge


def test_grasp_offset_and_clear_blocks() -> None:
    s, a, b = _two_on_table()
    miss = _run(s, ("pick-from-table", ("robby", a), (0.45,)))
    assert not _holds(miss, "holding", "robby", a) and _holds(miss, "hand-empty", "robby")
    stacked = _run(s, ("pick-from-table", ("robby", a), (0.0,)), ("stack", ("robby", a, b), (0.0,)))
    # b is under a: neither picking b from the table nor unstacking it works
    blocked = _run(stacked, ("pick-from-table", ("robby", b), (0.0,)))
    assert not _holds(blocked, "holding", "robby", b)
    un = _run(stacked, ("unstack", ("robby", a, b), (0.1,)))
    assert _holds(un, "holding", "robby", a) and not _holds(un, "on", a, b)


def test_block_fallen_off_the_table_is_out_of_reach() -> None:
    s, a, _ = _two_on_table()
    held = _run(s, ("pick-from-table", ("robby", a), (0.0,)))
    edge = _run(held, ("put-on-table", ("robby", a), (16.6,)))  # centre past the table's end
    assert edge.get(a, "y") < 0 and not _holds(edge, "ontable", a)


@pytest.mark.parametrize(("split", "sizes", "pairs"), [("train", {4, 5}, {2}), ("test", {6, 7}, {3})])
def test_splits_and_pair_goals(split: str, sizes: set[int], pairs: set[int]) -> None:
    got_sizes, got_pairs = set(), set()
    for k in range(30):
        t = ENV.sample_task(split, np.random.default_rng([1, k]))
        n = len(t.init.objects_of_type("block"))
        got_sizes.add(n)
        got_pairs.add(len(t.goal))
        assert all(g[0] == "on" for g in t.goal)
        used = [b for g in t.goal for b in g[1:]]
        assert len(used) == len(set(used))  # disjoint pairs: two-level towers
    assert got_sizes == sizes and got_pairs == pairs
