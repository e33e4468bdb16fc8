"""Packing: put every item into a box; each box has a movable divider and two regions (image states).

Seen from above. A box's interior is split by its divider into a left and a right region that hold
at most one item each. Region widths are *not* features: a box shows only its pose and where its
divider stands on its rail (``divider_offset``, from the box's centre along x), and item sizes are
not features either; both are visible in the rendered top-down image
(``observe`` adds a 64x64 crop per box and item, 10 px per unit, centred on the object's pose, so
sizes keep their scale). Sizes live in ``State.hidden`` for the simulator.

A region is *wide* (at least 1.5 units: takes any item, items are 1.0-1.4 wide) or *narrow* (under
0.95 units: takes none); a box of interior width 3.2-5.6 has at most one narrow region, and sliding
its divider while it is empty (``widen-left`` pushes it right, ``widen-right`` left) can always make
both wide. Physics (pymunk BB queries) decides every placement: the item
must lie inside the interior, on the named side of the divider and clear of the divider and of
other items; the divider must stay inside and clear of items. An infeasible action changes nothing.

Train: 2 boxes, 2-3 items, all on the table. Test: 3 boxes, 4-6 items (as many as the boxes can
take), and sometimes an item already packed, so plans are longer and more coupled.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np
from PIL import Image, ImageDraw

from unipred_pddl.data import ControllerSpec, ParamSpace, State
from unipred_pddl.logic import Object, PredicateKind, Type

from .base import Classifier, ControllerHandler, Env, EnvTask, Oracle, Sampler, feature_flag, predicate
from .geometry import Rect, is_clear, static_space

if TYPE_CHECKING:
    from .families import TaskFamily
    from .render import SceneFigure

TABLE_W, TABLE_H = 24.0, 10.0
BOX_Y = 7.3
WALL = 0.1
DIVIDER = 0.1
WIDE = 1.5  # a region at least this wide takes any item
NARROW = 0.95  # a region narrower than this takes none
ITEM_W = (1.0, 1.4)
ITEM_D = (0.6, 1.1)
BOX_W = (3.2, 5.6)
BOX_D = (1.3, 1.7)
GAP = 0.02
PX_PER_UNIT = 10
CROP = 64

TYPES: tuple[Type, ...] = (
    Type("robot", feature_names=("x", "y", "hand_empty")),
    Type("box", feature_names=("x", "y", "divider_offset")),
    Type("item", feature_names=("x", "y", "held")),
)

CONTROLLERS: tuple[ControllerSpec, ...] = (
    ControllerSpec("pick", ("robot", "item"), ParamSpace.of(dx=(-0.8, 0.8), dy=(-0.8, 0.8))),
    ControllerSpec("place-left", ("robot", "item", "box"), ParamSpace.of(dx=(0.0, 3.0), dy=(-0.8, 0.8))),
    ControllerSpec("place-right", ("robot", "item", "box"), ParamSpace.of(dx=(0.0, 3.0), dy=(-0.8, 0.8))),
    # slide the divider along its rail to ``offset`` (from the box's centre): widen-left pushes it
    # right, widen-right pushes it left; a push the other way, or a divider that would leave the
    # box or hit an item, changes nothing
    ControllerSpec("widen-left", ("robot", "box"), ParamSpace.of(offset=(-2.8, 2.8))),
    ControllerSpec("widen-right", ("robot", "box"), ParamSpace.of(offset=(-2.8, 2.8))),
)

PACKED = predicate("packed", "item", kind=PredicateKind.GOAL)

_COLOURS = ((200, 60, 60), (60, 130, 200), (70, 170, 80), (220, 160, 40), (150, 80, 170), (40, 170, 170),
            (230, 110, 160), (120, 100, 60))


# -- given classifier (reads features only) -------------------------------------------------
def _packed(state: State, objs: tuple[Object, ...]) -> bool:
    """Not in the hand and resting in a box's footprint (boxes stand far apart in one row)."""
    item = objs[0]
    if state.get(item, "held") > 0.5:
        return False
    x, y = state.get(item, "x"), state.get(item, "y")
    return any(abs(x - state.get(b, "x")) <= BOX_W[1] / 2 and abs(y - state.get(b, "y")) <= BOX_D[1] / 2
               for b in state.objects_of_type("box"))


