"""Table Clean (the paper's running example): put every toy in the box, then wipe the table clean.

Top-down SE2 scene (world units, y grows away from the robot)::

    y 9   . . . . . . . . . . . . . . . . . . . .  behind the shelf: a box pushed too far falls here
    y 8   . . . . . . . . . . . . . . . . [ far ]   shelf behind the table: the box's far position
    y 6   +-------------------------------+------+
          |  toys, dirt                   | box  |  table (x 0..10, y 0..6); the box slides along
          |                               | lane |  the lane x ~ 7.7..9.7
    y 0   +-------------------------------[ near ]  near position: on the table, by the robot
    y-1.5                 robot base (5, -1.5)

Physics (pymunk) where it matters:

- ``wipe-table`` drags the towel in rows across the table (row spacing and border margin are the
  parameters: rows too far apart or margins too wide leave dirt). Toys still on the table are
  dynamic bodies the towel pushes along; a toy pushed past the table edge falls to the floor, where
  no controller can reach it. A box on the table (near, or stranded half-way) blocks the stroke.
- ``pull-box`` / ``push-box`` give the box a speed (the parameter); it slides with friction
  (velocity damping). Too slow strands it on the table, too fast throws it off the near edge or
  behind the shelf (it tips over and spills its toys).
- ``place-toy-in-box`` drops the toy at a point of the box (the parameter); a toy that lands on a
  wall bounces off outside, toys inside are settled against the walls and each other.
- picks take a grasp offset: grasping too far from an object's centre misses.
- The towel must be laid flat with the wrist low, which the arm can only do within
  ``TOWEL_REACH`` of its base: picking the towel from and placing it in the box needs the box near.
  Toys are dropped from above, which works anywhere within ``REACH``.

The table's dirt is a set of spots (simulator-only, in ``State.hidden``); learning sees the fraction
still dirty (table feature ``dirt``) and, in image mode, the rendered spots.
Toys and the towel also carry a height ``z``, as a 3D tracker would report it: the gripper's carry
height (0.3) when held, else the height of the surface under the object's centre: the floor of an
upright box (0.05), the table top (0) or the room's floor (-0.8).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from unipred_pddl.data import Action, ControllerSpec, ParamSpace, State
from unipred_pddl.logic import Object, PredicateKind, Type

from .base import (
    PDDL_ROOT,
    Classifier,
    ControllerHandler,
    EnvTask,
    InPlaceEnv,
    Oracle,
    Sampler,
    feature_flag,
    predicate,
)
from .geometry import Rect
from .world import FeatureDicts, World, feature_dicts, object_features, state_from_dicts

if TYPE_CHECKING:
    from PIL import Image

    from unipred_pddl.data import GoalAtom

    from .families import FamilySampler, TaskFamily
    from .render import Canvas, Label, LegendEntry, SceneFigure

TABLE = Rect.from_corners(0.0, 0.0, 10.0, 6.0)
BASE = (5.0, -1.5)
HOME = (5.0, -0.8)
REACH = 10.5
TOWEL_REACH = 5.5
BOX_W, BOX_H, WALL = 1.8, 1.6, 0.1
INNER = (BOX_W / 2 - WALL, BOX_H / 2 - WALL)  # interior half extents (0.8, 0.7)
NEAR_Y, FAR_Y = 1.0, 7.2
NEAR_EDGE_FALL, SHELF_END = 0.15, 8.1  # box centre beyond these: it falls off
TOWEL_W, TOWEL_H = 0.9, 0.5
PAD_HALF = 0.45  # half height of the band a towel row wipes
DAMPING = float(np.exp(-2.0))  # velocity kept per second: a slide covers speed / 2
TOY_R = (0.25, 0.33)
LIFT_Z, BOX_Z, FLOOR_Z = 0.3, 0.05, -0.8  # heights: in the gripper, on the box floor, on the floor
SLOTS = ((-0.42, -0.34), (0.42, -0.34), (-0.42, 0.34), (0.42, 0.34))

ROBOT = Type("robot", ("object",), ("x", "y", "grip"))
TOY = Type("toy", ("object",), ("x", "y", "z", "radius", "held"))
BOX = Type("box", ("object",), ("x", "y", "width", "height", "upright"))
TOWEL = Type("towel", ("object",), ("x", "y", "z", "width", "height", "held"))
TABLE_T = Type("table", ("object",), ("x", "y", "width", "height", "dirt"))

SIM_FEATURES = {t.name: t.feature_names for t in (ROBOT, TOY, BOX, TOWEL, TABLE_T)}
"""Simulator states always carry these; an env's ``observe`` may show fewer."""

GOAL = PredicateKind.GOAL
IN_BOX = predicate("in-box", "toy", "box", kind=GOAL)
CLEAN = predicate("clean", "table", kind=GOAL)
# The towel goes back into the box at the end (the paper: "to store the towel in the box, the box
# must be placed on the near side"), so demonstrations show place-towel-in-box too; test tasks
# that start with the towel in hand need it.
TOWEL_IN_BOX = predicate("towel-in-box", "towel", "box", kind=GOAL)


def _p(**b: tuple[float, float]) -> ParamSpace:
    return ParamSpace.of(**b)


