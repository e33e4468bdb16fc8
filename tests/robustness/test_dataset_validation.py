"""validate_dataset names every broken part of a dataset before learning; dataset_hash identifies it.

Small datasets come from the simulated domains (two oracle demonstrations each); every test copies
one and breaks it in one way, then checks the exception type and that the message names the file
and the object (or field) at fault.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from envs2d import make_env
from envs2d.oracle import collect_demos
from unipred_pddl.data import (
    DatasetFormatError,
    DatasetValidationError,
    GivenDomain,
    dataset_hash,
    load_dataset,
    validate_dataset,
)
from unipred_pddl.data.dataset import MANIFEST, write_npz
from unipred_pddl.data.validate import MAX_LISTED, PARAM_TOLERANCE
from unipred_pddl.errors import InputError

Manifest = dict[str, Any]


@pytest.fixture(scope="module")
def sources(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One saved two-demonstration dataset per domain: features only, point sets, crops."""
    root = tmp_path_factory.mktemp("datasets")
    out = {}
    for name in ("table_clean", "tools", "table_clean_image"):
        ds, _ = collect_demos(make_env(name), "train", 2, 0)
        out[name] = ds.save(root / name)
    return out


@pytest.fixture(scope="module")
def given() -> dict[str, GivenDomain]:
    return {name: make_env(name).given_domain() for name in ("table_clean", "tools", "table_clean_image")}


def _copy(src: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(src, tmp_path / src.name))


def _manifest(folder: Path) -> Manifest:
    m: Manifest = json.loads((folder / MANIFEST).read_text())
    return m


def _edit_manifest(folder: Path, edit: Callable[[Manifest], None]) -> Path:
    m = _manifest(folder)
    edit(m)
    (folder / MANIFEST).write_text(json.dumps(m, indent=1))
    return folder / MANIFEST


def _edit_npz(path: Path, edit: Callable[[dict[str, np.ndarray]], None]) -> None:
    with np.load(path) as z:
        arrays = {k: z[k].copy() for k in z.files}
    edit(arrays)
    write_npz(path, arrays)


def _objects_of(m: Manifest, traj: int, type_name: str) -> list[str]:
    return [n for n, t in m["trajectories"][traj]["objects"] if t == type_name]


def _problem(folder: Path, given: GivenDomain | None = None) -> str:
    with pytest.raises(DatasetValidationError) as err:
        validate_dataset(folder, given)
    assert isinstance(err.value, DatasetFormatError) and isinstance(err.value, InputError)
    return str(err.value)


# -- valid datasets ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["table_clean", "tools", "table_clean_image"])
def test_a_saved_dataset_passes_with_counts_and_hash(name: str, sources: dict[str, Path],
                                                     given: dict[str, GivenDomain]) -> None:
    check = validate_dataset(sources[name], given[name])
    ds = load_dataset(sources[name])
    assert (check.domain, check.trajectories, check.transitions) == (name, 2, ds.num_transitions)
    assert check.states == ds.num_transitions + 2
    assert check.hash == dataset_hash(sources[name])
    assert set(check.controllers) == {c.name for c in ds.controllers}
    if name == "tools":
        assert "bolt" in check.point_types and not check.crop_types
    if name == "table_clean_image":
        assert check.crop_sizes["toy"] == (32, 32) and not check.point_types


# -- one broken part each ------------------------------------------------------------------------

def test_nan_in_one_object_names_file_trajectory_state_object_and_feature(
        sources: dict[str, Path], given: dict[str, GivenDomain], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)
    toy = _objects_of(_manifest(folder), 1, "toy")[1]
    feature = given["table_clean"].types[[t.name for t in given["table_clean"].types].index("toy")].feature_names[0]

    def poison(a: dict[str, np.ndarray]) -> None:
        a["features/toy"][3, 1, 0] = np.nan

    _edit_npz(folder / "traj_00001.npz", poison)
    msg = _problem(folder, given["table_clean"])
    assert str(folder / "traj_00001.npz") in msg and "features/toy" in msg
    assert f"trajectory 1, state 3, object {toy}, feature '{feature}' is nan" in msg


