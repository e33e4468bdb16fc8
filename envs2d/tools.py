"""Tools: fasten bolts, screws and nails onto contraptions with the matching tool (point-set states).

Every object carries a 2D point set of its outline in world coordinates (48 points) besides its
pose features; shapes are unions of axis-aligned rectangles whose exact sizes live only in
``State.hidden`` (the simulator's copy) and in the point sets (what learning sees).

Rules the physics enforces (an infeasible action leaves the state unchanged):

- one object in the hand at a time; a pick grasps at ``pose + (dx, dy)`` and fails unless that
  point lies on the object (on a tool: on its *handle*, the first rectangle). Items seated on a
  contraption cannot be picked; fastened items never move again;
- placing an item on a contraption puts it at ``centre + (px, py)``: every rectangle of the item
  must lie inside the board and clear of the items already there (pymunk BB queries);
- putting a tool down at ``(x, y)`` needs free table space (not on a board, not on anything);
- fastening needs the matching tool in hand (wrench-bolt, hammer-nail; a screwdriver fits a
  screw only when its tip width matches the screw head width, a fact visible in the point sets
  and given to the method as the static predicate ``fits``), the item seated on that contraption,
  and the tool tip within 0.1 of the item's pose: ``(dx, dy)`` is the tip offset.

Train: 2 items, 2 contraptions. Test: 2-3 items, 3 contraptions. Tools: a wrench, a hammer and
two screwdrivers of different tip widths (every screw fits one of them).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from itertools import chain, pairwise
from typing import TYPE_CHECKING, Any

import numpy as np
from PIL import Image, ImageDraw

from unipred_pddl.data import ControllerSpec, ParamSpace, State
from unipred_pddl.logic import Object, PredicateKind, Type

from .base import Classifier, ControllerHandler, Env, EnvTask, Oracle, Sampler, feature_flag, predicate
from .geometry import Rect, is_clear, static_space

if TYPE_CHECKING:
    import pymunk

    from .families import TaskFamily
    from .render import SceneFigure

ITEMS = ("bolt", "screw", "nail")
TOOLS = ("wrench", "screwdriver", "hammer")
TOOL_FOR = {"bolt": "wrench", "screw": "screwdriver", "nail": "hammer"}
ITEM_FOR = {v: k for k, v in TOOL_FOR.items()}

TABLE_W, TABLE_H = 20.0, 12.0
BOARD_W, BOARD_H, BOARD_Y = 3.6, 2.6, 9.9
N_POINTS = 48
TIP_WIDTHS = (0.24, 0.36, 0.48)  # screwdriver tip = screw head width classes
FIT_TOL = 0.06
FASTEN_TOL = 0.1
GAP = 0.15  # clearance kept between resting objects
TABLE = Rect.from_corners(0.0, 0.0, TABLE_W, TABLE_H)

TYPES: tuple[Type, ...] = (
    Type("robot", feature_names=("x", "y", "hand_empty")),
    *(Type(t, feature_names=("x", "y", "held", "fastened")) for t in ITEMS),
    *(Type(t, feature_names=("x", "y", "held")) for t in TOOLS),
    Type("contraption", feature_names=("x", "y")),
)

_GRASP = {"bolt": 0.6, "screw": 0.6, "nail": 0.6, "wrench": 1.0, "screwdriver": 1.0, "hammer": 1.0}
CONTROLLERS: tuple[ControllerSpec, ...] = (
    *(ControllerSpec(f"pick-{t}", ("robot", t), ParamSpace.of(dx=(-_GRASP[t], _GRASP[t]),
                                                              dy=(-_GRASP[t], _GRASP[t])))
      for t in (*ITEMS, *TOOLS)),
    *(ControllerSpec(f"place-{t}", ("robot", t, "contraption"), ParamSpace.of(px=(-2.0, 2.0), py=(-1.5, 1.5)))
      for t in ITEMS),
    *(ControllerSpec(f"put-down-{t}", ("robot", t), ParamSpace.of(x=(0.0, TABLE_W), y=(0.0, TABLE_H)))
      for t in TOOLS),
    *(ControllerSpec(f"fasten-{i}", ("robot", TOOL_FOR[i], i, "contraption"),
                     ParamSpace.of(dx=(-0.5, 0.5), dy=(-0.5, 0.5))) for i in ITEMS),
)

FITS = predicate("fits", "screwdriver", "screw", kind=PredicateKind.STATIC)
GOALS = tuple(predicate(f"{i}-fastened", i, "contraption", kind=PredicateKind.GOAL) for i in ITEMS)


# -- geometry ----------------------------------------------------------------------------------
TOOL_COLOURS: dict[str, tuple[int, int, int]] = {
    "contraption": (150, 110, 70), "bolt": (90, 90, 200), "screw": (60, 150, 60), "nail": (120, 120, 120),
    "wrench": (200, 80, 60), "screwdriver": (220, 170, 40), "hammer": (110, 60, 140), "robot": (30, 30, 30)}


def shape_rects(kind: str, width: float = 0.0) -> tuple[Rect, ...]:
    """Rectangles of an object in its own frame. For tools the first rectangle is the handle."""
    if kind == "robot":
        return (Rect(0.0, 0.0, 0.3, 0.3),)
    if kind == "bolt":
        return (Rect(0.0, 0.2, 0.56, 0.32), Rect(0.0, -0.25, 0.22, 0.6))
    if kind == "screw":  # head width = the tip width of the screwdriver that fits
        return (Rect(0.0, 0.3, width, 0.14), Rect(0.0, -0.1, 0.12, 0.66))
    if kind == "nail":
        return (Rect(0.0, 0.4, 0.3, 0.08), Rect(0.0, -0.06, 0.06, 0.84))
    if kind == "wrench":
        return (Rect(0.0, -0.3, 0.2, 1.4), Rect(-0.26, 0.6, 0.16, 0.4), Rect(0.26, 0.6, 0.16, 0.4),
                Rect(0.0, 0.46, 0.68, 0.14))
    if kind == "screwdriver":  # handle on top, shaft of the tip width below
        return (Rect(0.0, 0.5, 0.6, 0.8), Rect(0.0, -0.45, width, 1.1))
    if kind == "hammer":
        return (Rect(0.0, -0.2, 0.18, 1.5), Rect(0.0, 0.7, 0.9, 0.34))
    if kind == "contraption":
        return (Rect(0.0, 0.0, BOARD_W, BOARD_H),)
    raise ValueError(f"no shape for {kind}")


def outline_points(rects: Sequence[Rect], n: int = N_POINTS) -> np.ndarray:
    """``n`` points on the outline of a union of rectangles (object frame), deterministic."""
    pts: list[np.ndarray] = []
    for r in rects:
        corners = np.array([*r.corners(), r.corners()[0]])
        for a, b in pairwise(corners):
            k = max(2, int(np.ceil(np.linalg.norm(b - a) / 0.02)))
            t = np.linspace(0.0, 1.0, k, endpoint=False)[:, None]
            pts.append(a + t * (b - a))
    p = np.concatenate(pts)
    p = p[~_inside_any(rects, p)]
    # outline corners always belong to the set (so extents such as a tip width are exact)
    corners = np.array([c for r in rects for c in r.corners()])
    corners = np.unique(corners[~_inside_any(rects, corners)].round(6), axis=0)[: n // 2]
    idx = np.linspace(0, len(p) - 1, n - len(corners)).round().astype(int)
    return np.concatenate([corners, p[idx]])


def _inside_any(rects: Sequence[Rect], points: np.ndarray) -> np.ndarray:
    """Which points lie strictly inside one of the rectangles (more than 1e-6 from its sides)."""
    inside = np.zeros(len(points), bool)
    for r in rects:
        inside |= ((np.abs(points[:, 0] - r.cx) < r.width / 2 - 1e-6)
                   & (np.abs(points[:, 1] - r.cy) < r.height / 2 - 1e-6))
    return inside


def _world_rects(rects: Iterable[Rect], x: float, y: float) -> list[Rect]:
    """An object's rectangles at pose ``(x, y)``."""
    return [r.shifted(x, y) for r in rects]