CONTROLLERS = (
    ControllerSpec("pick-toy-from-table", ("robot", "toy", "table"), _p(dx=(-0.5, 0.5), dy=(-0.5, 0.5)),
                   ("?r", "?t", "?tab")),
    ControllerSpec("place-toy-in-box", ("robot", "toy", "box"), _p(u=(-1.0, 1.0), v=(-1.0, 1.0)),
                   ("?r", "?t", "?b")),
    ControllerSpec("pull-box", ("robot", "box"), _p(speed=(0.0, 16.0)), ("?r", "?b")),
    ControllerSpec("push-box", ("robot", "box"), _p(speed=(0.0, 16.0)), ("?r", "?b")),
    ControllerSpec("pick-towel-from-box", ("robot", "towel", "box"), _p(dx=(-0.6, 0.6), dy=(-0.6, 0.6)),
                   ("?r", "?w", "?b")),
    ControllerSpec("place-towel-in-box", ("robot", "towel", "box"), _p(u=(-1.0, 1.0), v=(-1.0, 1.0)),
                   ("?r", "?w", "?b")),
    ControllerSpec("wipe-table", ("robot", "towel", "table"), _p(spacing=(0.3, 2.0), margin=(0.0, 1.5)),
                   ("?r", "?w", "?tab")),
)

# -- geometry shared by physics and classifiers ------------------------------------------------

def _inside_box(x: float, y: float, half_w: float, half_h: float, box: Mapping[str, float]) -> bool:
    """An object of half extents (half_w, half_h) centred at (x, y) lies within the box walls."""
    return (box["upright"] > 0.5 and abs(x - box["x"]) + half_w <= INNER[0] + 1e-4
            and abs(y - box["y"]) + half_h <= INNER[1] + 1e-4)




def _box_on_table(box: Mapping[str, float]) -> bool:
    return box["upright"] > 0.5 and box["y"] - BOX_H / 2 < TABLE.y1


def _dist_base(x: float, y: float) -> float:
    return float(np.hypot(x - BASE[0], y - BASE[1]))


def _box_near(box: Mapping[str, float]) -> bool:
    return box["upright"] > 0.5 and _dist_base(box["x"], box["y"]) <= TOWEL_REACH


def _toy_in_a_box(w: FeatureDicts, toy: str, boxes: list[str]) -> bool:
    t = w[toy]
    return t["held"] < 0.5 and any(_inside_box(t["x"], t["y"], t["radius"], t["radius"], w[b]) for b in boxes)


def _toy_on_table(w: FeatureDicts, toy: str, boxes: list[str]) -> bool:
    t = w[toy]
    return (t["held"] < 0.5 and abs(t.get("z", 0.0)) < 1e-3 and TABLE.contains_point(t["x"], t["y"])
            and not _toy_in_a_box(w, toy, boxes))


def _set_heights(w: FeatureDicts, boxes: list[str]) -> None:
    """Every toy's and towel's height, as a 3D tracker would measure it: the gripper's carry height
    when held, else the height of the surface under the object's centre (the floor of an upright
    box, the table top, the room's floor). Support is physical contact, decided by where the centre
    rests, not by whether the object lies wholly within the walls (what ``in-box`` tests)."""
    for v in w.values():
        if "z" not in v:
            continue
        if v["held"] > 0.5:
            v["z"] = LIFT_Z
        elif any(_over_box_floor(v["x"], v["y"], w[b]) for b in boxes):
            v["z"] = BOX_Z
        elif TABLE.contains_point(v["x"], v["y"]):
            v["z"] = 0.0
        else:
            v["z"] = FLOOR_Z


def _over_box_floor(x: float, y: float, box: Mapping[str, float]) -> bool:
    """The point (x, y) lies over the floor of an upright box (inside its walls)."""
    return box["upright"] > 0.5 and abs(x - box["x"]) <= INNER[0] and abs(y - box["y"]) <= INNER[1]


def _slide(y0: float, speed: float, direction: float) -> float:
    """Where a box sliding with initial speed ``speed`` stops (pymunk, damped)."""
    import pymunk

    space = pymunk.Space()
    space.damping = DAMPING
    body = pymunk.Body(1.0, pymunk.moment_for_box(1.0, (BOX_W, BOX_H)))
    body.position = (0.0, y0)
    body.velocity = (0.0, direction * speed)
    space.add(body, pymunk.Poly.create_box(body, (BOX_W, BOX_H)))
    dt = 1.0 / 60.0
    for _ in range(600):
        space.step(dt)
        if abs(body.velocity.y) < 1e-3:
            break
    return float(body.position.y)


