"""Satellites: line of sight, calibration, chemicals and readings in simulation."""

from __future__ import annotations

from functools import partial

import numpy as np
from env_scripts import holds, run

from envs2d.base import state_from_dicts
from envs2d.satellites import ORACLE_CLASSIFIERS, SatellitesEnv
from unipred_pddl.data import State
from unipred_pddl.logic import Object

ENV = SatellitesEnv()
_run = partial(run, ENV)
OBJS = (Object("sat0", ("satellite",)), Object("sat1", ("satellite",)), Object("tgt0", ("target",)),
        Object("tgt1", ("target",)))


def _sat(x: float, y: float, inst: str, shoots: str = "", calib: int = 0) -> dict[str, float]:
    return {"x": x, "y": y, "theta": 0.0, "cos_theta": 1.0, "sin_theta": 0.0, "id": 0.0,
            "has_camera": float(inst == "camera"),
            "has_infrared": float(inst == "infrared"), "has_geiger": float(inst == "geiger"),
            "shoots_x": float("x" in shoots), "shoots_y": float("y" in shoots), "calib_id": float(calib),
            "calibrated": 0.0}


def _tgt(x: float, y: float, i: int) -> dict[str, float]:
    return {"x": x, "y": y, "id": float(i), "has_chem_x": 0.0, "has_chem_y": 0.0, "camera_read": 0.0,
            "infrared_read": 0.0, "geiger_read": 0.0}


def _scene() -> State:
    w = {"sat0": _sat(1.0, 1.0, "camera", "x", calib=1), "sat1": _sat(8.0, 8.0, "geiger"),
         "tgt0": _tgt(5.0, 5.0, 0), "tgt1": _tgt(2.0, 8.0, 1)}
    return state_from_dicts(OBJS, w, ENV.feature_names)


def _sees(s: State, a: str, b: str) -> bool:
    return holds(ORACLE_CLASSIFIERS, s, "sees", a, b)


def test_view_needs_range_and_clear_line_of_sight() -> None:
    s = _scene()
    near = _run(s, ("move-to", ("sat0", "tgt0"), (5.0, 3.0)))
    assert _sees(near, "sat0", "tgt0")
    far = _run(s, ("move-to", ("sat0", "tgt0"), (5.0, 0.5)))  # 4.5 away: out of range
    assert not _sees(far, "sat0", "tgt0")
    # sat1 parks between sat0 and tgt0: sat0 loses its view
    blocked = _run(near, ("move-to", ("sat1", "tgt1"), (5.0, 4.0)))
    assert not _sees(blocked, "sat0", "tgt0")


def test_a_taken_spot_is_not_reached() -> None:
    s = _scene()
    moved = _run(s, ("move-to", ("sat0", "tgt1"), (5.0, 5.0)))  # onto tgt0
    assert np.hypot(moved.get("sat0", "x") - 5.0, moved.get("sat0", "y") - 5.0) > 0.6


def test_readings_need_calibration_and_chemicals() -> None:
    s = _run(_scene(), ("move-to", ("sat0", "tgt0"), (5.0, 3.0)))
    no_cal = _run(s, ("shoot-chem-x", ("sat0", "tgt0"), ()), ("take-camera-reading", ("sat0", "tgt0"), ()))
    assert no_cal.get("tgt0", "camera_read") == 0.0 and no_cal.get("tgt0", "has_chem_x") == 1.0
    wrong_cal = _run(s, ("calibrate", ("sat0", "tgt0"), ()))  # tgt1 is sat0's calibration target
    assert wrong_cal.get("sat0", "calibrated") == 0.0
    cal = _run(s, ("move-to", ("sat0", "tgt1"), (2.0, 6.0)), ("calibrate", ("sat0", "tgt1"), ()),
               ("move-to", ("sat0", "tgt0"), (5.0, 3.0)))
    assert cal.get("sat0", "calibrated") == 1.0
    no_chem = _run(cal, ("take-camera-reading", ("sat0", "tgt0"), ()))
    assert no_chem.get("tgt0", "camera_read") == 0.0
    done = _run(cal, ("shoot-chem-x", ("sat0", "tgt0"), ()), ("take-camera-reading", ("sat0", "tgt0"), ()))
    assert done.get("tgt0", "camera_read") == 1.0
    wrong_inst = _run(done, ("take-geiger-reading", ("sat0", "tgt0"), ()))
    assert wrong_inst.get("tgt0", "geiger_read") == 0.0


def test_splits() -> None:
    for split, n in (("train", 2), ("test", 3)):
        for k in range(10):
            t = ENV.sample_task(split, np.random.default_rng([4, k]))
            assert len(t.init.objects_of_type("satellite")) == n == len(t.init.objects_of_type("target"))
            assert len(t.goal) == n and all(g[0].endswith("-reading") for g in t.goal)
