"""Sort: an example *user* domain, added without editing the unipred-pddl package.

Side view under gravity. A robot picks cubes from the table and drops them over bins; pymunk
simulates the fall, so a drop too close to a wall bounces the cube onto the table (the drop offset
matters: learned samplers are needed). Goal: each cube in its bin.

What makes it a domain for the toolkit: an ``Env`` subclass with types (feature names),
controllers (typed signatures, parameter boxes), given goal/static predicates with classifiers,
task samplers per split, a deterministic ``step``, ``render``, and ``oracle()`` (oracle PDDL,
oracle classifiers, oracle samplers) for demonstrations. Its PDDL files live next to this module
(``pddl_dir``), not under the package's ``domains_pddl/``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pymunk
from PIL import Image, ImageDraw

from envs2d import Classifier, Env, EnvTask, Oracle, predicate
from unipred_pddl.data import Action, ControllerSpec, ParamSpace, State
from unipred_pddl.logic import Object, PredicateKind, Type

CUBE = 0.4
BIN_H = 0.8
DROP_H = 2.0
HERE = Path(__file__).resolve().parent


def _in_bin(state: State, objs: tuple[Object, ...]) -> bool:
    cube, bin_ = objs
    # between the walls (a cube balanced on a wall top is not in) and not above the rim
    inside = abs(state.get(cube, "x") - state.get(bin_, "x")) < state.get(bin_, "width") / 2 - CUBE / 2 + 0.02
    return state.get(cube, "held") < 0.5 and inside and state.get(cube, "y") < BIN_H + CUBE / 2 + 0.05


class SortEnv(Env):
    name = "sort"

    def __init__(self) -> None:
        self.types = (Type("robot", feature_names=("x", "y", "hand_empty")),
                      Type("cube", feature_names=("x", "y", "held")),
                      Type("bin", feature_names=("x", "width")))
        self.controllers = (ControllerSpec("pick", ("robot", "cube"), ParamSpace.of(dx=(-0.5, 0.5))),
                            ControllerSpec("drop", ("robot", "cube", "bin"), ParamSpace.of(x=(-1.0, 1.0))))
        self.given_predicates = (predicate("in-bin", "cube", "bin", kind=PredicateKind.GOAL),)

    @property
    def pddl_dir(self) -> Path:  # the user's own folder, not the package's domains_pddl/
        return HERE

    def classifiers(self) -> Mapping[str, Classifier]:
        return {"in-bin": _in_bin}

    def sample_task(self, split: str, rng: np.random.Generator) -> EnvTask:
        n_cubes = 2 if split == "train" else 3
        objects = (Object("robot", ("robot",)), *(Object(f"cube{i + 1}", ("cube",)) for i in range(n_cubes)),
                   Object("bin1", ("bin",)), Object("bin2", ("bin",)))
        feats = {"robot": [2.0, 2.5, 1.0], "bin1": [7.0, rng.uniform(0.8, 1.3)],
                 "bin2": [10.0, rng.uniform(0.8, 1.3)]}
        for i in range(n_cubes):
            feats[f"cube{i + 1}"] = [0.5 + 1.2 * i + rng.uniform(0.0, 0.4), CUBE / 2, 0.0]
        state = State(objects, {k: np.asarray(v) for k, v in feats.items()},
                      {t.name: t.feature_names for t in self.types})
        goal = tuple(("in-bin", f"cube{i + 1}", f"bin{int(rng.integers(2)) + 1}") for i in range(n_cubes))
        return EnvTask(self.name, split, objects, state, goal, name=f"sort-{split}-{n_cubes}cubes")

    def step(self, state: State, action: Action) -> State:
        self.check_action(state, action)
        robot = state.obj(action.objects[0])
        cube = state.obj(action.objects[1])
        if action.controller == "pick":
            on_table = state.get(cube, "y") < CUBE and not any(
                _in_bin(state, (cube, b)) for b in state.objects_of_type("bin"))
            if state.get(robot, "hand_empty") < 0.5 or not on_table or abs(action.params[0]) > 0.15:
                return state
            return state.with_features({robot.name: {"x": state.get(cube, "x"), "y": 2.5, "hand_empty": 0.0},
                                        cube.name: {"held": 1.0, "y": 2.5 - CUBE}})
        if state.get(cube, "held") < 0.5:
            return state
        x0 = state.get(action.objects[2], "x") + action.params[0]
        x, y = self._fall(state, cube.name, x0)
        return state.with_features({robot.name: {"x": x0, "y": 2.5, "hand_empty": 1.0},
                                    cube.name: {"x": x, "y": y, "held": 0.0}})

    def _fall(self, state: State, cube: str, x0: float) -> tuple[float, float]:
        """Drop ``cube`` from (x0, DROP_H) and let pymunk settle it (fixed 2 s, deterministic)."""
        space = pymunk.Space()
        space.gravity = (0.0, -9.81)
        statics: list[pymunk.Shape] = [pymunk.Segment(space.static_body, (-2.0, 0.0), (16.0, 0.0), 0.02)]
        for b in state.objects_of_type("bin"):
            bx, w = state.get(b, "x"), state.get(b, "width")
            statics += [pymunk.Segment(space.static_body, (bx - w / 2, 0.0), (bx - w / 2, BIN_H), 0.05),
                        pymunk.Segment(space.static_body, (bx + w / 2, 0.0), (bx + w / 2, BIN_H), 0.05)]
        for c in state.objects_of_type("cube"):
            if c.name != cube and state.get(c, "held") < 0.5:
                box = pymunk.Poly.create_box(space.static_body, (CUBE, CUBE))
                box.unsafe_set_vertices(box.get_vertices(), pymunk.Transform.translation(
                    state.get(c, "x"), state.get(c, "y")))
                statics.append(box)
        for s in statics:
            s.friction = 0.8
        body = pymunk.Body(1.0, float("inf"))
        body.position = (x0, DROP_H)
        shape = pymunk.Poly.create_box(body, (CUBE, CUBE))
        shape.friction = 0.8
        space.add(*statics, body, shape)
        for _ in range(240):
            space.step(1 / 120)
        return float(body.position.x), float(body.position.y)

    def render(self, state: State) -> Image.Image:
        s, h = 40, 3.2
        img = Image.new("RGB", (int(13 * s), int(h * s)), (240, 240, 235))
        d = ImageDraw.Draw(img)
        d.line([0, h * s, 13 * s, h * s], fill=(60, 60, 60), width=3)
        for b in state.objects_of_type("bin"):
            bx, w = state.get(b, "x"), state.get(b, "width")
            for wx in (bx - w / 2, bx + w / 2):
                d.line([wx * s, (h - BIN_H) * s, wx * s, h * s], fill=(90, 60, 30), width=4)
        for c in state.objects_of_type("cube"):
            x, y = state.get(c, "x"), state.get(c, "y")
            d.rectangle([(x - CUBE / 2) * s, (h - y - CUBE / 2) * s, (x + CUBE / 2) * s, (h - y + CUBE / 2) * s],
                        fill=(60, 120, 200), outline=(0, 0, 0))
        return img

    def oracle(self) -> Oracle:
        def on_table(state: State, objs: tuple[Object, ...]) -> bool:
            return state.get(objs[0], "held") < 0.5 and not any(
                _in_bin(state, (objs[0], b)) for b in state.objects_of_type("bin"))

        classifiers: dict[str, Classifier] = {
            "in-bin": _in_bin, "on-table": on_table,
            "hand-empty": lambda s, o: s.get(o[0], "hand_empty") > 0.5,
            "holding": lambda s, o: s.get(o[1], "held") > 0.5}
        samplers = {"pick": lambda s, o, rng: rng.uniform(-0.1, 0.1, size=1),
                    "drop": lambda s, o, rng: rng.uniform(-0.1, 0.1, size=1) * s.get(o[2], "width")}
        return Oracle(self.oracle_pddl_path, classifiers, samplers)