class TableCleanEnv(InPlaceEnv):
    """Feature observations: poses, sizes, gripper status, the table's dirty fraction."""

    name: ClassVar[str] = "table_clean"
    types = (ROBOT, TOY, BOX, TOWEL, TABLE_T)
    controllers = CONTROLLERS
    given_predicates = (IN_BOX, CLEAN, TOWEL_IN_BOX)

    # -- given classifiers ----------------------------------------------------------------------
    def classifiers(self) -> Mapping[str, Classifier]:
        return {"in-box": _cls_in_box, "clean": _cls_clean, "towel-in-box": _ocls_towel_in_box}

    # -- tasks ----------------------------------------------------------------------------------
    def sample_task(self, split: str, rng: np.random.Generator) -> EnvTask:
        if split == "train":
            return self._task(split, rng, n_toys=2, scenario="standard", box_near=False)
        if split == "test":
            scenario = ("holding-towel", "holding-toy", "toys-in-box")[int(rng.integers(3))]
            return self._task(split, rng, n_toys=3, scenario=scenario, box_near=bool(rng.random() < 0.5))
        raise ValueError(f"unknown split {split!r} (expected 'train' or 'test')")

    def _task(
        self, split: str, rng: np.random.Generator, n_toys: int, scenario: str, box_near: bool,
        n_boxed_at_least: int = 0,
    ) -> EnvTask:
        toys = [f"toy{i + 1}" for i in range(n_toys)]
        objects = (Object("robby", ("robot",)), *(Object(t, ("toy",)) for t in toys),
                   Object("box1", ("box",)), Object("towel1", ("towel",)), Object("table1", ("table",)))
        bx = float(rng.uniform(8.4, 8.8))
        by = float(NEAR_Y + rng.uniform(-0.2, 0.2)) if box_near else float(FAR_Y + rng.uniform(-0.2, 0.2))
        w: FeatureDicts = {
            "robby": {"x": HOME[0], "y": HOME[1], "grip": 0.0},
            "box1": {"x": bx, "y": by, "width": BOX_W, "height": BOX_H, "upright": 1.0},
            "towel1": {"x": bx + float(rng.uniform(-0.2, 0.2)), "y": by + float(rng.uniform(-0.15, 0.15)),
                       "z": 0.0, "width": TOWEL_W, "height": TOWEL_H, "held": 0.0},
            "table1": {"x": 5.0, "y": 3.0, "width": 10.0, "height": 6.0, "dirt": 1.0},
        }
        radii = rng.uniform(*TOY_R, size=n_toys)
        # how many toys start in the box, and whether the robot holds a toy or the towel
        held_toy: str | None = None
        n_boxed = 0
        if scenario == "holding-towel":
            n_boxed = int(rng.integers(0, n_toys))
        elif scenario == "holding-toy":
            n_boxed = int(rng.integers(0, n_toys - 1))
            held_toy = toys[n_boxed]
        elif scenario == "toys-in-box":
            n_boxed = int(rng.integers(n_toys - 1, n_toys + 1))
        n_boxed = max(n_boxed, n_boxed_at_least)
        slots = rng.permutation(len(SLOTS))
        placed: list[tuple[float, float, float]] = []
        for i, (t, r) in enumerate(zip(toys, radii, strict=True)):
            if i < n_boxed:
                sx, sy = SLOTS[int(slots[i])]
                w[t] = {"x": bx + sx, "y": by + sy, "z": 0.0, "radius": float(r), "held": 0.0}
            elif t == held_toy:
                w[t] = {"x": 0.0, "y": 0.0, "z": 0.0, "radius": float(r), "held": 1.0}
            else:
                while True:
                    x, y = float(rng.uniform(0.6, 7.0)), float(rng.uniform(0.6, 5.4))
                    if all(np.hypot(x - px, y - py) > r + pr + 0.15 for px, py, pr in placed):
                        break
                placed.append((x, y, float(r)))
                w[t] = {"x": x, "y": y, "z": 0.0, "radius": float(r), "held": 0.0}
        if held_toy is not None or scenario == "holding-towel":
            gx, gy = HOME
            w["robby"].update(x=gx, y=gy, grip=1.0)
            held = held_toy or "towel1"
            w[held].update(x=gx, y=gy, held=1.0)
        _set_heights(w, ["box1"])
        n_dirt = int(rng.integers(6, 13))
        dirt = np.stack([rng.uniform(0.3, 9.7, n_dirt), rng.uniform(0.3, 5.7, n_dirt)], 1)
        state = state_from_dicts(objects, w, SIM_FEATURES,
                                 {"dirt": dirt.astype(np.float32), "dirt0": n_dirt})
        goal = (*(("in-box", t, "box1") for t in toys), ("clean", "table1"), ("towel-in-box", "towel1", "box1"))
        return EnvTask(self.name, split, objects, state, goal, f"{split}-{scenario}",
                       {"scenario": scenario, "box_near": box_near})

    # -- goal-shift families and side effects (evaluation) ---------------------------------------
    def task_families(self) -> list[TaskFamily]:
        """The generic families, the goal subsets the standard goal is made of, and two initial-state
        shifts (``docs/evaluation.md``)."""
        from .families import TaskFamily

        return [*super().task_families(),
                TaskFamily("clean-only", "test init; goal: (clean table1) only (no toy or towel atom)",
                           self._family_goal("clean-only", lambda t, out: [g for g in t.goal if g[0] == "clean"])),
                TaskFamily("one-toy-in-box", "test init with a toy out of the box; goal: that one toy in the box",
                           self._family_goal("one-toy-in-box", lambda t, out: out[:1], need_out=True)),
                TaskFamily("toys-in-box", "test init with a toy out of the box; goal: every toy in the box, "
                           "nothing else", self._family_goal(
                               "toys-in-box", lambda t, out: [g for g in t.goal if g[0] == "in-box"],
                               need_out=True)),
                TaskFamily("clean-and-box", "test init with a toy on the table; goal: every toy in the box and "
                           "the table clean, the towel anywhere", self._family_goal(
                               "clean-and-box", lambda t, out: [g for g in t.goal if g[0] != "towel-in-box"],
                               need_on_table=True)),
                TaskFamily("start-toys-boxed", "init: every toy already in the box, hand empty, box near or far; "
                           "standard goal", self._family_start("start-toys-boxed", "toys-in-box", boxed=True)),
                TaskFamily("start-holding-towel", "init: the robot holds the towel (some toys boxed); standard goal",
                           self._family_start("start-holding-towel", "holding-towel", boxed=False))]

    def _family_goal(self, family: str, goal: Callable[[EnvTask, list[GoalAtom]], list[GoalAtom]],
                     need_out: bool = False, need_on_table: bool = False) -> FamilySampler:
        """Test tasks (resampled until one fits the family's need) with the goal ``goal(task, open
        in-box atoms)``."""
        from .families import with_goal

        def sample(split: str, rng: np.random.Generator) -> EnvTask:
            for _ in range(100):
                t = self.sample_task(split, rng)
                out = [g for g in t.goal if g[0] == "in-box" and not self.goal_reached(t.init, [g])]
                on_table = [g for g in out if _toy_on_table(feature_dicts(t.init), g[1], ["box1"])]
                if (need_out and not out) or (need_on_table and not on_table):
                    continue
                return with_goal(t, goal(t, out), family)
            raise RuntimeError(f"table_clean family {family}: no fitting task in 100 draws")

        return sample

    def _family_start(self, family: str, scenario: str, boxed: bool) -> FamilySampler:
        """Tasks of one test scenario (every toy boxed with ``boxed``) and the standard goal."""
        from .families import with_goal

        def sample(split: str, rng: np.random.Generator) -> EnvTask:
            n_toys = 3 if split == "test" else 2
            t = self._task(split, rng, n_toys=n_toys, scenario=scenario, box_near=bool(rng.random() < 0.5),
                           n_boxed_at_least=n_toys if boxed else 0)
            return with_goal(t, t.goal, family)

        return sample

    def side_effects(self, init: State, final: State) -> list[str]:
        """A toy or the towel on the floor, a toy out of the box it was in, a box tipped over (each only
        when it was not so at the start)."""
        out: list[str] = []
        w0, w1 = feature_dicts(init), feature_dicts(final)
        boxes = [o.name for o in final.objects_of_type("box")]
        for o in final.objects:
            if o.type in ("toy", "towel") and w1[o.name]["z"] <= FLOOR_Z + 1e-6 < w0[o.name]["z"]:
                out.append(f"{o.name} on the floor")
            if o.type == "toy" and _toy_in_a_box(w0, o.name, boxes) and not _toy_in_a_box(w1, o.name, boxes) \
                    and w1[o.name]["held"] < 0.5:
                out.append(f"{o.name} out of the box")
            if o.type == "box" and w0[o.name]["upright"] > 0.5 > w1[o.name]["upright"]:
                out.append(f"{o.name} tipped over")
        return out

    # -- transition -----------------------------------------------------------------------------
    def finish_step(self, world: World, action: Action) -> None:
        """Every skill ends with the arm retracted to its home pose (as real pick/place skills do),
        so the robot's pose does not record which skill ran last; whatever it holds comes along."""
        robot = world.values[action.objects[0]]
        robot["x"], robot["y"] = HOME
        for v in world.values.values():
            if "held" in v and v["held"] > 0.5:
                v["x"], v["y"] = robot["x"], robot["y"]
        _set_heights(world.values, world.names("box"))

    def controller_handlers(self) -> Mapping[str, ControllerHandler]:
        """Handlers change a ``World`` in place (the simulator-only ``hidden`` holds the dirt spots)."""
        return {"pick-toy-from-table": self._pick_toy_from_table, "place-toy-in-box": self._place_toy_in_box,
                "pull-box": partial(self._slide_box, direction=-1.0),
                "push-box": partial(self._slide_box, direction=1.0),
                "pick-towel-from-box": self._pick_towel_from_box,
                "place-towel-in-box": self._place_towel_in_box, "wipe-table": self._wipe_table}

    def _pick_toy_from_table(self, world: World, robot: Object, toy: Object, table: Object,
                             dx: float, dy: float) -> None:
        """Grasp at offset (dx, dy) from the toy's centre; the table is the fixed ``TABLE`` area."""
        w = world.values
        arm, t = w[robot.name], w[toy.name]
        gx, gy = t["x"] + dx, t["y"] + dy
        if arm["grip"] > 0.5 or not _toy_on_table(w, toy.name, world.names("box")) or _dist_base(gx, gy) > REACH:
            return
        arm["x"], arm["y"] = gx, gy
        if np.hypot(dx, dy) <= 0.7 * t["radius"]:
            t["held"] = 1.0
            arm["grip"] = 1.0

    def _place_toy_in_box(self, world: World, robot: Object, toy: Object, box: Object, u: float, v: float) -> None:
        """Drop the toy at ``(u, v)`` of the box interior (-1..1 each way)."""
        w = world.values
        arm, t, b = w[robot.name], w[toy.name], w[box.name]
        if t["held"] < 0.5 or b["upright"] < 0.5:
            return
        tx, ty = b["x"] + u * INNER[0], b["y"] + v * INNER[1]
        if _dist_base(tx, ty) > REACH:
            return
        arm["x"], arm["y"] = tx, ty
        t["held"], arm["grip"] = 0.0, 0.0
        rad = t["radius"]
        ox, oy = abs(tx - b["x"]) + rad - INNER[0], abs(ty - b["y"]) + rad - INNER[1]
        if ox > 0 or oy > 0:
            # lands on a wall and bounces off to the outside of the box
            if ox >= oy:
                side = np.sign(tx - b["x"]) or 1.0
                t["x"], t["y"] = b["x"] + side * (BOX_W / 2 + rad + 0.05), ty
            else:
                side = np.sign(ty - b["y"]) or 1.0
                t["x"], t["y"] = tx, b["y"] + side * (BOX_H / 2 + rad + 0.05)
            return
        inside = [o for o in world.names("toy") if o != toy.name and _toy_in_a_box(w, o, [box.name])]
        t["x"], t["y"] = tx, ty
        _settle_in_box(w, b, [*inside, toy.name])

    def _slide_box(self, world: World, robot: Object, box: Object, speed: float, *, direction: float) -> None:
        """Pull (``direction`` -1, towards the robot) or push (+1) the box at ``speed``."""
        w = world.values
        arm, b = w[robot.name], w[box.name]
        if b["upright"] < 0.5 or _dist_base(b["x"], b["y"]) > REACH:
            return
        carried = [t for t in world.names("toy") if _toy_in_a_box(w, t, [box.name])]
        towels = [n for n, v in w.items() if "width" in v and "held" in v and v["held"] < 0.5
                  and _inside_box(v["x"], v["y"], v["width"] / 2, v["height"] / 2, b)]
        y1 = _slide(b["y"], speed, direction)
        dy = y1 - b["y"]
        arm["x"], arm["y"] = b["x"], b["y"] + (-BOX_H / 2 if direction > 0 else BOX_H / 2) + dy
        for n in (*carried, *towels):
            w[n]["y"] += dy
        b["y"] = y1
        if y1 < NEAR_EDGE_FALL or y1 > SHELF_END:
            # off an edge: the box tips over and spills what it holds onto the floor
            b["upright"] = 0.0
            b["y"] = -1.2 if y1 < NEAR_EDGE_FALL else 9.0
            for k, n in enumerate((*carried, *towels)):
                w[n]["x"] = b["x"] - 1.2 - 0.7 * k
                w[n]["y"] = b["y"]

    def _pick_towel_from_box(self, world: World, robot: Object, towel: Object, box: Object,
                             dx: float, dy: float) -> None:
        w = world.values
        arm, t, b = w[robot.name], w[towel.name], w[box.name]
        if arm["grip"] > 0.5 or t["held"] > 0.5 or not _box_near(b):
            return
        if not _inside_box(t["x"], t["y"], t["width"] / 2, t["height"] / 2, b):
            return
        arm["x"], arm["y"] = t["x"] + dx, t["y"] + dy
        if abs(dx) <= 0.35 * t["width"] and abs(dy) <= 0.35 * t["height"]:
            t["held"], arm["grip"] = 1.0, 1.0

    def _place_towel_in_box(self, world: World, robot: Object, towel: Object, box: Object,
                            u: float, v: float) -> None:
        """Lay the towel at ``(u, v)`` of the box interior (-1..1 each way)."""
        w = world.values
        arm, t, b = w[robot.name], w[towel.name], w[box.name]
        if t["held"] < 0.5 or not _box_near(b):
            return
        tx, ty = b["x"] + u * INNER[0], b["y"] + v * INNER[1]
        arm["x"], arm["y"] = tx, ty
        t["held"], arm["grip"] = 0.0, 0.0
        t["x"], t["y"] = tx, ty
        if not _inside_box(tx, ty, t["width"] / 2, t["height"] / 2, b):
            # a towel hanging over a wall slides down outside, onto the floor
            t["x"] = b["x"] + (np.sign(tx - b["x"]) or 1.0) * (BOX_W / 2 + 0.6)
            t["y"] = -1.0

    def _wipe_table(self, world: World, robot: Object, towel: Object, table: Object,
                    spacing: float, margin: float) -> None:
        """Drag the towel in rows at most ``spacing`` apart, ``margin`` in from the table's long sides."""
        w, boxes = world.values, world.names("box")
        if w[towel.name]["held"] < 0.5:
            return
        x0, y0, x1, y1 = TABLE.bounds()
        # rows evenly spread over [y0 + margin, y1 - margin], at most ``spacing`` apart
        span = max(0.0, (y1 - margin) - (y0 + margin))
        rows = np.linspace(y0 + margin, y1 - margin, int(np.ceil(span / spacing - 1e-9)) + 1) if span > 0 \
            else np.array([(y0 + y1) / 2])
        obstacles = [w[b] for b in boxes if _box_on_table(w[b])]
        loose = [t for t in world.names("toy") if _toy_on_table(w, t, boxes)]
        dirt = np.asarray(world.hidden.get("dirt", np.zeros((0, 2))), dtype=np.float64)
        keep = np.ones(len(dirt), bool)
        sim = _WipeSim(w, loose) if loose else None
        end = (x0, float(rows[0]))
        for k, ry in enumerate(rows):
            # the towel row runs left-to-right, then right-to-left
            xs, xe = (x0 - 0.3, x1 + 0.3) if k % 2 == 0 else (x1 + 0.3, x0 - 0.3)
            stop = xe
            for ob in obstacles:
                if abs(ob["y"] - ry) < BOX_H / 2 + PAD_HALF:
                    edge = ob["x"] - BOX_W / 2 - TOWEL_H / 2 if xe > xs else ob["x"] + BOX_W / 2 + TOWEL_H / 2
                    stop = min(stop, edge) if xe > xs else max(stop, edge)
            lo, hi = min(xs, stop), max(xs, stop)
            hit = (np.abs(dirt[:, 1] - ry) <= PAD_HALF) & (dirt[:, 0] >= lo) & (dirt[:, 0] <= hi)
            keep &= ~hit
            if sim is not None:
                sim.sweep(xs, stop, float(ry))
            end = (stop, float(ry))
            if stop != xe:
                break  # the towel ran into the box: the arm stops
        if sim is not None:
            sim.write_back(w)
        world.hidden["dirt"] = dirt[keep].astype(np.float32)
        n0 = max(1, int(world.hidden.get("dirt0", 1)))
        w[table.name]["dirt"] = float(keep.sum()) / n0
        w[robot.name]["x"], w[robot.name]["y"] = end

    # -- pictures -------------------------------------------------------------------------------
    def render(self, state: State) -> Image.Image:
        return draw_scene(state).image

    def figure_scene(self, state: State) -> SceneFigure:
        """The scene drawn larger for a figure, with the objects to label and the legend."""
        from .render import SceneFigure

        cv = draw_scene(state, width=FIGURE_WIDTH)
        return SceneFigure(cv.image, scene_labels(state, cv), scene_legend())

    # -- oracle ---------------------------------------------------------------------------------
    def oracle(self) -> Oracle:
        return Oracle(self.oracle_pddl_path, ORACLE_CLASSIFIERS, ORACLE_SAMPLERS)


