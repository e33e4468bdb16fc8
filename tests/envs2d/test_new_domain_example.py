"""examples/new_domain: a user domain added without editing the package works end to end."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from envs2d import Env, make_env, register_env
from envs2d.oracle import OracleSolver
from unipred_pddl.data import Action, load_dataset
from unipred_pddl.logic import TRUE
from unipred_pddl.pddl_io import read_domain

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "new_domain"


@pytest.fixture(scope="module")
def sort_env() -> Iterator[Env]:
    sys.path.insert(0, str(EXAMPLE))
    try:
        register_env("sort-example", "sort_env:SortEnv")
        yield make_env("sort-example")
    finally:
        sys.path.remove(str(EXAMPLE))


def test_run_script_generates_demos(tmp_path: Path) -> None:
    out = tmp_path / "demos"
    proc = subprocess.run([sys.executable, str(EXAMPLE / "run.py"), "--n", "3", "--out", str(out),
                           "--png", str(tmp_path / "last.png")],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    ds = load_dataset(out)
    assert ds.domain == "sort" and len(ds) == 3
    assert {a.controller for tr in ds for a in tr.actions} == {"pick", "drop"}
    assert (tmp_path / "last.png").stat().st_size > 0


def test_pddl_lives_with_the_user_module(sort_env: Env) -> None:
    assert sort_env.partial_pddl_path == EXAMPLE / "partial.pddl"
    partial = read_domain(sort_env.partial_pddl_path)
    assert [p.name for p in partial.predicates] == ["in-bin"]
    assert all(op.precondition == TRUE and op.effects == () for op in partial.operators)
    assert [o.name for o in partial.operators] == [c.name for c in sort_env.controllers]


def test_oracle_solves_and_physics_decides_drops(sort_env: Env) -> None:
    solver = OracleSolver(sort_env)
    for split in ("train", "test"):
        for k in range(3):
            rng = np.random.default_rng([5, k])
            task = sort_env.sample_task(split, rng)
            res = solver.solve(task, rng)
            assert res.solved and sort_env.goal_reached(res.states[-1], task.goal)
    # a drop far off the bin's centre hits its wall and the cube ends on the table
    task = sort_env.sample_task("train", np.random.default_rng(0))
    s = sort_env.step(task.init, Action.make("pick", ("robot", "cube1"), (0.0,)))
    w = s.get("bin1", "width")
    good = sort_env.step(s, Action.make("drop", ("robot", "cube1", "bin1"), (0.0,)))
    bad = sort_env.step(s, Action.make("drop", ("robot", "cube1", "bin1"), (w / 2,)))
    in_bin = sort_env.classifiers()["in-bin"]
    assert in_bin(good, (good.obj("cube1"), good.obj("bin1")))
    assert not in_bin(bad, (bad.obj("cube1"), bad.obj("bin1")))
    assert sort_env.step(s, Action.make("drop", ("robot", "cube1", "bin1"), (0.0,))).equal(good)
