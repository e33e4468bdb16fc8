"""Blocks: a gripper builds two-level towers (pairs) from unit blocks, seen from the side under gravity.

World: x in [0, 16] along the table (the table top is y = 0), y up. Blocks are unit squares with
pose (x, y, theta). Physics (pymunk) where it matters: a block released where its centre of mass
is not over a support tips over and falls (onto the table or other blocks, possibly ending tilted,
where no grasp can take it again); a block released over free table space or squarely on a clear
block rests there.

Controllers: ``pick-from-table(r, b; dx)`` and ``unstack(r, b, under; dx)`` grasp at offset ``dx``
from the block's centre (too far off and the fingers slip); ``stack(r, b, target; dx)`` releases
``b`` on ``target`` at horizontal offset ``dx``; ``put-on-table(r, b; x)`` releases it at
position ``x`` (on top of whatever is there; past the table's ends it drops to the floor).
"""

from __future__ import annotations

import colorsys
from collections.abc import Mapping
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from unipred_pddl.data import Action, ControllerSpec, ParamSpace, State
from unipred_pddl.logic import Object, PredicateKind, Type

from .base import Classifier, ControllerHandler, EnvTask, InPlaceEnv, Oracle, Sampler, feature_flag, predicate
from .geometry import Rect
from .world import FeatureDicts, World, object_features, state_from_dicts

if TYPE_CHECKING:
    from PIL import Image

    from .families import TaskFamily
    from .render import Canvas, SceneFigure

TABLE_X = (0.0, 16.0)
SIZE = 1.0
GRASP_TOL = 0.25
HOME = (8.0, 6.0)
TOL_Y, TOL_T = 0.06, 0.05
FLOOR_Y = -3.0

ROBOT = Type("robot", ("object",), ("x", "y", "grip"))
BLOCK = Type("block", ("object",), ("x", "y", "theta", "held", "size", "hue"))
ON = predicate("on", "block", "block", kind=PredicateKind.GOAL)

CONTROLLERS = (
    ControllerSpec("pick-from-table", ("robot", "block"), ParamSpace.of(dx=(-0.6, 0.6)), ("?r", "?b")),
    ControllerSpec("unstack", ("robot", "block", "block"), ParamSpace.of(dx=(-0.6, 0.6)), ("?r", "?b", "?c")),
    ControllerSpec("stack", ("robot", "block", "block"), ParamSpace.of(dx=(-1.2, 1.2)), ("?r", "?b", "?c")),
    ControllerSpec("put-on-table", ("robot", "block"), ParamSpace.of(x=(TABLE_X[0] - 1.0, TABLE_X[1] + 1.0)),
                   ("?r", "?b")),
)

def _upright(b: Mapping[str, float]) -> bool:
    t = (b["theta"] + np.pi / 4) % (np.pi / 2) - np.pi / 4  # a square looks the same every 90 degrees
    return abs(t) < TOL_T


def _on(a: Mapping[str, float], b: Mapping[str, float]) -> bool:
    return (a["held"] < 0.5 and b["held"] < 0.5 and _upright(a) and _upright(b)
            and abs(a["y"] - b["y"] - SIZE) < TOL_Y and abs(a["x"] - b["x"]) < SIZE / 2)


def _on_table(a: Mapping[str, float]) -> bool:
    return a["held"] < 0.5 and _upright(a) and abs(a["y"] - SIZE / 2) < TOL_Y


def _clear(w: FeatureDicts, b: str, blocks: list[str]) -> bool:
    return all(not _on(w[o], w[b]) for o in blocks if o != b)


def _support_top(w: FeatureDicts, blocks: list[str], x: float, skip: str) -> tuple[float, str | None]:
    """Height of the highest resting surface under a unit footprint centred at ``x``."""
    top, who = 0.0, None
    for o in blocks:
        v = w[o]
        if o == skip or v["held"] > 0.5:
            continue
        if abs(v["x"] - x) < SIZE - 1e-6:
            h = v["y"] + SIZE / 2
            if h > top + 1e-6:
                top, who = h, o
    return top, who


