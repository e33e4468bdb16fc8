"""Dataset round trip and located errors for malformed datasets."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from unipred_pddl.data import (
    Action,
    ControllerSpec,
    Dataset,
    DatasetFormatError,
    ParamSpace,
    State,
    Trajectory,
    load_dataset,
)
from unipred_pddl.logic import Object, Type

TYPES = (Type("robot", ("object",), ("x", "y", "grip")), Type("toy", ("object",), ("x", "y")))
FN = {t.name: t.feature_names for t in TYPES}
OBJS = (Object("r", ("robot",)), Object("a", ("toy",)), Object("b", ("toy",)))


def _state(rng: np.random.Generator, with_extras: bool) -> State:
    feats = {"r": rng.normal(size=3), "a": rng.normal(size=2), "b": rng.normal(size=2)}
    if not with_extras:
        return State(OBJS, feats, FN)
    return State(OBJS, feats, FN, points={"a": rng.normal(size=(5, 2))},
                 crops={"b": rng.integers(0, 255, (4, 4, 3), dtype=np.uint8)},
                 image=rng.integers(0, 255, (8, 8, 3), dtype=np.uint8), hidden={"secret": 1})


def _dataset(with_extras: bool = True) -> Dataset:
    rng = np.random.default_rng(3)
    trajs = []
    for k in range(3):
        states = [_state(rng, with_extras) for _ in range(k + 2)]
        acts = [Action.make("move", [OBJS[0], OBJS[1]], rng.normal(size=2)) for _ in range(k + 1)]
        trajs.append(Trajectory(OBJS, states, acts, (("near", "r", "a"),), {"seed": k}))
    ctrl = ControllerSpec("move", ("robot", "toy"), ParamSpace.of(dx=(-1, 1), dy=(-2, 2)))
    return Dataset("toy-domain", TYPES, trajs, (ctrl,), {"note": "test"})


def test_saving_a_trajectory_with_images_on_some_states_only_names_it(tmp_path: Path) -> None:
    ds = _dataset()
    tr = ds.trajectories[1]
    ds.trajectories[1] = replace(tr, states=(replace(tr.states[0], image=None), *tr.states[1:]))
    with pytest.raises(ValueError, match=r"trajectory 1: 2 of 3 states have an image"):
        ds.save(tmp_path / "d")


def test_round_trip_is_exact(tmp_path: Path) -> None:
    ds = _dataset()
    ds.save(tmp_path / "d")
    back = load_dataset(tmp_path / "d")
    assert back.domain == "toy-domain"
    assert back.feature_names == ds.feature_names
    assert back.controllers == ds.controllers
    assert back.meta == {"note": "test"}
    assert len(back) == 3 and back.num_transitions == 1 + 2 + 3
    for t0, t1 in zip(ds, back, strict=True):
        assert t1.goal == t0.goal and t1.actions == t0.actions and dict(t1.meta) == dict(t0.meta)
        assert [repr(o) for o in t1.objects] == [repr(o) for o in t0.objects]
        for s0, s1 in zip(t0.states, t1.states, strict=True):
            assert s1.equal(s0)
            assert not s1.hidden  # simulator-only information never reaches disk


def test_saving_is_byte_reproducible(tmp_path: Path) -> None:
    import zipfile

    _dataset().save(tmp_path / "a")
    _dataset().save(tmp_path / "b")
    for f in sorted((tmp_path / "a").iterdir()):
        assert f.read_bytes() == (tmp_path / "b" / f.name).read_bytes()
    with zipfile.ZipFile(tmp_path / "a" / "traj_00000.npz") as z:  # no wall-clock time inside
        assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}


def test_type_matrix_is_batched(tmp_path: Path) -> None:
    ds = _dataset(with_extras=False)
    s = ds.trajectories[0].states[0]
    m = s.matrix("toy")
    assert m.shape == (2, 2) and m.dtype == np.float32
    assert np.array_equal(m[1], s.vector("b"))
    assert s.get("r", "grip") == pytest.approx(float(s.vector("r")[2]))


def test_states_and_trajectories_pickle() -> None:
    import copy
    import pickle

    tr = _dataset().trajectories[1]
    back = pickle.loads(pickle.dumps(tr))
    assert all(a.equal(b) for a, b in zip(tr.states, back.states, strict=True))
    assert back.states[0].hidden["secret"] == 1 and back.actions == tr.actions
    assert copy.deepcopy(tr.states[0]).equal(tr.states[0])


def test_state_rejects_wrong_feature_count() -> None:
    with pytest.raises(ValueError, match="object a: 3 features"):
        State(OBJS, {"r": np.zeros(3), "a": np.zeros(3), "b": np.zeros(2)}, FN)


def _corrupt_manifest(folder: Path, edit) -> None:
    m = json.loads((folder / "manifest.json").read_text())
    edit(m)
    (folder / "manifest.json").write_text(json.dumps(m))


@pytest.mark.parametrize(
    ("edit", "fld"),
    [
        (lambda m: m.update(format_version=99), "format_version"),
        (lambda m: m.pop("types"), "types"),
        (lambda m: m["trajectories"][1]["actions"][0].update(params=["x"]),
         "trajectories[1].actions[0].params"),
        (lambda m: m["trajectories"][0]["objects"].__setitem__(0, ["r", "ghost"]),
         "trajectories[0].objects[0]"),
        (lambda m: m["trajectories"][2]["actions"][0].update(objects=["r", "zz"]),
         "trajectories[2].actions[0].objects"),
        (lambda m: m["trajectories"][0].update(file="nope.npz"), "trajectories[0].file"),
        (lambda m: m["trajectories"][0]["actions"][0].update(controller="fly"),
         "trajectories[0].actions[0].controller"),
        (lambda m: m["trajectories"][1]["actions"][1].update(objects=["r", "r"]), "trajectories[1].actions[1].objects"),
        (lambda m: m["trajectories"][2]["actions"][2].update(params=[1.0]), "trajectories[2].actions[2].params"),
    ],
)
def test_malformed_manifest_names_file_and_field(tmp_path: Path, edit, fld: str) -> None:
    _dataset().save(tmp_path / "d")
    _corrupt_manifest(tmp_path / "d", edit)
    with pytest.raises(DatasetFormatError) as ei:
        load_dataset(tmp_path / "d")
    assert ei.value.field == fld
    assert "manifest.json" in str(ei.value) and fld in str(ei.value)


def test_wrong_array_shape_names_npz_and_key(tmp_path: Path) -> None:
    _dataset().save(tmp_path / "d")
    np.savez(tmp_path / "d" / "traj_00001.npz", **{"features/robot": np.zeros((3, 1, 2), np.float32),
                                                    "features/toy": np.zeros((3, 2, 2), np.float32)})
    with pytest.raises(DatasetFormatError) as ei:
        load_dataset(tmp_path / "d")
    assert ei.value.field == "features/robot" and "traj_00001.npz" in ei.value.file
    assert "expected (3, 1, 3)" in str(ei.value)


def test_missing_and_broken_manifest(tmp_path: Path) -> None:
    with pytest.raises(DatasetFormatError, match=r"no manifest\.json"):
        load_dataset(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(DatasetFormatError, match="not valid JSON"):
        load_dataset(tmp_path)