class PackingEnv(Env):
    name = "packing"
    demo_random_ties = True  # else left regions first, and widen-right rarely (Env.demo_random_ties)

    def __init__(self) -> None:
        self.types = TYPES
        self.controllers = CONTROLLERS
        self.given_predicates = (PACKED,)

    def classifiers(self) -> Mapping[str, Classifier]:
        return {"packed": _packed}

    # -- geometry from the simulator's copy ---------------------------------------------------
    @staticmethod
    def _size(state: State, name: str) -> tuple[float, float]:
        w, d = state.hidden["size"][name]
        return float(w), float(d)

    def _interior(self, state: State, box: Object) -> Rect:
        w, d = self._size(state, box.name)
        return Rect(state.get(box, "x"), state.get(box, "y"), w, d)

    def _divider_rect(self, state: State, box: Object, x: float | None = None) -> Rect:
        """The divider, at its own x or at ``x``: a thin wall across the whole interior."""
        interior = self._interior(state, box)
        return Rect(self._divider_x(state, box) if x is None else x, interior.cy, DIVIDER, interior.height)

    @staticmethod
    def _divider_x(state: State, box: Object) -> float:
        """The divider's x in the world: the box's x plus the divider's offset along its rail."""
        return state.get(box, "x") + state.get(box, "divider_offset")

    def _item_rect(self, state: State, item: Object, x: float | None = None, y: float | None = None) -> Rect:
        w, d = self._size(state, item.name)
        return Rect(state.get(item, "x") if x is None else x, state.get(item, "y") if y is None else y, w, d)

    def region_widths(self, state: State, box: Object) -> tuple[float, float]:
        return _region_widths(self._interior(state, box), self._divider_x(state, box))

    def _items_in(self, state: State, box: Object) -> list[Object]:
        interior = self._interior(state, box)
        return [i for i in state.objects_of_type("item") if state.get(i, "held") < 0.5
                and interior.contains_point(state.get(i, "x"), state.get(i, "y"))]

    def _box_of(self, state: State, item: Object) -> Object | None:
        for b in state.objects_of_type("box"):
            if item in self._items_in(state, b):
                return b
        return None

    # -- tasks --------------------------------------------------------------------------------
    def sample_task(self, split: str, rng: np.random.Generator) -> EnvTask:
        if split not in ("train", "test"):
            raise ValueError(f"packing has splits train and test, not {split!r}")
        for _ in range(1000):
            task = self._try_task(split, rng)
            if task is not None:
                return task
        raise RuntimeError("packing: could not sample a feasible task")

    def _try_task(self, split: str, rng: np.random.Generator, *, n_items: int | None = None,
                  n_prepacked: int | None = None, narrow_boxes: bool = False) -> EnvTask | None:
        """One draw of a task of ``split``, or None when it does not fit. The keywords are for the
        task families: a fixed number of items or of pre-packed items, every box with a narrow
        region (``narrow_boxes``); without them the draws are those of the standard tasks."""
        n_boxes = 2 if split == "train" else 3
        if n_items is None:
            # train leans to 3 items so that demonstrations often need a divider move
            n_items = (2 if rng.random() < 0.3 else 3) if split == "train" else int(rng.integers(4, 7))
        if n_prepacked is None:
            n_prepacked = int(rng.integers(0, 2)) if split == "test" else 0
        boxes = [Object(f"box{i + 1}", ("box",)) for i in range(n_boxes)]
        items = [Object(f"item{i + 1}", ("item",)) for i in range(n_items)]
        robot = Object("robot", ("robot",))
        size: dict[str, tuple[float, float]] = {}
        feats: dict[str, list[float]] = {"robot": [TABLE_W / 2, 4.8, 1.0]}
        slot = TABLE_W / n_boxes
        capacity = 0
        for i, b in enumerate(boxes):
            w, d = float(rng.uniform(*BOX_W)), float(rng.uniform(*BOX_D))
            size[b.name] = (w, d)
            x = slot * (i + 0.5)
            # 0 both wide, 1 left narrow, 2 right narrow
            mode = 1 + int(rng.integers(2)) if narrow_boxes else int(rng.choice(3, p=(0.2, 0.4, 0.4)))
            if mode == 0:
                reach = w / 2 - DIVIDER / 2 - WIDE - 0.05
                div = x + float(rng.uniform(-reach, reach))
            else:
                narrow = float(rng.uniform(0.5, 0.9))
                off = w / 2 - DIVIDER / 2 - narrow
                div = x - off if mode == 1 else x + off
            feats[b.name] = [x, BOX_Y, div - x]
        for it in items:
            size[it.name] = (float(rng.uniform(*ITEM_W)), float(rng.uniform(*ITEM_D)))
        # pre-packed items (test): into a wide region of a random box, against its outer wall
        packed_into: dict[str, tuple[str, str]] = {}
        for it in items[:n_prepacked]:
            b = boxes[int(rng.integers(n_boxes))]
            if any(v[0] == b.name for v in packed_into.values()):
                return None
            bx, by, off = feats[b.name]
            div = bx + off
            w, d = size[b.name]
            wide_sides = [s for s, width in zip(("left", "right"), _region_widths(Rect(bx, BOX_Y, w, d), div),
                                                strict=True) if width >= WIDE]
            side = wide_sides[int(rng.integers(len(wide_sides)))]
            iw, _ = size[it.name]
            ix = bx - w / 2 + iw / 2 + 0.05 if side == "left" else bx + w / 2 - iw / 2 - 0.05
            feats[it.name] = [ix, by, 0.0]
            packed_into[it.name] = (b.name, side)
        for b in boxes:
            bx, _, off = feats[b.name]
            div = bx + off
            sides = [s for bn, s in packed_into.values() if bn == b.name]
            wl, wr = _region_widths(Rect(bx, BOX_Y, *size[b.name]), div)
            if not sides:
                capacity += 2
            else:
                capacity += int((wr if sides[0] == "left" else wl) >= WIDE)
        if n_items - n_prepacked > capacity:
            return None
        # the rest lie on the table, in a row, apart from each other
        loose = items[n_prepacked:]
        xs = self._row_positions([size[i.name][0] for i in loose], rng)
        if xs is None:
            return None
        for it, x in zip(loose, xs, strict=True):
            feats[it.name] = [x, float(rng.uniform(1.3, 2.8)), 0.0]
        objects = (robot, *boxes, *items)
        colour = {it.name: _COLOURS[int(k) % len(_COLOURS)]
                  for it, k in zip(items, rng.permutation(len(_COLOURS))[:n_items], strict=True)}
        state = State(objects, {k: np.asarray(v) for k, v in feats.items()},
                      {t.name: t.feature_names for t in self.types}, hidden={"size": size, "colour": colour})
        goal = tuple(("packed", it.name) for it in items)
        return EnvTask(self.name, split, objects, state, goal,
                       name=f"packing-{split}-{n_boxes}boxes-{n_items}items",
                       meta={"prepacked": n_prepacked})

    # -- goal-shift families and side effects (evaluation) ---------------------------------------
    def task_families(self) -> list[TaskFamily]:
        """The generic families (``one-goal-atom`` is one item packed) and three initial-state shifts
        with the standard goal: an item in the hand, an item already packed, dividers that must move
        (``docs/evaluation.md``). ``packed`` is unary, so no goal recombines items and boxes."""
        from .families import TaskFamily, with_goal

        def drawn(split: str, rng: np.random.Generator, family: str, **kw: Any) -> EnvTask:
            for _ in range(1000):
                task = self._try_task(split, rng, **kw)
                if task is not None:
                    return with_goal(task, task.goal, family)
            raise RuntimeError(f"packing family {family}: could not sample a feasible task")

        def start_holding(split: str, rng: np.random.Generator) -> EnvTask:
            # resampled until the rest still fits once the held item is placed: a divider moves
            # only with the hand empty and nothing puts an item back on the table
            for _ in range(100):
                t = self.sample_task(split, rng)
                if self._room_after_placing_one(t.init):
                    break
            else:
                raise RuntimeError("packing family start-holding: no task with room for a held item")
            loose = [o for o in t.init.objects_of_type("item") if self._box_of(t.init, o) is None]
            item = loose[int(rng.integers(len(loose)))]
            # as after a pick at the item's centre: the hand over the item, the item where it lay
            init = t.init.with_features({"robot": {"x": t.init.get(item, "x"), "y": t.init.get(item, "y"),
                                                   "hand_empty": 0.0}, item.name: {"held": 1.0}})
            return with_goal(replace(t, init=init), t.goal, "start-holding")

        def start_one_packed(split: str, rng: np.random.Generator) -> EnvTask:
            return drawn(split, rng, "start-one-packed", n_prepacked=1)

        def dividers_to_move(split: str, rng: np.random.Generator) -> EnvTask:
            n_boxes = 2 if split == "train" else 3
            # more items than wide regions: at least one divider has to move
            n_items = int(rng.integers(n_boxes + 1, 2 * n_boxes + 1))
            return drawn(split, rng, "dividers-to-move", n_items=n_items, n_prepacked=0, narrow_boxes=True)

        return [*super().task_families(),
                TaskFamily("start-holding", "a standard task with one item (off the boxes) in the robot's hand "
                           "at the start, where the other items still fit once it is placed", start_holding),
                TaskFamily("start-one-packed", "exactly one item already packed at the start (train has none, "
                           "test none or one); standard goal", start_one_packed),
                TaskFamily("dividers-to-move", "every box with one narrow region and more items than wide "
                           "regions, none packed: at least one divider must move; standard goal",
                           dividers_to_move)]

    def _room_after_placing_one(self, state: State) -> bool:
        """Whether one loose item can be placed now (no divider moved) so that every other loose item
        still fits, moving dividers of empty boxes as needed. A box takes at most one item per region
        and its divider moves only while it is empty."""
        takes: dict[str, int] = {}  # how many more items each box can take
        options: list[tuple[str, int]] = []  # (box, what it still takes after one item put in now)
        for b in state.objects_of_type("box"):
            widths = self.region_widths(state, b)
            inside = self._items_in(state, b)
            if not inside:
                takes[b.name] = 2
                options += [(b.name, int(other >= WIDE)) for here, other in (widths, widths[::-1]) if here >= WIDE]
            else:
                left = state.get(inside[0], "x") < self._divider_x(state, b)
                free_wide = widths[1 if left else 0] >= WIDE and len(inside) == 1
                takes[b.name] = int(free_wide)
                if free_wide:
                    options.append((b.name, 0))
        loose = sum(self._box_of(state, i) is None for i in state.objects_of_type("item"))
        total = sum(takes.values())
        return any(total - takes[b] + after + 1 >= loose for b, after in options)

    def side_effects(self, init: State, final: State) -> list[str]:
        """Two items in one region of a box (a region holds one item; placing does not check that the
        region is empty, so two small items fit side by side in a wide one, and a divider moved past
        an item puts it beside another), each only when that region did not hold two at the start.
        Nothing else can go wrong: packed items cannot be picked, an item is only ever let go inside
        a box and nothing pushes items on the table."""
        out: list[str] = []
        for b in final.objects_of_type("box"):
            before, after = self._crowded_sides(init, b), self._crowded_sides(final, b)
            out += [f"two items in the {side} region of {b.name}" for side in after if side not in before]
        return out

    def _crowded_sides(self, state: State, box: Object) -> list[str]:
        """The sides of ``box``'s divider with more than one item."""
        div = self._divider_x(state, box)
        xs = [state.get(i, "x") for i in self._items_in(state, box)]
        return [side for side, n in (("left", sum(x < div for x in xs)), ("right", sum(x >= div for x in xs)))
                if n > 1]

    @staticmethod
    def _row_positions(widths: Sequence[float], rng: np.random.Generator) -> list[float] | None:
        free = TABLE_W - 1.0 - sum(widths) - 0.4 * len(widths)
        if free < 0:
            return None
        cuts = np.sort(rng.uniform(0, free, size=len(widths)))
        xs, x = [], 0.5
        prev = 0.0
        for w, c in zip(widths, cuts, strict=True):
            x += (c - prev) + 0.2
            xs.append(x + w / 2)
            x += w + 0.2
            prev = c
        return xs

    # -- physics ------------------------------------------------------------------------------
    def controller_handlers(self) -> Mapping[str, ControllerHandler]:
        return {"pick": self._pick, "place-left": partial(self._place, left=True),
                "place-right": partial(self._place, left=False),
                "widen-left": partial(self._move_divider, left=True),
                "widen-right": partial(self._move_divider, left=False)}

    def _pick(self, state: State, robot: Object, item: Object, dx: float, dy: float) -> State:
        if state.get(robot, "hand_empty") < 0.5 or self._box_of(state, item) is not None:
            return state  # packed items stay where they are
        w, d = self._size(state, item.name)
        if abs(dx) > w / 2 - 0.05 or abs(dy) > d / 2 - 0.05:
            return state
        gx, gy = state.get(item, "x") + dx, state.get(item, "y") + dy
        return state.with_features({robot.name: {"x": gx, "y": gy, "hand_empty": 0.0},
                                    item.name: {"held": 1.0}})

    def _place(self, state: State, robot: Object, item: Object, box: Object, dx: float, dy: float, *,
               left: bool) -> State:
        """Put the held item ``dx`` left (or right) of the divider, ``dy`` off the box's middle."""
        if state.get(item, "held") < 0.5:
            return state
        div = self._divider_x(state, box)
        x = div - dx if left else div + dx
        y = state.get(box, "y") + dy
        r = self._item_rect(state, item, x, y)
        if not self._interior(state, box).contains(r):
            return state
        others = [self._item_rect(state, i) for i in self._items_in(state, box)]
        if not is_clear(static_space([self._divider_rect(state, box), *others]), [r], GAP / 2):
            return state
        rx = state.get(robot, "x") + x - state.get(item, "x")
        ry = state.get(robot, "y") + y - state.get(item, "y")
        return state.with_features({robot.name: {"x": rx, "y": ry, "hand_empty": 1.0},
                                    item.name: {"x": x, "y": y, "held": 0.0}})

    def _move_divider(self, state: State, robot: Object, box: Object, offset: float, *, left: bool) -> State:
        """Slide the divider to ``offset``: rightwards (the left region grows) or leftwards."""
        if state.get(robot, "hand_empty") < 0.5:
            return state
        if (offset <= state.get(box, "divider_offset")) if left else (offset >= state.get(box, "divider_offset")):
            return state
        x = state.get(box, "x") + offset
        r = self._divider_rect(state, box, x)
        if not self._interior(state, box).contains(r):
            return state
        if not is_clear(static_space([self._item_rect(state, i) for i in self._items_in(state, box)]), [r], GAP / 2):
            return state
        return state.with_features({robot.name: {"x": x, "y": state.get(box, "y")},
                                    box.name: {"divider_offset": offset}})

    # -- observation and pictures -------------------------------------------------------------
    def observe(self, state: State) -> State:
        """No sizes; instead a fixed-scale crop around every box and item. The crops are
        self-filtered: the robot's own body is left out of them, as a robot's perception removes
        its own links from camera images and point clouds (its hand position is a feature). With
        the robot drawn, its ring at the start pose lies in the middle box's crop of the test
        scenes (3 boxes) and in no box crop of the train ones (2), and flipped that box's learned
        region atoms when the robot left."""
        pad = CROP // 2
        scene = np.asarray(self.render(state, pad=pad, robot=False))
        crops = {}
        for o in state.objects:
            if o.type == "robot":
                continue
            cx = round(state.get(o, "x") * PX_PER_UNIT) + pad
            cy = round((TABLE_H - state.get(o, "y")) * PX_PER_UNIT) + pad
            crops[o.name] = scene[cy - pad:cy + pad, cx - pad:cx + pad]
        return replace(state, hidden={}, crops=crops)

    def render(self, state: State, pad: int = 0, scale: int = PX_PER_UNIT, robot: bool = True) -> Image.Image:
        """Top-down RGB scene; crops use the default scale (10 px per unit), ``scale`` is for viewing;
        ``robot=False`` leaves the robot out (the observed crops)."""
        if "size" not in state.hidden:
            raise ValueError("packing: render needs a simulator state (sizes are in State.hidden); an observed "
                             "state shows the scene only through its crops")
        s = scale
        img = Image.new("RGB", (int(TABLE_W * s) + 2 * pad, int(TABLE_H * s) + 2 * pad), (226, 220, 205))
        draw = ImageDraw.Draw(img)

        def box_px(r: Rect, grow: float = 0.0) -> list[float]:
            x0, y0, x1, y1 = r.bounds(grow)
            return [x0 * s + pad, (TABLE_H - y1) * s + pad, x1 * s + pad - 1, (TABLE_H - y0) * s + pad - 1]

        for b in state.objects_of_type("box"):
            interior = self._interior(state, b)
            draw.rectangle(box_px(interior, grow=WALL), fill=(90, 60, 30))
            draw.rectangle(box_px(interior), fill=(245, 240, 230))
            draw.rectangle(box_px(self._divider_rect(state, b)), fill=(40, 40, 40))
        items = sorted(state.objects_of_type("item"), key=lambda i: state.get(i, "held"))
        for it in items:
            colour = tuple(state.hidden.get("colour", {}).get(it.name, (200, 60, 60)))
            draw.rectangle(box_px(self._item_rect(state, it)), fill=colour, outline=(20, 20, 20))
        for r in state.objects_of_type("robot") if robot else ():
            x, y = state.get(r, "x"), state.get(r, "y")
            draw.ellipse(box_px(Rect(x, y, 0.3, 0.3)), outline=(0, 0, 0), width=2)
        return img

    def figure_scene(self, state: State, scale: int = 36) -> SceneFigure:
        """The scene at a readable ``scale`` with every item, box and region labelled (a region by its
        side, free width and whether it is wide or narrow) and a legend; a copy, never a crop."""
        from .render import Label, LegendEntry, SceneFigure

        img = self.render(state, scale=scale)

        def px(r: Rect) -> tuple[int, int, int, int]:
            x0, y0, x1, y1 = r.bounds()
            return (int(x0 * scale), int((TABLE_H - y1) * scale), int(np.ceil(x1 * scale)),
                    int(np.ceil((TABLE_H - y0) * scale)))

        labels = []
        for it in state.objects_of_type("item"):
            w, _ = self._size(state, it.name)
            labels.append(Label(f"{it.name} {w:.1f}", px(self._item_rect(state, it))))
        for r in state.objects_of_type("robot"):
            labels.append(Label(r.name, px(Rect(state.get(r, "x"), state.get(r, "y"), 0.3, 0.3))))
        for b in state.objects_of_type("box"):
            interior = self._interior(state, b)
            div = self._divider_x(state, b)
            for side, width in zip(("left", "right"), self.region_widths(state, b), strict=True):
                kind = "wide" if width >= WIDE else "narrow" if width < NARROW else "medium"
                x0 = interior.x0 if side == "left" else div + DIVIDER / 2
                region = Rect.from_corners(x0, interior.y0, x0 + max(width, 0.0), interior.y1)
                labels.append(Label(f"{side} {width:.1f} {kind}", px(region), (90, 60, 30), background=True))
            labels.append(Label(b.name, px(Rect.from_corners(*interior.bounds(WALL))), background=True))
        legend = [LegendEntry("box wall", (90, 60, 30)), LegendEntry("divider", (40, 40, 40)),
                  LegendEntry("item (name, width)", (200, 60, 60), (20, 20, 20)),
                  LegendEntry("robot", None, (0, 0, 0), "ring")]
        note = f"region: free width beside the divider; wide >= {WIDE} takes any item, narrow < {NARROW} none"
        return SceneFigure(img, labels, legend, note)

    # -- oracle -------------------------------------------------------------------------------
    def oracle(self) -> Oracle:
        def on_table(state: State, objs: tuple[Object, ...]) -> bool:
            return state.get(objs[0], "held") < 0.5 and self._box_of(state, objs[0]) is None

        def in_side(left: bool) -> Classifier:
            def holds(state: State, objs: tuple[Object, ...]) -> bool:
                item, box = objs
                if objs[0] not in self._items_in(state, box):
                    return False
                return (state.get(item, "x") < self._divider_x(state, box)) == left
            return holds

        def wide(left: bool) -> Classifier:
            def holds(state: State, objs: tuple[Object, ...]) -> bool:
                return self.region_widths(state, objs[0])[0 if left else 1] >= WIDE - 1e-6
            return holds

        cls: dict[str, Classifier] = {
            **self.classifiers(), "hand-empty": feature_flag("hand_empty"), "holding": feature_flag("held", 1),
            "on-table": on_table, "in-left": in_side(True), "in-right": in_side(False), "left-wide": wide(True),
            "right-wide": wide(False)}
        samplers: dict[str, Sampler] = {"pick": self._sample_pick, "place-left": self._sample_place(True),
                                        "place-right": self._sample_place(False),
                                        "widen-left": self._sample_divider,
                                        "widen-right": self._sample_divider}
        return Oracle(self.oracle_pddl_path, cls, samplers)

    def _sample_pick(self, state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
        w, d = self._size(state, objs[1].name)
        return np.array([rng.uniform(-0.3, 0.3) * w, rng.uniform(-0.3, 0.3) * d])

    def _sample_place(self, left: bool) -> Sampler:
        def sample(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
            item, box = objs[1], objs[2]
            w, d = self._size(state, item.name)
            interior = self._interior(state, box)
            room = _region_widths(interior, self._divider_x(state, box))[0 if left else 1]
            lo = DIVIDER / 2 + w / 2 + 0.03
            hi = max(lo, DIVIDER / 2 + room - w / 2 - 0.03)
            dy_max = max(0.0, (interior.y1 - interior.y0) / 2 - d / 2 - 0.03)
            return np.array([rng.uniform(lo, hi), rng.uniform(-dy_max, dy_max)])
        return sample

    def _sample_divider(self, state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
        w, _ = self._size(state, objs[1].name)
        reach = max(0.0, w / 2 - DIVIDER / 2 - WIDE - 0.03)
        return np.array([rng.uniform(-reach, reach)])


def _region_widths(interior: Rect, divider: float) -> tuple[float, float]:
    """Widths of the free space left and right of a divider at x ``divider`` in a box's interior."""
    return divider - DIVIDER / 2 - interior.x0, interior.x1 - divider - DIVIDER / 2


def make_env(**kwargs: Any) -> PackingEnv:
    return PackingEnv(**kwargs)
