"""A tiny synthetic "holding" world for learning tests, built with unipred_pddl.data types only.

One robot on a line (features x, grip) and balls (x, held). Controllers: ``pick(r, b)`` grasps a
ball (needs an empty hand), ``place(r, b)`` puts the held ball down, ``move(r)`` moves the robot
(a held ball moves with it). The hidden truths are holding(r, b) [pick+, place-] and
hand-empty(r) [pick-, place+]; ``truth_*`` give them for evaluation only.
"""

from __future__ import annotations

import numpy as np

from unipred_pddl.data import Action, ControllerSpec, Dataset, ParamSpace, State, Trajectory
from unipred_pddl.logic import Object, Type

ROBOT = Type("robot", ("object",), ("x", "grip"))
BALL = Type("ball", ("object",), ("x", "held"))
TYPES = (ROBOT, BALL)
FN = {t.name: t.feature_names for t in TYPES}
CONTROLLERS = (
    ControllerSpec("pick", ("robot", "ball")),
    ControllerSpec("place", ("robot", "ball"), ParamSpace.of(x=(0.0, 1.0))),
    ControllerSpec("move", ("robot",), ParamSpace.of(x=(0.0, 1.0))),
)


def _state(objs: tuple[Object, ...], vals: dict[str, list[float]]) -> State:
    return State(objs, {k: np.asarray(v, np.float32) for k, v in vals.items()}, FN)


def make_trajectory(rng: np.random.Generator, n_balls: int, steps: int) -> Trajectory:
    robot = Object("r", ("robot",))
    balls = tuple(Object(f"b{i}", ("ball",)) for i in range(n_balls))
    objs = (robot, *balls)
    vals = {"r": [float(rng.uniform()), 0.0], **{b.name: [float(rng.uniform()), 0.0] for b in balls}}
    states = [_state(objs, vals)]
    actions = []
    for _ in range(steps):
        held = [b for b in balls if vals[b.name][1] > 0.5]
        choice = rng.integers(3)
        if choice == 0 and not held:
            b = balls[int(rng.integers(n_balls))]
            a = Action("pick", ("r", b.name))
            vals[b.name] = [vals["r"][0], 1.0]
            vals["r"] = [vals["r"][0], 1.0]
        elif choice == 1 and held:
            x = float(rng.uniform())
            a = Action("place", ("r", held[0].name), (x,))
            vals[held[0].name] = [x, 0.0]
            vals["r"] = [vals["r"][0], 0.0]
        else:
            x = float(rng.uniform())
            a = Action("move", ("r",), (x,))
            vals["r"] = [x, vals["r"][1]]
            for b in held:
                vals[b.name] = [x, 1.0]
        actions.append(a)
        states.append(_state(objs, {k: list(v) for k, v in vals.items()}))
    return Trajectory(objs, tuple(states), tuple(actions), ())


def make_dataset(n_traj: int = 8, n_balls: int = 3, steps: int = 10, seed: int = 0) -> Dataset:
    rng = np.random.default_rng(seed)
    trajs = [make_trajectory(rng, n_balls, steps) for _ in range(n_traj)]
    return Dataset("toy", TYPES, trajs, CONTROLLERS)


def truth_holding(state: State, objs: tuple[Object, ...]) -> bool:
    return state.get(objs[1], "held") > 0.5


def truth_hand_empty(state: State, objs: tuple[Object, ...]) -> bool:
    return state.get(objs[0], "grip") < 0.5


def with_points_and_crops(ds: Dataset, crop: int = 8, points: int = 12) -> Dataset:
    """The same dataset where every ball also has a point set (a ring lifted when held) and an RGB
    crop (red when held, blue otherwise, with noise)."""
    rng = np.random.default_rng(0)
    ring = np.stack([np.cos(np.linspace(0, 2 * np.pi, points, endpoint=False)),
                     np.sin(np.linspace(0, 2 * np.pi, points, endpoint=False))], axis=1) * 0.1
    trajs = []
    for tr in ds.trajectories:
        states = []
        for s in tr.states:
            pts, crops = {}, {}
            for o in s.objects:
                if o.type != "ball":
                    continue
                x, held = s.features[o.name]
                pts[o.name] = ring + np.array([x, held])
                img = rng.integers(0, 40, size=(crop, crop, 3))
                img[..., 0 if held > 0.5 else 2] += 200
                crops[o.name] = img.astype(np.uint8)
            states.append(State(s.objects, dict(s.features), s.feature_names, pts, crops))
        trajs.append(Trajectory(tr.objects, tuple(states), tr.actions, tr.goal))
    return Dataset(ds.domain, ds.types, trajs, ds.controllers)