def _release(w: FeatureDicts, blocks: list[str], b: str, x: float) -> None:
    """Let go of ``b`` just above whatever lies under ``x``: it rests, or tips and falls (pymunk)."""
    top, who = _support_top(w, blocks, x, b)
    blk = w[b]
    blk["held"] = 0.0
    supported = (TABLE_X[0] <= x <= TABLE_X[1]) if who is None else abs(x - w[who]["x"]) < SIZE / 2
    if supported:
        blk["x"], blk["y"], blk["theta"] = x, top + SIZE / 2, 0.0
        return
    _fall(w, blocks, b, x, top + SIZE / 2 + 0.01)


def _fall(w: FeatureDicts, blocks: list[str], b: str, x: float, y: float) -> None:
    import pymunk

    space = pymunk.Space()
    space.gravity = (0.0, -9.8)
    space.collision_slop = 0.001
    # the table top; past its ends a block drops to the floor below, out of reach
    for a, c in (((TABLE_X[0], 0.0), (TABLE_X[1], 0.0)), ((-30.0, FLOOR_Y), (42.0, FLOOR_Y))):
        seg = pymunk.Segment(space.static_body, a, c, 0.0)
        seg.friction = 0.8
        space.add(seg)
    for o in blocks:
        v = w[o]
        if o == b or v["held"] > 0.5:
            continue
        body = pymunk.Body(body_type=pymunk.Body.STATIC)
        body.position, body.angle = (v["x"], v["y"]), v["theta"]
        shape = pymunk.Poly.create_box(body, (SIZE, SIZE))
        shape.friction = 0.8
        space.add(body, shape)
    body = pymunk.Body(1.0, pymunk.moment_for_box(1.0, (SIZE, SIZE)))
    body.position = (x, y)
    shape = pymunk.Poly.create_box(body, (SIZE, SIZE))
    shape.friction = 0.8
    space.add(body, shape)
    for k in range(600):
        space.step(1.0 / 120.0)
        if k > 30 and body.velocity.length < 1e-3 and abs(body.angular_velocity) < 1e-3:
            break
    w[b]["x"], w[b]["y"] = float(body.position.x), float(body.position.y)
    w[b]["theta"] = float(body.angle)