def _space_of(rects_by_obj: Mapping[str, Sequence[Rect]]) -> pymunk.Space:
    """A static pymunk space holding the given objects' rectangles."""
    return static_space(chain.from_iterable(rects_by_obj.values()))


# -- point-set readers (what the given classifiers use) -------------------------------------
def head_width(points: np.ndarray) -> float:
    """Widest extent of a screw's outline: its head."""
    return float(points[:, 0].max() - points[:, 0].min())


def tip_width(points: np.ndarray) -> float:
    """Width of a screwdriver's outline near its lowest point: its tip."""
    low = points[:, 1] <= points[:, 1].min() + 0.1
    return float(points[low, 0].max() - points[low, 0].min())


def _inside_board(state: State, item: Object, board: Object) -> bool:
    """The item's outline lies within the board's (read from the point sets)."""
    return Rect.bounding(state.points[board.name]).contains(Rect.bounding(state.points[item.name]), tol=1e-4)


def _fits(state: State, objs: tuple[Object, ...]) -> bool:
    sd, screw = objs
    return abs(tip_width(state.points[sd.name]) - head_width(state.points[screw.name])) < FIT_TOL


def _fastened(state: State, objs: tuple[Object, ...]) -> bool:
    item, board = objs
    return state.get(item, "fastened") > 0.5 and _inside_board(state, item, board)


