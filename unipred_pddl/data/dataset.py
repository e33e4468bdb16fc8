"""Datasets of demonstrations and their versioned on-disk format (JSON manifest + NPZ arrays).

Layout of a dataset folder (format version 1; docs/dataset.md is the user-facing description)::

    manifest.json            format, format_version, domain, types, controllers, meta, trajectories
    traj_00000.npz           arrays of trajectory 0 (names listed in the manifest entry)
    ...
    probes/                  optional, named by the manifest's ``probes``: one-step trajectories of
                             controllers tried in demonstration states, whatever they did (a dataset
                             folder of this format itself, with empty goals)

Every trajectory entry of the manifest gives ``file``, ``objects`` ([name, type] pairs),
``goal`` (atoms as [predicate, arg, ...]), ``actions`` ([{controller, objects, params}]) and
``meta``. Its NPZ holds, for T actions:

- ``features/<type>``: float32 [T+1, n_type, K_type] — objects of that type in manifest order;
- ``points/<object>``: float32 [T+1, P, 2] (optional) — a 2D point set per state;
- ``crops/<object>``: uint8 [T+1, H, W, 3] (optional) — an RGB crop per state;
- ``image``: uint8 [T+1, H, W, 3] (optional) — the full scene.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from unipred_pddl.errors import InputError
from unipred_pddl.logic import Object, Type

from ..outputs import write_text
from .controllers import ControllerSpec
from .state import Action, State, Trajectory

FORMAT_NAME = "unipred-dataset"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
PROBES = "probes"  # the sub-folder of the probes, when a dataset has any


class DatasetFormatError(InputError, ValueError):
    """A dataset on disk that does not follow the format; says which file and field."""

    def __init__(self, file: Path | str, fld: str, message: str) -> None:
        self.file = str(file)
        self.field = fld
        self.detail = message
        super().__init__(f"{file}: field '{fld}': {message}")


@dataclass
class Dataset:
    """Demonstrations of one domain: types with feature names, controllers, trajectories.

    ``probes`` are one-step trajectories that are not demonstrations: a controller tried in some
    state, successful or not, and the state it left (``envs2d.oracle.collect_demos(probes=k)``, or
    a robot's recorded tries). Learning reads them only to drop preconditions that a try which had
    the operator's effects shows were not needed (``SelectionConfig.probe_evidence``)."""

    domain: str
    types: tuple[Type, ...]
    trajectories: list[Trajectory] = field(default_factory=list)
    controllers: tuple[ControllerSpec, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)
    probes: list[Trajectory] = field(default_factory=list)

    @property
    def feature_names(self) -> dict[str, tuple[str, ...]]:
        return {t.name: t.feature_names for t in self.types}

    def __len__(self) -> int:
        return len(self.trajectories)

    def __iter__(self) -> Iterator[Trajectory]:
        return iter(self.trajectories)

    def transitions(self) -> Iterator[tuple[State, Action, State]]:
        for tr in self.trajectories:
            yield from tr.transitions()

    @property
    def num_transitions(self) -> int:
        return sum(len(t) for t in self.trajectories)

    def controller(self, name: str) -> ControllerSpec:
        for c in self.controllers:
            if c.name == name:
                return c
        raise KeyError(f"dataset has no controller {name}")

    # -- disk -------------------------------------------------------------------------------
    def save(self, folder: Path | str) -> Path:
        return save_dataset(self, folder)

    @staticmethod
    def load(folder: Path | str) -> Dataset:
        return load_dataset(folder)


def _type_json(t: Type) -> dict:
    return {"parents": list(t.parents), "features": list(t.feature_names)}


def save_dataset(ds: Dataset, folder: Path | str) -> Path:
    """Write ``ds`` to ``folder`` (created; existing trajectory files are overwritten)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    known = {t.name for t in ds.types}
    entries = []
    for i, tr in enumerate(ds.trajectories):
        fname = f"traj_{i:05d}.npz"
        arrays: dict[str, np.ndarray] = {}
        by_type: dict[str, list[str]] = {}
        for o in tr.objects:
            if o.type not in known:
                raise ValueError(f"trajectory {i}: object {o.name} has type {o.type}, "
                                 "not in the dataset types")
            by_type.setdefault(o.type, []).append(o.name)
        for tname, names in by_type.items():
            arrays[f"features/{tname}"] = np.stack(
                [np.stack([s.features[n] for n in names]) for s in tr.states]).astype(np.float32)
        point_objs = sorted(set().union(*(s.points.keys() for s in tr.states)))
        for n in point_objs:
            arrays[f"points/{n}"] = np.stack([tr.states[k].points[n] for k in range(len(tr.states))])
        crop_objs = sorted(set().union(*(s.crops.keys() for s in tr.states)))
        for n in crop_objs:
            arrays[f"crops/{n}"] = np.stack([tr.states[k].crops[n] for k in range(len(tr.states))])
        images = [s.image for s in tr.states if s.image is not None]
        if images:
            if len(images) != len(tr.states):
                raise ValueError(f"trajectory {i}: {len(images)} of {len(tr.states)} states have an image "
                                 "(all or none must)")
            arrays["image"] = np.stack(images)
        write_npz(folder / fname, arrays)
        entries.append({
            "file": fname,
            "objects": [[o.name, o.type] for o in tr.objects],
            "goal": [list(g) for g in tr.goal],
            "actions": [{"controller": a.controller, "objects": list(a.objects), "params": list(a.params)}
                        for a in tr.actions],
            "meta": dict(tr.meta),
        })
    manifest = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "domain": ds.domain,
        "types": {t.name: _type_json(t) for t in ds.types},
        "controllers": {c.name: c.to_json() for c in ds.controllers},
        "meta": ds.meta,
        "trajectories": entries,
    }
    if ds.probes:
        save_dataset(Dataset(ds.domain, ds.types, list(ds.probes), ds.controllers, {"kind": "probes"}),
                     folder / PROBES)
        manifest["probes"] = PROBES
    # the manifest last and atomically: a folder with a manifest is a complete dataset
    write_text(folder / MANIFEST, json.dumps(manifest, indent=1, default=_json_default) + "\n")
    return folder


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed`` without timestamps: the same arrays give the same bytes."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key in sorted(arrays):
            info = zipfile.ZipInfo(key + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.ascontiguousarray(arrays[key]), allow_pickle=False)


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


# -- loading with located errors ----------------------------------------------------------------

def _need(d: Any, key: str, kind: type | tuple[type, ...], file: Path, where: str) -> Any:
    if not isinstance(d, dict) or key not in d:
        raise DatasetFormatError(file, f"{where}{key}", "missing")
    v = d[key]
    if not isinstance(v, kind):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise DatasetFormatError(file, f"{where}{key}", f"expected {names}, got {type(v).__name__}")
    return v


def _str_list(v: Any, file: Path, fld: str) -> list[str]:
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise DatasetFormatError(file, fld, "expected a list of strings")
    return v


def load_dataset(folder: Path | str) -> Dataset:
    """Read a dataset folder written by ``save_dataset`` (or by a user's converter)."""
    folder = Path(folder)
    mpath = folder / MANIFEST
    if not mpath.is_file():
        raise DatasetFormatError(mpath, "manifest", f"no {MANIFEST} in {folder}")
    try:
        m = json.loads(mpath.read_text())
    except json.JSONDecodeError as e:
        raise DatasetFormatError(mpath, "manifest", f"not valid JSON (line {e.lineno}: {e.msg})") from None
    if not isinstance(m, dict):
        raise DatasetFormatError(mpath, "manifest", "expected a JSON object")
    if m.get("format") != FORMAT_NAME:
        raise DatasetFormatError(mpath, "format", f"expected '{FORMAT_NAME}', got {m.get('format')!r}")
    version = _need(m, "format_version", int, mpath, "")
    if version != FORMAT_VERSION:
        raise DatasetFormatError(mpath, "format_version",
                                 f"version {version} is not supported (this reader knows {FORMAT_VERSION})")
    domain = _need(m, "domain", str, mpath, "")
    types_j = _need(m, "types", dict, mpath, "")
    types = []
    for tname, tj in types_j.items():
        parents = _str_list(_need(tj, "parents", list, mpath, f"types.{tname}."), mpath,
                            f"types.{tname}.parents")
        feats = _str_list(_need(tj, "features", list, mpath, f"types.{tname}."), mpath,
                          f"types.{tname}.features")
        types.append(Type(tname, tuple(parents), tuple(feats)))
    fnames = {t.name: t.feature_names for t in types}
    controllers = []
    for cname, cj in (m.get("controllers") or {}).items():
        try:
            controllers.append(ControllerSpec.from_json(cname, cj))
        except (KeyError, TypeError, ValueError) as e:
            raise DatasetFormatError(mpath, f"controllers.{cname}", f"malformed controller ({e})") from None
    meta = m.get("meta") or {}
    if not isinstance(meta, dict):
        raise DatasetFormatError(mpath, "meta", "expected an object")
    entries = _need(m, "trajectories", list, mpath, "")
    trajs = [_load_trajectory(folder, mpath, i, e, fnames) for i, e in enumerate(entries)]
    if controllers:
        _check_actions(mpath, trajs, {c.name: c for c in controllers})
    probes: list[Trajectory] = []
    if "probes" in m:
        sub = probe_folder(m["probes"], folder, mpath)
        inner = load_dataset(sub)
        if inner.feature_names != fnames:
            raise DatasetFormatError(sub / MANIFEST, "types", "the probes' types differ from the dataset's")
        probes = inner.trajectories
    return Dataset(domain, tuple(types), trajs, tuple(controllers), meta, probes)


def probe_folder(name: Any, folder: Path, mpath: Path) -> Path:
    """The probes' sub-folder the manifest names: a plain folder name inside the dataset folder."""
    if not isinstance(name, str) or not name or "/" in name or "\\" in name or name in (".", ".."):
        raise DatasetFormatError(mpath, "probes", f"expected the name of a sub-folder, got {name!r}")
    sub = folder / name
    if not (sub / MANIFEST).is_file():
        raise DatasetFormatError(mpath, "probes", f"{sub} holds no {MANIFEST}")
    return sub


def _load_trajectory(
    folder: Path, mpath: Path, i: int, e: Any, fnames: dict[str, tuple[str, ...]]
) -> Trajectory:
    where = f"trajectories[{i}]."
    file = _need(e, "file", str, mpath, where)
    objs_j = _need(e, "objects", list, mpath, where)
    objects = []
    for k, oj in enumerate(objs_j):
        if not (isinstance(oj, list) and len(oj) == 2 and all(isinstance(x, str) for x in oj)):
            raise DatasetFormatError(mpath, f"{where}objects[{k}]", "expected [name, type]")
        if oj[1] not in fnames:
            raise DatasetFormatError(mpath, f"{where}objects[{k}]",
                                     f"type {oj[1]!r} is not declared in 'types'")
        objects.append(Object(oj[0], (oj[1],)))
    names = [o.name for o in objects]
    goal_j = _need(e, "goal", list, mpath, where)
    goal = []
    for k, g in enumerate(goal_j):
        if not (isinstance(g, list) and g and all(isinstance(x, str) for x in g)):
            raise DatasetFormatError(mpath, f"{where}goal[{k}]", "expected [predicate, arg, ...]")
        goal.append(tuple(g))
    actions = []
    for k, aj in enumerate(_need(e, "actions", list, mpath, where)):
        aw = f"{where}actions[{k}]."
        c = _need(aj, "controller", str, mpath, aw)
        args = _str_list(_need(aj, "objects", list, mpath, aw), mpath, f"{aw}objects")
        for a in args:
            if a not in names:
                raise DatasetFormatError(mpath, f"{aw}objects",
                                         f"object {a!r} is not in the trajectory's objects")
        ps = _need(aj, "params", list, mpath, aw)
        if not all(isinstance(p, (int, float)) and not isinstance(p, bool) for p in ps):
            raise DatasetFormatError(mpath, f"{aw}params", "expected a list of numbers")
        actions.append(Action(c, tuple(args), tuple(float(p) for p in ps)))
    tmeta = e.get("meta") or {}
    npz_path = folder / file
    if not npz_path.is_file():
        raise DatasetFormatError(mpath, f"{where}file", f"{npz_path} does not exist")
    n_states = len(actions) + 1
    if npz_path.stat().st_size == 0:
        raise DatasetFormatError(npz_path, "npz", "empty file (0 bytes); expected a zip of .npy arrays")
    try:
        with np.load(npz_path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        # a truncated or corrupt zip fails in any of these, depending on where the damage lies
        raise DatasetFormatError(npz_path, "npz", f"cannot read arrays, truncated or corrupt ({err})") from None
    by_type: dict[str, list[str]] = {}
    for o in objects:
        by_type.setdefault(o.type, []).append(o.name)
    per_state: list[dict[str, np.ndarray]] = [{} for _ in range(n_states)]
    for tname, tnames in by_type.items():
        key = f"features/{tname}"
        if key not in arrays:
            raise DatasetFormatError(npz_path, key, "missing")
        a = arrays[key]
        want = (n_states, len(tnames), len(fnames[tname]))
        if a.shape != want:
            raise DatasetFormatError(npz_path, key, f"shape {a.shape}, expected {want} "
                                     f"(states, objects of type {tname}, features)")
        if not np.issubdtype(a.dtype, np.floating):
            raise DatasetFormatError(npz_path, key, f"dtype {a.dtype}, expected float32")
        for s in range(n_states):
            for j, n in enumerate(tnames):
                per_state[s][n] = a[s, j]
    points: list[dict[str, np.ndarray]] = [{} for _ in range(n_states)]
    crops: list[dict[str, np.ndarray]] = [{} for _ in range(n_states)]
    images: list[np.ndarray | None] = [None] * n_states
    for key, a in arrays.items():
        kind, _, name = key.partition("/")
        if kind == "features":
            continue
        if kind in ("points", "crops") and name not in names:
            raise DatasetFormatError(npz_path, key, f"object {name!r} is not in the trajectory's objects")
        if kind == "points":
            if a.ndim != 3 or a.shape[0] != n_states or a.shape[2] != 2:
                raise DatasetFormatError(npz_path, key, f"shape {a.shape}, expected ({n_states}, P, 2)")
            for s in range(n_states):
                points[s][name] = a[s]
        elif kind == "crops":
            if a.ndim != 4 or a.shape[0] != n_states or a.shape[3] != 3 or a.dtype != np.uint8:
                raise DatasetFormatError(
                    npz_path, key, f"shape {a.shape} dtype {a.dtype}, expected uint8 ({n_states}, H, W, 3)")
            for s in range(n_states):
                crops[s][name] = a[s]
        elif key == "image":
            if a.ndim != 4 or a.shape[0] != n_states or a.shape[3] != 3 or a.dtype != np.uint8:
                raise DatasetFormatError(
                    npz_path, key, f"shape {a.shape} dtype {a.dtype}, expected uint8 ({n_states}, H, W, 3)")
            images = list(a)
        else:
            raise DatasetFormatError(npz_path, key,
                                     "unknown array (expected features/, points/, crops/ or image)")
    states = tuple(State(tuple(objects), per_state[s], fnames, points[s], crops[s], images[s])
                   for s in range(n_states))
    return Trajectory(tuple(objects), states, tuple(actions), tuple(goal), tmeta)


def _check_actions(mpath: Path, trajs: list[Trajectory], specs: dict[str, ControllerSpec]) -> None:
    """Actions against the declared controllers: known name, argument count and types, parameters."""
    for i, tr in enumerate(trajs):
        types = {o.name: o.type for o in tr.objects}
        for k, a in enumerate(tr.actions):
            fld = f"trajectories[{i}].actions[{k}]"
            spec = specs.get(a.controller)
            if spec is None:
                raise DatasetFormatError(mpath, f"{fld}.controller",
                                         f"controller {a.controller!r} is not declared in 'controllers'")
            got = tuple(types[n] for n in a.objects)
            if got != spec.arg_types:
                raise DatasetFormatError(
                    mpath, f"{fld}.objects", f"{a.controller} takes {list(spec.arg_types)}, got types {list(got)}")
            if len(a.params) != spec.params.dim:
                raise DatasetFormatError(mpath, f"{fld}.params",
                                         f"{a.controller} takes {spec.params.dim} parameters, got {len(a.params)}")


def merge_datasets(parts: Sequence[Dataset]) -> Dataset:
    """One dataset holding the trajectories of ``parts`` (same domain and types)."""
    if not parts:
        raise ValueError("nothing to merge")
    first = parts[0]
    for p in parts[1:]:
        if p.domain != first.domain or p.feature_names != first.feature_names:
            raise ValueError("datasets of different domains or types cannot be merged")
    return Dataset(first.domain, first.types, [t for p in parts for t in p.trajectories],
                   first.controllers, dict(first.meta), [t for p in parts for t in p.probes])