class BlocksEnv(InPlaceEnv):
    name: ClassVar[str] = "blocks"
    types = (ROBOT, BLOCK)
    controllers = CONTROLLERS
    given_predicates = (ON,)

    def classifiers(self) -> Mapping[str, Classifier]:
        return {"on": _cls_on}

    # -- tasks ----------------------------------------------------------------------------------
    def sample_task(self, split: str, rng: np.random.Generator) -> EnvTask:
        if split == "train":
            n = int(rng.integers(4, 6))
        elif split == "test":
            n = int(rng.integers(6, 8))
        else:
            raise ValueError(f"unknown split {split!r} (expected 'train' or 'test')")
        names = [f"b{i}" for i in range(n)]
        objects = (Object("robby", ("robot",)), *(Object(b, ("block",)) for b in names))
        while True:
            order = [names[i] for i in rng.permutation(n)]
            towers: list[list[str]] = []
            for b in order:  # random towers of height <= 3
                if towers and len(towers[-1]) < 3 and rng.random() < 0.45:
                    towers[-1].append(b)
                else:
                    towers.append([b])
            xs = self._tower_xs(len(towers), rng)
            w: FeatureDicts = {"robby": {"x": HOME[0], "y": HOME[1], "grip": 0.0}}
            for tx, tower in zip(xs, towers, strict=True):
                for level, b in enumerate(tower):
                    w[b] = {"x": tx, "y": SIZE / 2 + level * SIZE, "theta": 0.0, "held": 0.0, "size": SIZE,
                            "hue": float(rng.uniform(0, 1))}
            perm = [names[i] for i in rng.permutation(n)]
            pairs = [(perm[2 * k], perm[2 * k + 1]) for k in range(n // 2)]
            goal = tuple(("on", a, b) for a, b in pairs)
            if any(not _on(w[a], w[b]) for _, a, b in goal):
                break
        state = state_from_dicts(objects, w, self.feature_names)
        return EnvTask(self.name, split, objects, state, goal, f"{split}-{n}blocks", {"towers": towers})

    # -- goal-shift families and side effects (evaluation) ---------------------------------------
    def task_families(self) -> list[TaskFamily]:
        """The generic families and two recombinations of the standard ``on`` goal atoms over the
        same blocks (``docs/evaluation.md``)."""
        from .families import TaskFamily, with_goal

        def tower(split: str, rng: np.random.Generator) -> EnvTask:
            t = self.sample_task(split, rng)
            names = [o.name for o in t.objects if o.type == "block"]
            for _ in range(100):
                a, b, c = (names[int(i)] for i in rng.permutation(len(names))[:3])
                goal = [("on", a, b), ("on", b, c)]
                if not self.goal_reached(t.init, goal):
                    return with_goal(t, goal, "tower-of-three")
            raise RuntimeError("blocks family tower-of-three: every tower of three already stands")

        def reversed_pairs(split: str, rng: np.random.Generator) -> EnvTask:
            t = self.sample_task(split, rng)
            return with_goal(t, [("on", g[2], g[1]) for g in t.goal], "reversed-pairs")

        return [*super().task_families(),
                TaskFamily("tower-of-three", "test init; goal: (on a b) (on b c) for three random blocks, not "
                           "standing so yet", tower),
                TaskFamily("reversed-pairs", "test init; goal: the standard pairs upside down ((on b a) for "
                           "every standard (on a b))", reversed_pairs)]

    def side_effects(self, init: State, final: State) -> list[str]:
        """A block on the floor beside the table, or lying tilted (each only when it was not so at the
        start)."""
        out: list[str] = []
        for o in final.objects_of_type("block"):
            v0, v1 = object_features(init, o), object_features(final, o)
            if v1["y"] < 0.0 <= v0["y"]:
                out.append(f"{o.name} on the floor")
            elif v1["held"] < 0.5 and not _upright(v1) and (v0["held"] > 0.5 or _upright(v0)):
                out.append(f"{o.name} tipped over")
        return out

    @staticmethod
    def _tower_xs(k: int, rng: np.random.Generator) -> list[float]:
        """``k`` tower positions at least 1.3 apart, uniform over such configurations."""
        gap = SIZE + 0.3
        lo, hi = TABLE_X[0] + 0.6, TABLE_X[1] - 0.6
        free = np.sort(rng.uniform(0.0, (hi - lo) - (k - 1) * gap, k))
        return [float(lo + x + i * gap) for i, x in enumerate(free)]

    # -- transition -----------------------------------------------------------------------------
    def finish_step(self, world: World, action: Action) -> None:
        """A held block hangs under the gripper."""
        w = world.values
        robot = w[action.objects[0]]
        for b in world.names("block"):
            if w[b]["held"] > 0.5:
                w[b]["x"], w[b]["y"], w[b]["theta"] = robot["x"], robot["y"] - SIZE / 2, 0.0

    def controller_handlers(self) -> Mapping[str, ControllerHandler]:
        """Handlers change a ``World`` in place."""
        return {"pick-from-table": self._pick_from_table, "unstack": self._unstack, "stack": self._stack,
                "put-on-table": self._put_on_table}

    def _pick_from_table(self, world: World, robot: Object, block: Object, dx: float) -> None:
        self._grasp(world, robot, block, _on_table(world.values[block.name]), dx)

    def _unstack(self, world: World, robot: Object, block: Object, under: Object, dx: float) -> None:
        self._grasp(world, robot, block, _on(world.values[block.name], world.values[under.name]), dx)

    @staticmethod
    def _grasp(world: World, robot: Object, block: Object, where_expected: bool, dx: float) -> None:
        """Grasp a clear block at offset ``dx`` from its centre if it rests where the controller expects."""
        w = world.values
        arm, v = w[robot.name], w[block.name]
        if arm["grip"] < 0.5 and where_expected and _clear(w, block.name, world.names("block")):
            arm["x"], arm["y"] = v["x"] + dx, v["y"] + SIZE / 2
            if abs(dx) <= GRASP_TOL:
                v["held"], arm["grip"] = 1.0, 1.0

    def _stack(self, world: World, robot: Object, block: Object, target: Object, dx: float) -> None:
        self._let_go(world, robot, block, world.values[target.name]["x"] + dx)

    def _put_on_table(self, world: World, robot: Object, block: Object, x: float) -> None:
        self._let_go(world, robot, block, x)

    @staticmethod
    def _let_go(world: World, robot: Object, block: Object, x: float) -> None:
        """Release the held block above ``x``: it rests on what is there or falls (``_release``)."""
        w = world.values
        if w[block.name]["held"] > 0.5:
            arm = w[robot.name]
            arm["grip"] = 0.0
            _release(w, world.names("block"), block.name, x)
            arm["x"], arm["y"] = x, w[block.name]["y"] + SIZE / 2

    def render(self, state: State) -> Image.Image:
        return self._draw(state, 420).image

    @staticmethod
    def _draw(state: State, width: int) -> Canvas:
        from .render import Canvas

        cv = Canvas(Rect.from_corners(-1.5, -3.2, 17.5, 7.5), width, (225, 232, 240))
        cv.rect(8.0, -0.4, 16.0, 0.8, (150, 110, 70))
        for o in state.objects_of_type("block"):
            v = object_features(state, o)
            r, g, b = (int(255 * c) for c in colorsys.hsv_to_rgb(v["hue"], 0.6, 0.9))
            cv.rect(v["x"], v["y"], SIZE, SIZE, (r, g, b), (20, 20, 20), 2, angle=v["theta"])
        for o in state.objects_of_type("robot"):
            v = object_features(state, o)
            cv.line([(v["x"], 7.5), (v["x"], v["y"] + 0.1)], (60, 60, 60), 0.08)
            col = (40, 40, 40) if v["grip"] > 0.5 else (200, 200, 200)
            cv.rect(v["x"], v["y"] + 0.1, 1.2, 0.2, col, (0, 0, 0))
        return cv

    def figure_scene(self, state: State) -> SceneFigure:
        """The scene drawn larger for a figure, with a label per block and the gripper, and a legend."""
        from .render import Label, LegendEntry, SceneFigure

        cv = self._draw(state, 760)
        labels = [Label(o.name, cv.bbox_px(Rect(state.get(o, "x"), state.get(o, "y"), SIZE, SIZE)))
                  for o in state.objects_of_type("block")]
        for o in state.objects_of_type("robot"):
            labels.append(Label(o.name, cv.bbox_px(Rect(state.get(o, "x"), state.get(o, "y") + 0.1, 1.2, 0.2))))
        legend = [LegendEntry("block (colour: its hue feature)", (230, 120, 92), (20, 20, 20)),
                  LegendEntry("gripper open", (200, 200, 200)), LegendEntry("gripper closed", (40, 40, 40)),
                  LegendEntry("table", (150, 110, 70))]
        return SceneFigure(cv.image, labels, legend)

    def oracle(self) -> Oracle:
        return Oracle(self.oracle_pddl_path, ORACLE_CLASSIFIERS, ORACLE_SAMPLERS)


def _cls_on(state: State, objs: tuple[Object, ...]) -> bool:
    return _on(object_features(state, objs[0]), object_features(state, objs[1]))


def _ocls_ontable(state: State, objs: tuple[Object, ...]) -> bool:
    return _on_table(object_features(state, objs[0]))


ORACLE_CLASSIFIERS: Mapping[str, Classifier] = {
    "on": _cls_on, "ontable": _ocls_ontable, "holding": feature_flag("held", 1),
    "hand-empty": feature_flag("grip", is_set=False),
}


def _s_grasp(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    return np.array([rng.uniform(-0.15, 0.15)])


def _s_stack(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    return np.array([rng.uniform(-0.2, 0.2)])


def _s_table(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    """A table position whose unit footprint is free (with a small gap)."""
    b = objs[1].name
    xs = [float(v[0]) for o in state.objects_of_type("block") if o.name != b
          for v in [state.vector(o)] if v[3] < 0.5]
    for _ in range(200):
        x = rng.uniform(TABLE_X[0] + 0.55, TABLE_X[1] - 0.55)
        if all(abs(x - o) > SIZE + 0.1 for o in xs):
            return np.array([x])
    return np.array([rng.uniform(*TABLE_X)])


ORACLE_SAMPLERS: Mapping[str, Sampler] = {
    "pick-from-table": _s_grasp, "unstack": _s_grasp, "stack": _s_stack, "put-on-table": _s_table,
}