def _settle_in_box(w: FeatureDicts, box: Mapping[str, float], toys: list[str]) -> None:
    """Resolve overlaps of the toys in a box against its walls and each other (pymunk)."""
    import pymunk

    space = pymunk.Space()
    space.damping = 0.05
    bx, by = box["x"], box["y"]
    ix, iy = INNER
    corners = [(bx - ix, by - iy), (bx + ix, by - iy), (bx + ix, by + iy), (bx - ix, by + iy)]
    for a, c in zip(corners, corners[1:] + corners[:1], strict=True):
        seg = pymunk.Segment(space.static_body, a, c, 0.0)
        space.add(seg)
    bodies = {}
    for t in toys:
        r = w[t]["radius"]
        body = pymunk.Body(1.0, pymunk.moment_for_circle(1.0, 0, r))
        body.position = (w[t]["x"], w[t]["y"])
        space.add(body, pymunk.Circle(body, r))
        bodies[t] = body
    for _ in range(120):
        space.step(1.0 / 120.0)
    for t, body in bodies.items():
        w[t]["x"], w[t]["y"] = float(body.position.x), float(body.position.y)


class _WipeSim:
    """Toys as dynamic discs on the table, pushed by the kinematic towel pad."""

    def __init__(self, w: FeatureDicts, toys: list[str]) -> None:
        import pymunk

        self.pm = pymunk
        self.space = pymunk.Space()
        self.space.damping = 0.02
        self.pad = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.space.add(self.pad, pymunk.Poly.create_box(self.pad, (TOWEL_H, 2 * PAD_HALF)))
        self.bodies = {}
        for t in toys:
            r = w[t]["radius"]
            body = pymunk.Body(0.5, pymunk.moment_for_circle(0.5, 0, r))
            body.position = (w[t]["x"], w[t]["y"])
            shape = pymunk.Circle(body, r)
            shape.friction = 0.6
            self.space.add(body, shape)
            self.bodies[t] = body

    def sweep(self, xs: float, xe: float, y: float, speed: float = 4.0) -> None:
        dt = 1.0 / 60.0
        self.pad.position = (xs, y)
        self.pad.velocity = (0, 0)
        self.space.reindex_shapes_for_body(self.pad)
        n = max(1, int(abs(xe - xs) / (speed * dt)))
        self.pad.velocity = (np.sign(xe - xs) * speed, 0.0)
        for _ in range(n):
            self.space.step(dt)
        self.pad.velocity = (0, 0)

    def write_back(self, w: FeatureDicts) -> None:
        for _ in range(60):  # let pushed toys come to rest
            self.space.step(1.0 / 60.0)
        for t, body in self.bodies.items():
            x, y = float(body.position.x), float(body.position.y)
            if not TABLE.contains_point(x, y):
                # off the edge: it falls to the floor beside the table
                x0, y0, x1, y1 = TABLE.bounds(grow=0.6)
                x, y = min(max(x, x0), x1), min(max(y, y0), y1)
                if TABLE.contains_point(x, y):
                    x = x0 if x < 5 else x1
            w[t]["x"], w[t]["y"] = x, y