def _placed(state: State, objs: tuple[Object, ...]) -> bool:
    item, board = objs
    return state.get(item, "held") < 0.5 and _inside_board(state, item, board)


class ToolsEnv(Env):
    name = "tools"

    def __init__(self) -> None:
        self.types = TYPES
        self.controllers = CONTROLLERS
        self.given_predicates = (FITS, *GOALS)

    # -- method's view ------------------------------------------------------------------------
    def classifiers(self) -> Mapping[str, Classifier]:
        return {"fits": _fits, **{g.name: _fastened for g in GOALS}}

    # -- goal-shift families (evaluation) ------------------------------------------------------
    def task_families(self) -> list[TaskFamily]:
        """The generic families and ``one-board``: the standard goal atoms with every item on one
        board (``docs/evaluation.md``)."""
        from .families import TaskFamily, with_goal

        def one_board(split: str, rng: np.random.Generator) -> EnvTask:
            t = self.sample_task(split, rng)
            boards = [o.name for o in t.objects if o.type == "contraption"]
            board = boards[int(rng.integers(len(boards)))]
            return with_goal(t, [(g[0], g[1], board) for g in t.goal], "one-board")

        return [*super().task_families(),
                TaskFamily("one-board", "test init; goal: every item fastened to one random board", one_board)]

    def side_effects(self, init: State, final: State) -> list[str]:
        """An item left loose on a board: seated there but not fastened (only when it was not so at
        the start). A seated item can never be picked again, so it stays in the way on that board
        and can only ever be fastened there. Nothing else can go wrong: fastened items never move
        or come loose, and items and tools are only let go inside a board or the table."""
        out: list[str] = []
        boards = final.objects_of_type("contraption")
        for o in final.objects:
            if o.type not in ITEMS:
                continue
            for b in boards:
                if (_placed(final, (o, b)) and final.get(o, "fastened") < 0.5
                        and not (_placed(init, (o, b)) and init.get(o, "fastened") < 0.5)):
                    out.append(f"{o.name} loose on {b.name}")
        return out

    # -- tasks --------------------------------------------------------------------------------
    def sample_task(self, split: str, rng: np.random.Generator) -> EnvTask:
        if split == "train":
            n_items, n_boards = 2, 2
        elif split == "test":
            n_items, n_boards = int(rng.integers(2, 4)), 3
        else:
            raise ValueError(f"tools has splits train and test, not {split!r}")
        tips = rng.choice(len(TIP_WIDTHS), size=2, replace=False)
        kinds = [str(k) for k in rng.choice(ITEMS, size=n_items)]
        objects: list[Object] = [Object("robot", ("robot",))]
        widths: dict[str, float] = {}
        counts: dict[str, int] = {}
        for k in kinds:
            counts[k] = counts.get(k, 0) + 1
            name = f"{k}{counts[k]}"
            objects.append(Object(name, (k,)))
            if k == "screw":
                widths[name] = TIP_WIDTHS[int(tips[rng.integers(2)])]
        tools = [("wrench1", "wrench"), ("screwdriver1", "screwdriver"), ("screwdriver2", "screwdriver"),
                 ("hammer1", "hammer")]
        widths["screwdriver1"], widths["screwdriver2"] = TIP_WIDTHS[int(tips[0])], TIP_WIDTHS[int(tips[1])]
        objects += [Object(n, (t,)) for n, t in tools]
        boards = [Object(f"board{i + 1}", ("contraption",)) for i in range(n_boards)]
        objects += boards

        rects = {o.name: shape_rects(o.type, widths.get(o.name, 0.0)) for o in objects}
        poses: dict[str, tuple[float, float]] = {}
        slot = TABLE_W / n_boards
        for i, b in enumerate(boards):
            poses[b.name] = (slot * (i + 0.5), BOARD_Y)
        placed: dict[str, list[Rect]] = {}
        for o in objects:
            if o.type in (*ITEMS, *TOOLS):
                poses[o.name] = self._free_spot(rects[o.name], placed, rng)
                placed[o.name] = _world_rects(rects[o.name], *poses[o.name])
        poses["robot"] = (TABLE_W / 2, 0.5)
        feats: dict[str, list[float]] = {}
        for o in objects:
            x, y = poses[o.name]
            feats[o.name] = {"robot": [x, y, 1.0], "contraption": [x, y]}.get(
                o.type, [x, y, 0.0, 0.0] if o.type in ITEMS else [x, y, 0.0])
        state = self._make_state(tuple(objects), feats, rects)
        goal = tuple((f"{o.type}-fastened", o.name, boards[int(rng.integers(n_boards))].name)
                     for o in objects if o.type in ITEMS)
        return EnvTask(self.name, split, tuple(objects), state, goal,
                       name=f"tools-{split}-{n_items}items-{n_boards}boards")

    @staticmethod
    def _free_spot(rects: Sequence[Rect], placed: Mapping[str, Sequence[Rect]],
                   rng: np.random.Generator) -> tuple[float, float]:
        space = _space_of(placed)
        for _ in range(500):
            x, y = float(rng.uniform(1.0, TABLE_W - 1.0)), float(rng.uniform(1.4, 7.2))
            if is_clear(space, _world_rects(rects, x, y), 0.3):
                return x, y
        raise RuntimeError("tools: could not find free table space for an object")

    def _make_state(self, objects: tuple[Object, ...], feats: Mapping[str, Sequence[float]],
                    rects: Mapping[str, tuple[Rect, ...]]) -> State:
        names = {t.name: t.feature_names for t in self.types}
        points = {}
        for o in objects:
            f = feats[o.name]
            points[o.name] = outline_points(rects[o.name]) + np.array([f[0], f[1]])
        return State(objects, {k: np.asarray(v) for k, v in feats.items()}, names, points,
                     hidden={"rects": dict(rects)})

    # -- physics ------------------------------------------------------------------------------
    def controller_handlers(self) -> Mapping[str, ControllerHandler]:
        """One handler per kind of controller; the typed variants (``pick-bolt``, ``pick-wrench``, ...)
        share it."""
        return {**{f"pick-{t}": self._pick for t in (*ITEMS, *TOOLS)},
                **{f"place-{i}": self._place for i in ITEMS},
                **{f"put-down-{t}": self._put_down for t in TOOLS},
                **{f"fasten-{i}": self._fasten for i in ITEMS}}

    def _rects(self, state: State, name: str) -> tuple[Rect, ...]:
        return state.hidden["rects"][name]

    def _resting(self, state: State, exclude: str) -> dict[str, list[Rect]]:
        """World rectangles of every object lying on the table or a board (not the robot/held)."""
        out = {}
        for o in state.objects:
            if o.name == exclude or o.type == "robot":
                continue
            if o.type != "contraption" and state.get(o, "held") > 0.5:
                continue
            out[o.name] = _world_rects(self._rects(state, o.name), state.get(o, "x"), state.get(o, "y"))
        return out

    def _moved(self, state: State, updates: Mapping[str, Mapping[str, float]]) -> State:
        """Apply feature updates and move point sets with their objects."""
        new = state.with_features(updates)
        points = dict(state.points)
        for name in updates:
            dx = new.get(name, "x") - state.get(name, "x")
            dy = new.get(name, "y") - state.get(name, "y")
            if dx or dy:
                points[name] = state.points[name] + np.array([dx, dy], np.float32)
        return replace(new, points=points)

    def _held(self, state: State) -> Object | None:
        for o in state.objects:
            if o.type in (*ITEMS, *TOOLS) and state.get(o, "held") > 0.5:
                return o
        return None

    def _pick(self, state: State, robot: Object, obj: Object, dx: float, dy: float) -> State:
        if state.get(robot, "hand_empty") < 0.5:
            return state
        if obj.type in ITEMS and (state.get(obj, "fastened") > 0.5 or any(
                _inside_board(state, obj, b) for b in state.objects_of_type("contraption"))):
            return state
        rects = self._rects(state, obj.name)
        if not any(r.contains_point(dx, dy, margin=0.02) for r in (rects[:1] if obj.type in TOOLS else rects)):
            return state
        gx, gy = state.get(obj, "x") + dx, state.get(obj, "y") + dy
        return self._moved(state, {robot.name: {"x": gx, "y": gy, "hand_empty": 0.0},
                                   obj.name: {"held": 1.0}})

    def _release(self, state: State, robot: Object, obj: Object, x: float, y: float,
                 board: Rect | None) -> State:
        """Put the held ``obj`` at pose (x, y) if it lies inside ``board`` (or the table) and is clear."""
        if state.get(obj, "held") < 0.5:
            return state
        rects = _world_rects(self._rects(state, obj.name), x, y)
        area = board or TABLE
        if not all(area.contains(r) for r in rects):
            return state
        space = _space_of(self._resting(state, obj.name)) if board is None else self._board_space(state, obj)
        if not is_clear(space, rects, GAP / 2):
            return state
        rx = state.get(robot, "x") + x - state.get(obj, "x")
        ry = state.get(robot, "y") + y - state.get(obj, "y")
        return self._moved(state, {robot.name: {"x": rx, "y": ry, "hand_empty": 1.0},
                                   obj.name: {"x": x, "y": y, "held": 0.0}})

    def _board_space(self, state: State, obj: Object) -> pymunk.Space:
        """Everything resting except the boards themselves (items may lie on boards)."""
        rest = self._resting(state, obj.name)
        return _space_of({k: v for k, v in rest.items() if state.obj(k).type != "contraption"})

    def _place(self, state: State, robot: Object, item: Object, board: Object, px: float, py: float) -> State:
        bx, by = state.get(board, "x"), state.get(board, "y")
        board_rect = self._rects(state, board.name)[0].shifted(bx, by)
        return self._release(state, robot, item, bx + px, by + py, board_rect)

    def _put_down(self, state: State, robot: Object, tool: Object, x: float, y: float) -> State:
        return self._release(state, robot, tool, x, y, None)

    def _fasten(self, state: State, robot: Object, tool: Object, item: Object, board: Object,
                dx: float, dy: float) -> State:
        if state.get(tool, "held") < 0.5 or state.get(item, "fastened") > 0.5:
            return state
        if not _placed(state, (item, board)):
            return state
        if item.type == "screw" and not _fits(state, (tool, item)):
            return state
        if abs(dx) > FASTEN_TOL or abs(dy) > FASTEN_TOL:
            return state
        # the robot brings the tool tip (lowest point of the tool) to the item
        tip_y = min(r.y0 for r in self._rects(state, tool.name))
        tx, ty = state.get(item, "x") + dx, state.get(item, "y") + dy - tip_y
        rx = state.get(robot, "x") + tx - state.get(tool, "x")
        ry = state.get(robot, "y") + ty - state.get(tool, "y")
        return self._moved(state, {robot.name: {"x": rx, "y": ry}, tool.name: {"x": tx, "y": ty},
                                   item.name: {"fastened": 1.0}})

    # -- pictures -----------------------------------------------------------------------------
    def render(self, state: State, scale: int = 30) -> Image.Image:
        return self._draw(state, scale)[0]

    def figure_scene(self, state: State) -> SceneFigure:
        """The table drawn larger for a figure, a label per object (fastened items say so), a legend."""
        from .render import Label, LegendEntry, SceneFigure

        img, boxes = self._draw(state, 40)
        order = {"contraption": 2, "robot": 1}
        labels = []
        for o in sorted(state.objects, key=lambda o: (order.get(o.type, 0), o.name)):
            text = o.name
            if o.type in ITEMS and state.get(o, "fastened") > 0.5:
                text += " (fastened)"
            labels.append(Label(text, boxes[o.name], background=o.type == "contraption"))
        present = {o.type for o in state.objects}
        legend = [LegendEntry(t, c, None if t == "robot" else (20, 20, 20)) for t, c in TOOL_COLOURS.items()
                  if t in present]
        legend.append(LegendEntry("fastened", (250, 250, 250), (20, 20, 20), "circle"))
        return SceneFigure(img, labels, legend)

    def _draw(self, state: State, scale: int) -> tuple[Image.Image, dict[str, tuple[int, int, int, int]]]:
        """The plain table picture at ``scale`` px per unit, and each object's pixel box."""
        img = Image.new("RGB", (int(TABLE_W * scale), int(TABLE_H * scale)), (235, 228, 214))
        draw = ImageDraw.Draw(img)
        order = sorted(state.objects, key=lambda o: (o.type != "contraption", o.type == "robot",
                                                     o.type in TOOLS and state.get(o, "held") > 0.5))
        boxes: dict[str, tuple[int, int, int, int]] = {}
        for o in order:
            x, y = state.get(o, "x"), state.get(o, "y")
            rects = state.hidden.get("rects", {}).get(o.name)
            fill = TOOL_COLOURS[o.type]
            if rects is None:  # an observed state: draw the point set
                pts = state.points[o.name]
                for px, py in pts:
                    draw.ellipse([px * scale - 2, (TABLE_H - py) * scale - 2,
                                  px * scale + 2, (TABLE_H - py) * scale + 2], fill=fill)
                xs, ys = pts[:, 0] * scale, (TABLE_H - pts[:, 1]) * scale
                boxes[o.name] = (int(xs.min()) - 2, int(ys.min()) - 2, int(xs.max()) + 3, int(ys.max()) + 3)
                continue
            drawn = []
            for r in _world_rects(rects, x, y):
                box = [r.x0 * scale, (TABLE_H - r.cy - r.height / 2) * scale,
                       r.x1 * scale, (TABLE_H - r.cy + r.height / 2) * scale]
                draw.rectangle(box, fill=fill, outline=(20, 20, 20) if o.type != "robot" else None)
                drawn.append(box)
            boxes[o.name] = (int(min(b[0] for b in drawn)), int(min(b[1] for b in drawn)),
                             int(max(b[2] for b in drawn)) + 1, int(max(b[3] for b in drawn)) + 1)
            if o.type in ITEMS and state.get(o, "fastened") > 0.5:
                sx, sy = x * scale, (TABLE_H - y) * scale
                draw.ellipse([sx - 4, sy - 4, sx + 4, sy + 4], fill=(250, 250, 250))
        return img, boxes

    # -- oracle -------------------------------------------------------------------------------
    def oracle(self) -> Oracle:
        cls: dict[str, Classifier] = dict(self.classifiers())
        cls["hand-empty"] = feature_flag("hand_empty")
        for t in (*ITEMS, *TOOLS):
            cls[f"holding-{t}"] = feature_flag("held", 1)
        for i in ITEMS:
            cls[f"{i}-placed"] = _placed
        samplers: dict[str, Sampler] = {}
        for t in (*ITEMS, *TOOLS):
            samplers[f"pick-{t}"] = self._sample_pick
        for i in ITEMS:
            samplers[f"place-{i}"] = self._sample_place
            samplers[f"fasten-{i}"] = _sample_fasten
        for t in TOOLS:
            samplers[f"put-down-{t}"] = self._sample_put_down
        return Oracle(self.oracle_pddl_path, cls, samplers)

    def _sample_pick(self, state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
        obj = objs[1]
        rects = self._rects(state, obj.name)
        r = rects[0] if obj.type in TOOLS else rects[int(rng.integers(len(rects)))]
        return np.array([r.cx + rng.uniform(-0.4, 0.4) * r.width, r.cy + rng.uniform(-0.4, 0.4) * r.height])

    def _sample_place(self, state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
        item, board = objs[1], objs[2]
        space = self._board_space(state, item)
        bx, by = state.get(board, "x"), state.get(board, "y")
        rects = self._rects(state, item.name)
        # the pose offsets from the board's lower-left corner that keep every rectangle on the board
        x0 = max(r.width / 2 - r.cx for r in rects)
        x1 = min(BOARD_W - r.width / 2 - r.cx for r in rects)
        y0 = max(r.height / 2 - r.cy for r in rects)
        y1 = min(BOARD_H - r.height / 2 - r.cy for r in rects)
        px = py = 0.0
        for _ in range(50):
            px = float(rng.uniform(x0 + 0.02, x1 - 0.02)) - BOARD_W / 2
            py = float(rng.uniform(y0 + 0.02, y1 - 0.02)) - BOARD_H / 2
            if is_clear(space, _world_rects(rects, bx + px, by + py), GAP / 2):
                break
        return np.array([px, py])

    def _sample_put_down(self, state: State, objs: tuple[Object, ...],
                         rng: np.random.Generator) -> np.ndarray:
        rects = self._rects(state, objs[1].name)
        try:
            return np.array(self._free_spot(rects, self._resting(state, objs[1].name), rng))
        except RuntimeError:
            return np.array([TABLE_W / 2, 4.0])


def _sample_fasten(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-0.8 * FASTEN_TOL, 0.8 * FASTEN_TOL, size=2)


def make_env(**kwargs: Any) -> ToolsEnv:
    return ToolsEnv(**kwargs)