def test_a_missing_crop_for_one_object_names_the_object(sources: dict[str, Path], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean_image"], tmp_path)
    toy = _objects_of(_manifest(folder), 0, "toy")[0]
    _edit_npz(folder / "traj_00000.npz", lambda a: a.pop(f"crops/{toy}"))
    msg = _problem(folder)
    assert f"{folder / 'traj_00000.npz'}: field 'crops/{toy}'" in msg and f"object {toy} has no crop" in msg


def test_crops_of_one_type_in_two_sizes_are_named(sources: dict[str, Path], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean_image"], tmp_path)
    toy = _objects_of(_manifest(folder), 1, "toy")[0]

    def shrink(a: dict[str, np.ndarray]) -> None:
        a[f"crops/{toy}"] = np.ascontiguousarray(a[f"crops/{toy}"][:, :16, :16])

    _edit_npz(folder / "traj_00001.npz", shrink)
    msg = _problem(folder)
    assert "crops of type toy must share one size" in msg and "16x16" in msg
    assert f"object {toy} in {folder / 'traj_00001.npz'}" in msg


def test_a_point_set_of_the_wrong_shape_names_file_and_object(sources: dict[str, Path], tmp_path: Path) -> None:
    folder = _copy(sources["tools"], tmp_path)
    bolt = _objects_of(_manifest(folder), 0, "bolt")[0]

    def as_3d(a: dict[str, np.ndarray]) -> None:
        p = a[f"points/{bolt}"]
        a[f"points/{bolt}"] = np.concatenate([p, np.zeros_like(p[..., :1])], axis=-1)

    _edit_npz(folder / "traj_00000.npz", as_3d)
    msg = _problem(folder)
    assert f"{folder / 'traj_00000.npz'}: field 'points/{bolt}'" in msg and f"object {bolt}: shape" in msg
    assert ", 3), expected (" in msg


def test_a_manifest_of_another_domain_is_refused_in_one_line(sources: dict[str, Path],
                                                             given: dict[str, GivenDomain]) -> None:
    msg = _problem(sources["table_clean"], given["tools"])
    assert msg == (f"{sources['table_clean'] / MANIFEST}: field 'domain': the dataset is of domain 'table_clean', "
                   "expected 'tools'")


def test_features_other_than_the_domain_declares_are_named(sources: dict[str, Path],
                                                           given: dict[str, GivenDomain], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)
    mpath = _edit_manifest(folder, lambda m: m["types"]["toy"]["features"].reverse())
    msg = _problem(folder, given["table_clean"])
    assert f"{mpath}: field 'types.toy.features'" in msg and "domain 'table_clean' declares" in msg


def test_an_unknown_controller_is_named_with_its_action(sources: dict[str, Path],
                                                        given: dict[str, GivenDomain], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)

    def teleport(m: Manifest) -> None:
        m["trajectories"][1]["actions"][2]["controller"] = "teleport"

    mpath = _edit_manifest(folder, teleport)
    msg = _problem(folder, given["table_clean"])
    assert f"{mpath}: field 'trajectories[1].actions[2].controller': controller 'teleport' is not declared" in msg
    msg = _problem(folder)  # against the manifest's own controllers
    assert "trajectories[1].actions[2].controller" in msg and "'teleport'" in msg


def test_a_parameter_outside_its_box_is_named_beyond_the_tolerance_only(
        sources: dict[str, Path], given: dict[str, GivenDomain], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)
    m = _manifest(folder)
    k, action = next((k, a) for k, a in enumerate(m["trajectories"][0]["actions"]) if a["params"])
    spec = next(c for c in given["table_clean"].controllers if c.name == action["controller"])
    high, name = spec.params.high[0], spec.params.names[0]
    width = spec.params.high[0] - spec.params.low[0]

    def set_first(value: float) -> Callable[[Manifest], None]:
        def edit(mm: Manifest) -> None:
            mm["trajectories"][0]["actions"][k]["params"][0] = value
        return edit

    _edit_manifest(folder, set_first(high + 0.5 * PARAM_TOLERANCE * max(1.0, width)))  # rounding: accepted
    validate_dataset(folder, given["table_clean"])
    mpath = _edit_manifest(folder, set_first(high + 1.0))
    msg = _problem(folder, given["table_clean"])
    assert f"{mpath}: field 'trajectories[0].actions[{k}].params'" in msg
    assert f"{spec.name} parameter {name} = {high + 1.0:g} is outside its box" in msg
    _edit_manifest(folder, set_first(float("nan")))
    assert f"{spec.name} parameter {name} is nan" in _problem(folder, given["table_clean"])


def test_a_wrong_arity_is_named_with_the_objects(sources: dict[str, Path],
                                                 given: dict[str, GivenDomain], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)
    dropped: list[str] = []

    def drop_last_object(m: Manifest) -> None:
        dropped.extend(m["trajectories"][0]["actions"][0]["objects"])
        m["trajectories"][0]["actions"][0]["objects"].pop()

    mpath = _edit_manifest(folder, drop_last_object)
    msg = _problem(folder, given["table_clean"])
    assert f"{mpath}: field 'trajectories[0].actions[0].objects'" in msg
    assert f"got {len(dropped) - 1}: {dropped[:-1]}" in msg and f"takes {len(dropped)} objects" in msg


def test_an_argument_of_the_wrong_type_names_the_object(sources: dict[str, Path], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)
    m = _manifest(folder)
    table = _objects_of(m, 0, "table")[0]
    k = next(k for k, a in enumerate(m["trajectories"][0]["actions"]) if a["controller"] == "pick-toy-from-table")

    def swap(mm: Manifest) -> None:
        mm["trajectories"][0]["actions"][k]["objects"][1] = table

    _edit_manifest(folder, swap)
    assert f"(object {table} is a table, not a toy)" in _problem(folder)


def test_a_zero_byte_npz_is_named_by_validation_and_by_the_loader(sources: dict[str, Path],
                                                                  tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)
    (folder / "traj_00000.npz").write_bytes(b"")
    msg = _problem(folder)
    assert msg == f"{folder / 'traj_00000.npz'}: field 'npz': empty file (0 bytes); expected a zip of .npy arrays"
    with pytest.raises(DatasetFormatError, match=r"traj_00000\.npz: field 'npz': empty file"):
        load_dataset(folder)


@pytest.mark.parametrize("damage", ["truncated", "flipped"])
def test_a_truncated_or_corrupt_npz_is_named(damage: str, sources: dict[str, Path], tmp_path: Path) -> None:
    folder = _copy(sources["tools"], tmp_path)
    path = folder / "traj_00001.npz"
    data = bytearray(path.read_bytes())
    if damage == "truncated":
        data = data[: len(data) // 2]
    else:  # inside the compressed data of the first array (after its local header)
        for i in range(60, 80):
            data[i] ^= 0xFF
    path.write_bytes(bytes(data))
    msg = _problem(folder)
    assert str(path) in msg and "truncated or corrupt" in msg
    with pytest.raises(DatasetFormatError, match=r"traj_00001\.npz"):
        load_dataset(folder)


# -- many problems at once -----------------------------------------------------------------------

def test_problems_are_listed_together_up_to_the_limit(sources: dict[str, Path],
                                                      given: dict[str, GivenDomain], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)

    def every_param_out_of_box(m: Manifest) -> None:
        for tr in m["trajectories"]:
            for a in tr["actions"]:
                a["params"] = [1e3 for _ in a["params"]]

    _edit_manifest(folder, every_param_out_of_box)
    _edit_npz(folder / "traj_00000.npz", lambda a: a["features/robot"].__setitem__((0, 0, 0), np.inf))
    with pytest.raises(DatasetValidationError) as err:
        validate_dataset(folder, given["table_clean"])
    problems = err.value.problems
    n_with_params = sum(bool(a["params"]) for tr in _manifest(folder)["trajectories"] for a in tr["actions"])
    assert len(problems) == n_with_params + 1 > MAX_LISTED
    msg = str(err.value)
    assert msg.startswith(f"dataset {folder}: {len(problems)} problems\n")
    assert len(msg.splitlines()) == 1 + MAX_LISTED + 1 and msg.endswith(f"... and {len(problems) - MAX_LISTED} more")
    assert any("features/robot" in p.field and "is inf" in p.message for p in problems)


# -- the content hash ----------------------------------------------------------------------------

def test_the_hash_changes_with_one_byte_of_one_trajectory(sources: dict[str, Path], tmp_path: Path) -> None:
    folder = _copy(sources["tools"], tmp_path)
    before = dataset_hash(folder)
    path = folder / "traj_00001.npz"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    assert dataset_hash(folder) != before
    assert len(before) == 64 and int(before, 16) >= 0


def test_the_hash_is_the_same_for_a_copy_elsewhere_and_a_resave(sources: dict[str, Path], tmp_path: Path) -> None:
    src = sources["table_clean_image"]
    copy = Path(shutil.copytree(src, tmp_path / "elsewhere" / "renamed"))
    (copy / "notes.txt").write_text("not part of the dataset")
    assert dataset_hash(copy) == dataset_hash(src) == validate_dataset(copy).hash
    resaved = load_dataset(src).save(tmp_path / "resaved")
    assert dataset_hash(resaved) == dataset_hash(src)


def test_the_hash_names_a_missing_trajectory_file(sources: dict[str, Path], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)
    (folder / "traj_00001.npz").unlink()
    with pytest.raises(DatasetFormatError, match=r"traj_00001\.npz: field 'file'"):
        dataset_hash(folder)
    assert "traj_00001.npz does not exist" in _problem(folder)


def test_a_controller_the_manifest_does_not_declare_is_named(sources: dict[str, Path],
                                                             given: dict[str, GivenDomain], tmp_path: Path) -> None:
    folder = _copy(sources["table_clean"], tmp_path)
    used = _manifest(folder)["trajectories"][0]["actions"][0]["controller"]
    mpath = _edit_manifest(folder, lambda m: m["controllers"].pop(used))
    msg = _problem(folder, given["table_clean"])
    assert f"{mpath}: field 'controllers': controller '{used}' (used by trajectories[0].actions[0])" in msg
    _edit_manifest(folder, lambda m: m.pop("controllers"))
    assert f"{mpath}: field 'controllers': missing: the actions use" in _problem(folder)


@pytest.mark.parametrize("broken", ["crop", "points"])
def test_learn_on_a_dataset_with_a_bad_modality_exits_2_and_leaves_no_finished_stage(
        broken: str, sources: dict[str, Path], tmp_path: Path) -> None:
    """``unipred learn`` validates the dataset first: the message names the object and the file, and
    the run folder holds no finished stage."""
    from typer.testing import CliRunner

    from unipred_pddl.cli import app

    name, type_name = ("table_clean_image", "toy") if broken == "crop" else ("tools", "bolt")
    folder = _copy(sources[name], tmp_path)
    obj = _objects_of(_manifest(folder), 0, type_name)[0]
    if broken == "crop":
        _edit_npz(folder / "traj_00000.npz", lambda a: a.pop(f"crops/{obj}"))
    else:
        _edit_npz(folder / "traj_00000.npz",
                  lambda a: a.__setitem__(f"points/{obj}", np.ascontiguousarray(a[f"points/{obj}"][..., :1])))
    run = tmp_path / "run"
    res = CliRunner().invoke(app, ["learn", "--domain", name, "--data", str(folder), "--out", str(run)])
    assert res.exit_code == 2, res.output
    assert str(folder / "traj_00000.npz") in res.stderr and obj in res.stderr
    stages = run / "stages"
    assert (sorted(stages.glob("*.json")) if stages.is_dir() else []) == []
