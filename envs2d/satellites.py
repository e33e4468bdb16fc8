"""Satellites (SE2): satellites move about, calibrate their instrument and take readings of targets.

Each satellite carries one instrument (camera, infrared or geiger) and may shoot chemical X
and/or Y. Camera readings need chemical X on the target, infrared readings chemical Y, geiger
readings none. A reading needs the instrument calibrated, which needs seeing the satellite's own
calibration target (one of the targets). Seeing needs the target within view range, in front,
with a clear line of sight: other satellites and targets block it.

Physics (pymunk) where it matters: ``move-to(s, t; x, y)`` flies the satellite to (x, y) — or, when that spot
is taken by another body, to the last free point on the straight way there — and turns to face
``t``. The parameters are where to go: a position out of range, too close, or with the view
blocked leaves the target unseen, and a position in another satellite's line of sight blocks that
one's view. The other controllers have no parameters; they act only when the satellite sees the
target.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from functools import partial
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from unipred_pddl.data import ControllerSpec, ParamSpace, State
from unipred_pddl.logic import Object, PredicateKind, Type

from .base import Classifier, ControllerHandler, EnvTask, InPlaceEnv, Oracle, Sampler, feature_flag, predicate
from .geometry import Rect
from .world import FeatureDicts, World, feature_dicts, state_from_dicts

if TYPE_CHECKING:
    from PIL import Image

    from .families import TaskFamily
    from .render import Canvas, SceneFigure

WORLD = 10.0
SAT_R, TGT_R = 0.35, 0.3
VIEW_MIN, VIEW_MAX, FOV = 0.8, 3.0, 0.12
INSTRUMENTS = ("camera", "infrared", "geiger")
NEEDS = {"camera": "x", "infrared": "y", "geiger": None}

SAT = Type("satellite", ("object",), ("x", "y", "theta", "cos_theta", "sin_theta", "id", "has_camera",
                                      "has_infrared", "has_geiger", "shoots_x", "shoots_y", "calib_id",
                                      "calibrated"))
TGT = Type("target", ("object",), ("x", "y", "id", "has_chem_x", "has_chem_y", "camera_read",
                                   "infrared_read", "geiger_read"))

S, G = PredicateKind.STATIC, PredicateKind.GOAL
GIVEN = (
    predicate("camera-reading", "target", kind=G), predicate("infrared-reading", "target", kind=G),
    predicate("geiger-reading", "target", kind=G),
    predicate("has-camera", "satellite", kind=S), predicate("has-infrared", "satellite", kind=S),
    predicate("has-geiger", "satellite", kind=S), predicate("shoots-chem-x", "satellite", kind=S),
    predicate("shoots-chem-y", "satellite", kind=S),
    predicate("calibration-target", "satellite", "target", kind=S),
)

ST = ("satellite", "target")
CONTROLLERS = (
    ControllerSpec("move-to", ST, ParamSpace.of(x=(0.0, WORLD), y=(0.0, WORLD)), ("?s", "?t")),
    ControllerSpec("calibrate", ST, ParamSpace(), ("?s", "?t")),
    ControllerSpec("shoot-chem-x", ST, ParamSpace(), ("?s", "?t")),
    ControllerSpec("shoot-chem-y", ST, ParamSpace(), ("?s", "?t")),
    ControllerSpec("take-camera-reading", ST, ParamSpace(), ("?s", "?t")),
    ControllerSpec("take-infrared-reading", ST, ParamSpace(), ("?s", "?t")),
    ControllerSpec("take-geiger-reading", ST, ParamSpace(), ("?s", "?t")),
)

def _possible_readings(w: FeatureDicts) -> list[str]:
    """The instruments some satellite carries whose chemical (if any) some satellite shoots: the
    reading kinds a task of this world can ask for."""
    sats = [s for s, v in w.items() if "theta" in v]
    return [k for k in INSTRUMENTS if any(w[s][f"has_{k}"] > 0.5 for s in sats)
            and (NEEDS[k] is None or any(w[s][f"shoots_{NEEDS[k]}"] > 0.5 for s in sats))]


def _seg_hits_circle(a: np.ndarray, b: np.ndarray, c: np.ndarray, r: float) -> bool:
    ab = b - a
    t = float(np.clip(np.dot(c - a, ab) / max(np.dot(ab, ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(a + t * ab - c)) < r


def _sees(w: FeatureDicts, s: str, t: str) -> bool:
    sv, tv = w[s], w[t]
    a, b = np.array([sv["x"], sv["y"]]), np.array([tv["x"], tv["y"]])
    d = float(np.linalg.norm(b - a))
    if not VIEW_MIN <= d <= VIEW_MAX:
        return False
    heading = np.arctan2(b[1] - a[1], b[0] - a[0])
    if abs((heading - sv["theta"] + np.pi) % (2 * np.pi) - np.pi) > FOV:
        return False
    for o, v in w.items():
        if o in (s, t):
            continue
        r = SAT_R if "theta" in v else TGT_R
        if _seg_hits_circle(a, b, np.array([v["x"], v["y"]]), r):
            return False
    return True


class SatellitesEnv(InPlaceEnv):
    name: ClassVar[str] = "satellites"
    types = (SAT, TGT)
    controllers = CONTROLLERS
    given_predicates = GIVEN

    def classifiers(self) -> Mapping[str, Classifier]:
        return GIVEN_CLASSIFIERS

    # -- tasks ----------------------------------------------------------------------------------
    def sample_task(self, split: str, rng: np.random.Generator) -> EnvTask:
        if split == "train":
            n_sat, n_tgt = 2, 2
        elif split == "test":
            n_sat, n_tgt = 3, 3
        else:
            raise ValueError(f"unknown split {split!r} (expected 'train' or 'test')")
        sats = [f"sat{i}" for i in range(n_sat)]
        tgts = [f"tgt{i}" for i in range(n_tgt)]
        objects = (*(Object(s, ("satellite",)) for s in sats), *(Object(t, ("target",)) for t in tgts))
        while True:
            pts: list[np.ndarray] = []
            for _ in range(n_sat + n_tgt):
                while True:
                    p = rng.uniform(1.0, WORLD - 1.0, 2)
                    if all(np.linalg.norm(p - q) > 1.6 for q in pts):
                        break
                pts.append(p)
            w: FeatureDicts = {}
            for i, t in enumerate(tgts):
                p = pts[n_sat + i]
                w[t] = {"x": float(p[0]), "y": float(p[1]), "id": float(i), "has_chem_x": 0.0,
                        "has_chem_y": 0.0, "camera_read": 0.0, "infrared_read": 0.0, "geiger_read": 0.0}
            for i, s in enumerate(sats):
                inst = INSTRUMENTS[int(rng.integers(3))]
                th = float(rng.uniform(-np.pi, np.pi))
                w[s] = {"x": float(pts[i][0]), "y": float(pts[i][1]), "theta": th, "cos_theta": float(np.cos(th)),
                        "sin_theta": float(np.sin(th)),
                        "id": float(i), **{f"has_{k}": float(k == inst) for k in INSTRUMENTS},
                        "shoots_x": float(rng.random() < 0.5), "shoots_y": float(rng.random() < 0.5),
                        "calib_id": float(rng.integers(n_tgt)), "calibrated": 0.0}
            possible = _possible_readings(w)
            if not possible:
                continue
            goal = tuple((f"{possible[int(rng.integers(len(possible)))]}-reading", t) for t in tgts)
            if len({g[0] for g in goal}) > 1 or rng.random() < 0.5:
                break
        state = state_from_dicts(objects, w, self.feature_names)
        return EnvTask(self.name, split, objects, state, goal, f"{split}-{n_sat}sat-{n_tgt}tgt")

    # -- goal-shift families and side effects (evaluation) ---------------------------------------
    def task_families(self) -> list[TaskFamily]:
        """The generic families, one reading kind only, every kind of reading on one target, and the
        satellites calibrated from the start (``docs/evaluation.md``)."""
        from .families import TaskFamily, with_goal

        def one_instrument(split: str, rng: np.random.Generator) -> EnvTask:
            t = self.sample_task(split, rng)
            kinds = sorted({g[0] for g in t.goal})
            kind = kinds[int(rng.integers(len(kinds)))]
            return with_goal(t, [g for g in t.goal if g[0] == kind], "one-instrument")

        def every_reading_one_target(split: str, rng: np.random.Generator) -> EnvTask:
            # resampled until two kinds are possible: with one kind the family is one-goal-atom
            for _ in range(100):
                t = self.sample_task(split, rng)
                kinds = _possible_readings(feature_dicts(t.init))
                if len(kinds) >= 2:
                    tgts = [o.name for o in t.objects if o.type == "target"]
                    tgt = tgts[int(rng.integers(len(tgts)))]
                    return with_goal(t, [(f"{k}-reading", tgt) for k in kinds], "every-reading-one-target")
            raise RuntimeError("satellites family every-reading-one-target: no task with two reading kinds")

        def start_calibrated(split: str, rng: np.random.Generator) -> EnvTask:
            t = self.sample_task(split, rng)
            init = t.init.with_features({o.name: {"calibrated": 1.0} for o in t.objects if o.type == "satellite"})
            return with_goal(replace(t, init=init), t.goal, "start-calibrated")

        return [*super().task_families(),
                TaskFamily("one-instrument", "a standard task; its goal: the standard readings of one kind "
                           "(camera, infrared or geiger) only", one_instrument),
                TaskFamily("every-reading-one-target", "a standard init where two or more kinds of reading are "
                           "possible; goal: every possible kind of reading of one random target",
                           every_reading_one_target),
                TaskFamily("start-calibrated", "a standard task with every satellite calibrated at the start",
                           start_calibrated)]

    def side_effects(self, init: State, final: State) -> list[str]:
        """None: no controller undoes a reading, a calibration or a chemical, nothing collides
        (``move-to`` stops short of other bodies) and satellites stay within the world (``move-to``
        clips the destination), so every state an episode reaches is one some task may want."""
        return []

    # -- transition -----------------------------------------------------------------------------
    def controller_handlers(self) -> Mapping[str, ControllerHandler]:
        """Handlers change a ``World`` in place; all but ``move-to`` act only while the satellite sees the target."""
        return {"move-to": self._move_to, "calibrate": self._calibrate,
                **{f"shoot-chem-{k}": partial(self._shoot, chemical=k) for k in ("x", "y")},
                **{f"take-{k}-reading": partial(self._take_reading, instrument=k) for k in INSTRUMENTS}}

    def _move_to(self, world: World, sat: Object, target: Object, x: float, y: float) -> None:
        w = world.values
        sv, tv = w[sat.name], w[target.name]
        self._fly(w, sat.name, float(x), float(y))
        sv["theta"] = float(np.arctan2(tv["y"] - sv["y"], tv["x"] - sv["x"]))
        sv["cos_theta"], sv["sin_theta"] = float(np.cos(sv["theta"])), float(np.sin(sv["theta"]))

    @staticmethod
    def _calibrate(world: World, sat: Object, target: Object) -> None:
        sv, tv = world.values[sat.name], world.values[target.name]
        if _sees(world.values, sat.name, target.name) and round(sv["calib_id"]) == round(tv["id"]):
            sv["calibrated"] = 1.0

    @staticmethod
    def _shoot(world: World, sat: Object, target: Object, *, chemical: str) -> None:
        if _sees(world.values, sat.name, target.name) and world.values[sat.name][f"shoots_{chemical}"] > 0.5:
            world.values[target.name][f"has_chem_{chemical}"] = 1.0

    @staticmethod
    def _take_reading(world: World, sat: Object, target: Object, *, instrument: str) -> None:
        """A reading needs the instrument, calibration and the chemical the instrument needs (if any)."""
        sv, tv = world.values[sat.name], world.values[target.name]
        need = NEEDS[instrument]
        if (_sees(world.values, sat.name, target.name) and sv[f"has_{instrument}"] > 0.5 and sv["calibrated"] > 0.5
                and (need is None or tv[f"has_chem_{need}"] > 0.5)):
            tv[f"{instrument}_read"] = 1.0

    @staticmethod
    def _fly(w: FeatureDicts, s: str, x: float, y: float) -> None:
        """Fly to (x, y) (satellites pass each other at different altitudes); a destination that
        overlaps another body is not reached: the satellite stops at the last free point of the
        straight path there (pymunk point queries)."""
        import pymunk

        space = pymunk.Space()
        for o, v in w.items():
            if o == s:
                continue
            space.add(pymunk.Circle(space.static_body, SAT_R if "theta" in v else TGT_R, (v["x"], v["y"])))
        start = np.array([w[s]["x"], w[s]["y"]])
        end = np.clip(np.array([x, y]), 0.0, WORLD)
        length = float(np.linalg.norm(end - start))
        n = max(1, int(np.ceil(length / 0.05)))
        for k in range(n, -1, -1):
            p = start + (end - start) * (k / n)
            hit = space.point_query_nearest((float(p[0]), float(p[1])), SAT_R, pymunk.ShapeFilter())
            if hit is None or hit.distance >= SAT_R:
                break
        w[s]["x"], w[s]["y"] = float(p[0]), float(p[1])

    def render(self, state: State) -> Image.Image:
        return _draw(state, 360).image

    def figure_scene(self, state: State) -> SceneFigure:
        """The scene drawn larger, each object labelled with its name and state, and a legend.

        A target's label lists its chemicals and readings (``t1 X; read C``), a satellite's what it
        shoots and whether it is calibrated (``s0 X,Y calibrated``)."""
        from .render import Label, LegendEntry, SceneFigure

        cv = _draw(state, 640)
        w = feature_dicts(state)
        labels = []
        target_by_id = {round(w[t.name]["id"]): t.name for t in state.objects_of_type("target")}
        for o in state.objects_of_type("satellite"):
            v = w[o.name]
            chem = ",".join(c.upper() for c in ("x", "y") if v[f"shoots_{c}"] > 0.5)
            calib = target_by_id.get(round(v["calib_id"]), "?")
            text = " ".join(p for p in (o.name, f"shoots {chem}" if chem else "", f"calib {calib}",
                                        "(calibrated)" if v["calibrated"] > 0.5 else "") if p)
            reach = 2 * max(SAT_R, 0.6)  # the heading line sticks out of the disc: keep it clear
            labels.append(Label(text, cv.bbox_px(Rect(v["x"], v["y"], reach, reach)), (30, 30, 90)))
        for o in state.objects_of_type("target"):
            v = w[o.name]
            chem = ",".join(c.upper() for c in ("x", "y") if v[f"has_chem_{c}"] > 0.5)
            reads = ",".join(k[0].upper() for k in INSTRUMENTS if v[f"{k}_read"] > 0.5)
            text = o.name + (f" chem {chem}" if chem else "") + (f"; read {reads}" if reads else "")
            labels.append(Label(text, cv.bbox_px(Rect(v["x"], v["y"], 2 * TGT_R, 2 * TGT_R))))
        legend = [LegendEntry(f"satellite with {k}", c, shape="circle") for k, c in INST_COLOURS.items()]
        legend += [LegendEntry("calibrated (white ring)", (15, 18, 40), (255, 255, 255), "ring"),
                   LegendEntry("heading", (220, 220, 220), shape="line"),
                   LegendEntry("target: no chemical", (150, 150, 150), shape="circle"),
                   LegendEntry("chem X", (250, 150, 150), shape="circle"),
                   LegendEntry("chem Y", (150, 150, 250), shape="circle"),
                   LegendEntry("X and Y", (250, 150, 250), shape="circle")]
        note = "readings: C camera, I infrared, G geiger"
        return SceneFigure(cv.image, labels, legend, note)

    def oracle(self) -> Oracle:
        return Oracle(self.oracle_pddl_path, ORACLE_CLASSIFIERS, ORACLE_SAMPLERS)


INST_COLOURS = {"camera": (250, 220, 60), "infrared": (240, 90, 60), "geiger": (90, 230, 120)}


def _draw(state: State, width: int) -> Canvas:
    """The plain scene: targets (coloured by their chemicals), satellites (by instrument) and headings."""
    from .render import Canvas

    cv = Canvas(Rect.from_corners(0.0, 0.0, WORLD, WORLD), width, (15, 18, 40))
    w = feature_dicts(state)
    for o in state.objects_of_type("target"):
        v = w[o.name]
        col = (150 + 100 * int(v["has_chem_x"] > 0.5), 150, 150 + 100 * int(v["has_chem_y"] > 0.5))
        cv.circle(v["x"], v["y"], TGT_R, col, (255, 255, 255))
    for o in state.objects_of_type("satellite"):
        v = w[o.name]
        inst = next(k for k in INSTRUMENTS if v[f"has_{k}"] > 0.5)
        cv.circle(v["x"], v["y"], SAT_R, INST_COLOURS[inst], (255, 255, 255) if v["calibrated"] > 0.5 else None,
                  max(2, round(cv.scale * 0.05)))
        hx, hy = v["x"] + 0.6 * np.cos(v["theta"]), v["y"] + 0.6 * np.sin(v["theta"])
        cv.line([(v["x"], v["y"]), (hx, hy)], (220, 220, 220), 0.06)
    return cv


def _cls_calib(state: State, objs: tuple[Object, ...]) -> bool:
    return round(state.get(objs[0], "calib_id")) == round(state.get(objs[1], "id"))


GIVEN_CLASSIFIERS: Mapping[str, Classifier] = {
    "camera-reading": feature_flag("camera_read"), "infrared-reading": feature_flag("infrared_read"),
    "geiger-reading": feature_flag("geiger_read"), "has-camera": feature_flag("has_camera"),
    "has-infrared": feature_flag("has_infrared"), "has-geiger": feature_flag("has_geiger"),
    "shoots-chem-x": feature_flag("shoots_x"), "shoots-chem-y": feature_flag("shoots_y"),
    "calibration-target": _cls_calib,
}


def _ocls_sees(state: State, objs: tuple[Object, ...]) -> bool:
    return _sees(feature_dicts(state), objs[0].name, objs[1].name)


ORACLE_CLASSIFIERS: Mapping[str, Classifier] = {
    **GIVEN_CLASSIFIERS, "sees": _ocls_sees, "calibrated": feature_flag("calibrated"),
    "has-chem-x": feature_flag("has_chem_x"), "has-chem-y": feature_flag("has_chem_y"),
}


def _s_move(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    """A spot in view of the target, reachable in a straight line, not blocking anyone's view."""
    w = feature_dicts(state)
    s, t = objs[0].name, objs[1].name
    seen = {(a, b) for a in w if "theta" in w[a] and a != s for b in w if "theta" not in w[b] and _sees(w, a, b)}
    last = np.array([w[t]["x"], w[t]["y"]])
    for _ in range(300):
        d, ang = rng.uniform(1.2, 2.6), rng.uniform(-np.pi, np.pi)
        p = np.array([w[t]["x"] + d * np.cos(ang), w[t]["y"] + d * np.sin(ang)])
        if not np.all((p > 0.4) & (p < WORLD - 0.4)):
            continue
        last = p
        trial = {k: dict(v) for k, v in w.items()}
        SatellitesEnv._fly(trial, s, float(p[0]), float(p[1]))
        if np.hypot(trial[s]["x"] - p[0], trial[s]["y"] - p[1]) > 1e-6:
            continue
        trial[s]["theta"] = float(np.arctan2(w[t]["y"] - p[1], w[t]["x"] - p[0]))
        others = [o for o in w if "theta" not in w[o] and o != t]
        if (_sees(trial, s, t) and all(_sees(trial, a, b) for a, b in seen)
                and not any(_sees(trial, s, o) for o in others)):
            return p
    return last


def _s_none(state: State, objs: tuple[Object, ...], rng: np.random.Generator) -> np.ndarray:
    return np.zeros(0)


ORACLE_SAMPLERS: Mapping[str, Sampler] = {
    "move-to": _s_move, **{c.name: _s_none for c in CONTROLLERS if c.name != "move-to"},
}