# -- classifiers ---------------------------------------------------------------------------------

def _cls_in_box(state: State, objs: tuple[Object, ...]) -> bool:
    t, b = object_features(state, objs[0]), object_features(state, objs[1])
    return t.get("held", 0.0) < 0.5 and _inside_box(t["x"], t["y"], t["radius"], t["radius"], b)


def _cls_clean(state: State, objs: tuple[Object, ...]) -> bool:
    return object_features(state, objs[0])["dirt"] < 1e-6


def _world(state: State) -> tuple[FeatureDicts, list[str]]:
    return feature_dicts(state), [o.name for o in state.objects_of_type("box")]


def _ocls_on_table(state: State, objs: tuple[Object, ...]) -> bool:
    w, boxes = _world(state)
    return _toy_on_table(w, objs[0].name, boxes)


def _ocls_towel_in_box(state: State, objs: tuple[Object, ...]) -> bool:
    w, b = object_features(state, objs[0]), object_features(state, objs[1])
    return w["held"] < 0.5 and _inside_box(w["x"], w["y"], w["width"] / 2, w["height"] / 2, b)


def _ocls_near(state: State, objs: tuple[Object, ...]) -> bool:
    return _box_near(object_features(state, objs[1]))


ORACLE_CLASSIFIERS: Mapping[str, Classifier] = {
    "in-box": _cls_in_box, "clean": _cls_clean, "on-table": _ocls_on_table,
    "holding-toy": feature_flag("held", 1), "holding-towel": feature_flag("held", 1),
    "hand-empty": feature_flag("grip", is_set=False),
    "towel-in-box": _ocls_towel_in_box, "near": _ocls_near,
}


# -- oracle samplers -----------------------------------------------------------------------------

def _s_pick_toy(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    r = object_features(state, objs[1])["radius"]
    ang, rad = rng.uniform(0, 2 * np.pi), 0.5 * r * np.sqrt(rng.random())
    return np.array([rad * np.cos(ang), rad * np.sin(ang)])


def _s_place_toy(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    w, _ = _world(state)
    t, b = objs[1].name, objs[2].name
    box, r = w[b], w[t]["radius"]
    others = [o.name for o in state.objects_of_type("toy") if o.name != t and _toy_in_a_box(w, o.name, [b])]
    free = [s for s in SLOTS if all(np.hypot(box["x"] + s[0] - w[o]["x"], box["y"] + s[1] - w[o]["y"])
                                    > r + w[o]["radius"] + 0.01 for o in others)]
    sx, sy = free[int(rng.integers(len(free)))] if free else SLOTS[int(rng.integers(len(SLOTS)))]
    sx, sy = sx + rng.uniform(-0.03, 0.03), sy + rng.uniform(-0.03, 0.03)
    sx = np.clip(sx, -(INNER[0] - r), INNER[0] - r)
    sy = np.clip(sy, -(INNER[1] - r), INNER[1] - r)
    return np.array([sx / INNER[0], sy / INNER[1]])


def _s_pull(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    y = object_features(state, objs[1])["y"]
    return np.array([np.clip(2.0 * (y - NEAR_Y) * 1.0 + rng.uniform(-0.3, 0.3), 0.0, 16.0)])


def _s_push(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    y = object_features(state, objs[1])["y"]
    return np.array([np.clip(2.0 * (FAR_Y - y) + rng.uniform(-0.3, 0.3), 0.0, 16.0)])


def _s_pick_towel(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    return rng.uniform([-0.1, -0.05], [0.1, 0.05])


def _s_place_towel(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    return rng.uniform([-0.2, -0.3], [0.2, 0.3])


def _s_wipe(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    return np.array([rng.uniform(0.5, 0.8), rng.uniform(0.0, 0.25)])


ORACLE_SAMPLERS: Mapping[str, Sampler] = {
    "pick-toy-from-table": _s_pick_toy, "place-toy-in-box": _s_place_toy, "pull-box": _s_pull,
    "push-box": _s_push, "pick-towel-from-box": _s_pick_towel, "place-towel-in-box": _s_place_towel,
    "wipe-table": _s_wipe,
}


# -- drawing ---------------------------------------------------------------------------------------

TOY_COLORS = ((220, 60, 60), (60, 160, 70), (230, 180, 40), (150, 80, 200), (240, 120, 30), (40, 170, 190))
WORLD = Rect.from_corners(-1.0, -2.0, 11.0, 9.6)  # the drawn area
CLUTTER = Rect.from_corners(-0.9, -1.9, 10.9, 9.5)  # where image mode scatters distractors


def object_rect(state: State, o: Object) -> Rect:
    """The object's extent on the picture (a toy's bounding square), where its crop is cut."""
    v = object_features(state, o)
    if o.type == "robot":
        return Rect(v["x"], v["y"], 0.6, 0.6)
    if o.type == "toy":
        return Rect(v["x"], v["y"], 2 * v["radius"], 2 * v["radius"])
    return Rect(v["x"], v["y"], v["width"], v["height"])


def draw_scene(state: State, rng: np.random.Generator | None = None, width: int = 360) -> Canvas:
    """The scene on a Canvas; with ``rng``, colours are jittered and clutter is added."""
    from .render import Canvas, add_clutter, jitter_color

    def col(c: tuple[int, int, int]) -> tuple[int, int, int]:
        return jitter_color(c, rng, 18.0) if rng is not None else c

    cv = Canvas(WORLD, width, col((205, 205, 200)))
    cv.rect(8.6, 7.35, 2.6, 1.9, col((170, 170, 160)))  # shelf
    for o in state.objects_of_type("table"):
        v = object_features(state, o)
        cv.rect(v["x"], v["y"], v["width"], v["height"], col((181, 136, 90)), (90, 60, 30), 2)
    if rng is not None:
        add_clutter(cv, rng, int(rng.integers(3, 9)), CLUTTER)
    for x, y in np.asarray(state.hidden.get("dirt", np.zeros((0, 2)))):
        cv.circle(float(x), float(y), 0.18, col((95, 70, 40)))
    base_col = col((80, 80, 90))
    cv.rect(BASE[0], BASE[1], 1.2, 0.6, base_col)
    for o in state.objects_of_type("box"):
        v = object_features(state, o)
        ang = 0.0 if v["upright"] > 0.5 else 0.6
        cv.rect(v["x"], v["y"], v["width"], v["height"], col((120, 90, 50)), angle=ang)
        cv.rect(v["x"], v["y"], v["width"] - 2 * WALL, v["height"] - 2 * WALL, col((230, 215, 180)),
                angle=ang)
    for o in state.objects_of_type("towel"):
        v = object_features(state, o)
        cv.rect(v["x"], v["y"], v["width"], v["height"], col((70, 120, 220)), (30, 50, 120))
    for i, o in enumerate(state.objects_of_type("toy")):
        v = object_features(state, o)
        cv.circle(v["x"], v["y"], v["radius"], col(TOY_COLORS[i % len(TOY_COLORS)]), (30, 30, 30))
    for o in state.objects_of_type("robot"):
        v = object_features(state, o)
        cv.line([BASE, (v["x"], v["y"])], base_col, 0.12)
        cv.circle(v["x"], v["y"], 0.16, (40, 40, 40) if v["grip"] > 0.5 else (250, 250, 250), (0, 0, 0), 2)
    return cv


FIGURE_WIDTH = 760


def scene_labels(state: State, cv: Canvas, zoom: int = 1) -> list[Label]:
    """One label per object at its picture box (scaled by ``zoom``): small objects first, so they
    get the spots nearest to them; the table and the box may carry theirs inside."""
    from .render import Label

    order = {"toy": 0, "towel": 1, "robot": 2, "box": 3, "table": 4}
    labels = []
    for o in sorted(state.objects, key=lambda o: (order.get(o.type, 5), o.name)):
        left, top, right, bottom = cv.bbox_px(object_rect(state, o))
        text = o.name
        if o.type == "robot":
            text += " (closed)" if state.get(o, "grip") > 0.5 else ""
        labels.append(Label(text, (left * zoom, top * zoom, right * zoom, bottom * zoom),
                            background=o.type in ("table", "box")))
    return labels


def scene_legend() -> list[LegendEntry]:
    from .render import LegendEntry

    return [LegendEntry("table", (181, 136, 90), (90, 60, 30)), LegendEntry("box", (120, 90, 50)),
            LegendEntry("towel", (70, 120, 220), (30, 50, 120)),
            LegendEntry("toy (colours tell toys apart)", TOY_COLORS[0], shape="circle"),
            LegendEntry("dirt spot", (95, 70, 40), (95, 70, 40), shape="circle"),
            LegendEntry("gripper open", (250, 250, 250), shape="ring"),
            LegendEntry("gripper closed", (40, 40, 40), shape="ring"),
            LegendEntry("robot base and arm", (80, 80, 90)), LegendEntry("shelf", (170, 170, 160))]


class TableCleanImageEnv(TableCleanEnv):
    """Image observations: a noisy, cluttered render plus per-object crops from the known boxes.

    The grasp flags (``held``, ``grip``) are not features here: whether the robot holds something
    must be read from the crops (and poses). The table keeps its ``dirt`` fraction, which the given
    ``clean`` classifier reads.
    """

    name: ClassVar[str] = "table_clean_image"
    types = (Type("robot", ("object",), ("x", "y")), Type("toy", ("object",), ("x", "y", "radius")),
             BOX, Type("towel", ("object",), ("x", "y", "width", "height")),
             TABLE_T)
    def __init__(self, crop_size: int = 32, image_width: int = 256, keep_image: bool = False) -> None:
        """``keep_image`` also puts the full scene into each observation (about 200 KB a state
        once saved, against 20 KB of crops), for learners that read whole pictures."""
        self.crop_size = crop_size
        self.image_width = image_width
        self.keep_image = keep_image

    @property
    def pddl_dir(self) -> Path:
        return PDDL_ROOT / "table_clean"

    def classifiers(self) -> Mapping[str, Classifier]:
        return {"in-box": _img_in_box, "clean": _cls_clean, "towel-in-box": _img_towel_in_box}

    def sample_task(self, split: str, rng: np.random.Generator) -> EnvTask:
        t = super().sample_task(split, rng)
        return EnvTask(t.domain, t.split, t.objects, t.init.with_hidden(render_seed=int(rng.integers(2**31))),
                       t.goal, t.name, t.meta)

    def _picture(self, state: State) -> tuple[Image.Image, Canvas]:
        """The noisy, cluttered picture of a simulator state, and the canvas it was drawn on.

        The noise depends on the episode and on the scene, so the picture (and an observation) is
        a deterministic function of the simulator state."""
        from .render import photometric_noise

        seed = int(state.hidden.get("render_seed", 0))
        key = np.frombuffer(b"".join(state.features[o.name].tobytes() for o in state.objects), np.uint8)
        rng = np.random.default_rng([seed, int(key.astype(np.uint64).sum()), len(key)])
        cv = draw_scene(state, rng, self.image_width)
        return photometric_noise(cv.image, rng), cv

    def observe(self, state: State) -> State:
        from .render import crop

        img, cv = self._picture(state)
        crops = {o.name: crop(img, cv, object_rect(state, o), self.crop_size) for o in state.objects}
        feats = {o.name: self._strip(state, o) for o in state.objects}
        return State(state.objects, feats, self.feature_names, crops=crops,
                     image=np.asarray(img) if self.keep_image else None)

    def _strip(self, state: State, o: Object) -> np.ndarray:
        v = object_features(state, o)
        return np.array([v[f] for f in self.feature_names[o.type]], np.float32)

    def render(self, state: State) -> Image.Image:
        """The noisy, cluttered picture the crops are cut from."""
        from PIL import Image as PILImage

        if state.image is not None:
            return PILImage.fromarray(state.image)
        return self._picture(state)[0]

    def figure_scene(self, state: State) -> SceneFigure:
        """The very picture the crops are cut from, enlarged (pixels kept), labelled on the copy."""
        from PIL import Image as PILImage

        from .render import SceneFigure

        img, cv = self._picture(state)
        zoom = max(1, FIGURE_WIDTH // img.size[0])
        big = img.resize((img.size[0] * zoom, img.size[1] * zoom), PILImage.Resampling.NEAREST)
        note = (f"the noisy observation picture ({img.size[0]} px wide, shown x{zoom}): crops are cut from it; "
                "stray shapes are clutter")
        return SceneFigure(big, scene_labels(state, cv, zoom), scene_legend(), note)


def _img_in_box(state: State, objs: tuple[Object, ...]) -> bool:
    t, b = object_features(state, objs[0]), object_features(state, objs[1])
    return _inside_box(t["x"], t["y"], t["radius"], t["radius"], b)


def _img_towel_in_box(state: State, objs: tuple[Object, ...]) -> bool:
    w, b = object_features(state, objs[0]), object_features(state, objs[1])
    return _inside_box(w["x"], w["y"], w["width"] / 2, w["height"] / 2, b)
