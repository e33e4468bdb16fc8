"""Checking a dataset folder before any learning, and the content hash that identifies it.

``validate_dataset(folder, given)`` reads ``manifest.json`` and every trajectory file it lists
exactly once and checks everything learning relies on, so that a bad dataset fails in a second
with every problem named instead of minutes later (or never, with a silently worse model):

- the manifest: valid JSON, ``format`` and ``format_version``, the fields of every entry;
- against the ``GivenDomain`` (when one is given): the domain name, the types (parents and
  feature names, in order), the controllers (argument types, parameter names and box) and the goal
  predicates (name and arity);
- every action: a declared controller, as many objects as it takes, of its argument types, as many
  parameters as it declares, finite and inside its box up to ``PARAM_TOLERANCE``;
- every ``.npz``: readable (an empty, truncated or corrupt file is named), ``features/<type>`` of
  shape ``[T+1, n_type, K_type]`` with finite values (a NaN or inf is named with its trajectory,
  state, object and feature), ``points/<object>`` float ``[T+1, P, 2]`` and finite,
  ``crops/<object>`` uint8 ``[T+1, H, W, 3]``, ``image`` uint8 ``[T+1, H, W, 3]``;
- point sets and crops over the whole dataset: for each type either every object in every state
  has one or none does (learning drops a modality that some objects lack), and the crops of a type
  share one size (learning stacks them). Point sets may differ in size ``P`` between objects
  (learning resamples them to a common size);
- the probes (``manifest["probes"]``, a sub-folder that is a dataset of this format itself), by
  the same checks; their problems are listed with the dataset's.

Problems are collected, not raised one at a time: ``DatasetValidationError`` (a
``DatasetFormatError``, so an ``InputError``: the command line exits with code 2) lists up to
``MAX_LISTED`` of them, each as ``<file>: field '<field>': <what is wrong>``, and says how many
more there are.

``dataset_hash(folder)`` is the sha256 of the manifest and every trajectory file in manifest order
(see its docstring). It depends only on file names and bytes, never on where the folder lies or on
timestamps, so a copied dataset hashes alike and a single changed byte changes the hash.
``validate_dataset`` computes the same hash from the bytes it reads anyway (``DatasetCheck.hash``).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import zipfile
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from unipred_pddl.errors import InputError

from .controllers import ControllerSpec, ParamSpace
from .dataset import FORMAT_NAME, FORMAT_VERSION, MANIFEST, DatasetFormatError, probe_folder
from .given import GivenDomain

MAX_LISTED = 10
"""How many problems a ``DatasetValidationError`` message lists (all are in ``.problems``)."""

PARAM_TOLERANCE = 1e-6
"""How far a parameter may lie outside its box, relative to the box width (and at least this much
absolutely): ``low - tol <= p <= high + tol`` with ``tol = PARAM_TOLERANCE * max(1, high - low)``.
It forgives the rounding of a converter (float32 logs, decimal JSON), not a value from another
box."""

HASH_SCHEME = "unipred-dataset-sha256-v1"
"""The first line of what ``dataset_hash`` digests; a change of the scheme changes every hash."""

_CHUNK = 1 << 20


@dataclass(frozen=True)
class DatasetProblem:
    """One thing wrong with a dataset: the file, the field (array or manifest path), what is wrong."""

    file: str
    field: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}: field '{self.field}': {self.message}"


class DatasetValidationError(DatasetFormatError):
    """A dataset with one or more problems; the message lists the first ``MAX_LISTED``.

    ``file`` and ``field`` are those of the first problem; ``problems`` holds all of them."""

    def __init__(self, folder: Path | str, problems: Sequence[DatasetProblem]) -> None:
        if not problems:
            raise ValueError("a validation error needs at least one problem")
        self.folder = str(folder)
        self.problems = tuple(problems)
        self.file = problems[0].file
        self.field = problems[0].field
        n = len(self.problems)
        if n == 1:
            text = str(self.problems[0])
        else:
            lines = [f"dataset {folder}: {n} problems"]
            lines += [f"  {p}" for p in self.problems[:MAX_LISTED]]
            if n > MAX_LISTED:
                lines.append(f"  ... and {n - MAX_LISTED} more")
            text = "\n".join(lines)
        # the message is the list above, not DatasetFormatError's single-problem format
        InputError.__init__(self, text)


@dataclass(frozen=True)
class DatasetCheck:
    """What ``validate_dataset`` found in a valid dataset.

    ``hash`` equals ``dataset_hash(folder)``; ``point_types`` and ``crop_types`` are the types whose
    objects all carry a point set / a crop; ``crop_sizes`` gives ``(H, W)`` per crop type;
    ``controllers`` are the names the manifest declares."""

    folder: Path
    domain: str
    format_version: int
    trajectories: int
    transitions: int
    states: int
    hash: str
    bytes: int
    types: tuple[str, ...]
    controllers: tuple[str, ...]
    point_types: tuple[str, ...] = ()
    crop_types: tuple[str, ...] = ()
    crop_sizes: Mapping[str, tuple[int, int]] = field(default_factory=dict)
    images: bool = False
    probes: int = 0  # one-step trajectories in the probes' sub-folder (``Dataset.probes``)


# -- the content hash ----------------------------------------------------------------------------

class _DatasetDigest:
    """sha256 over ``HASH_SCHEME`` and one line ``<name> <size> <sha256 of the bytes>`` per file.

    Digesting each file separately and then the list of (name, size, digest) lines makes the
    framing unambiguous (no two different file sets give the same stream) and lets a file be fed
    in chunks."""

    def __init__(self) -> None:
        self._lines: list[str] = [HASH_SCHEME]

    def add(self, name: str, chunks: Iterable[bytes]) -> None:
        h = hashlib.sha256()
        size = 0
        for c in chunks:
            h.update(c)
            size += len(c)
        self._lines.append(f"{name} {size} {h.hexdigest()}")

    def hexdigest(self) -> str:
        return hashlib.sha256(("\n".join(self._lines) + "\n").encode()).hexdigest()


def _read_chunks(path: Path) -> Iterable[bytes]:
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            yield chunk


def _trajectory_files(manifest: Any) -> list[str]:
    """The ``file`` of every trajectory entry, in manifest order (entries without one are skipped)."""
    entries = manifest.get("trajectories") if isinstance(manifest, dict) else None
    if not isinstance(entries, list):
        return []
    return [e["file"] for e in entries if isinstance(e, dict) and isinstance(e.get("file"), str)]


def dataset_hash(folder: Path | str) -> str:
    """The content hash (64 hex digits) of a dataset: its manifest and its trajectory files.

    The digest is sha256 over the line ``HASH_SCHEME`` and then, for ``manifest.json`` followed by
    every trajectory file in the order the manifest lists them, a line ``<name> <size> <sha256>``
    of the file's bytes (streamed in 1 MiB chunks). Only names relative to the folder and bytes
    enter, so the hash is the same on every machine and after copying the folder; any changed byte,
    renamed, added or removed trajectory changes it. Files the manifest does not list are not part
    of the dataset and do not count. A dataset with probes (``Dataset.probes``) adds one last line
    for their sub-folder, ``<name>/ 64 <sha256 of its hash>``. Raises ``DatasetFormatError`` when
    the manifest cannot be read or a listed file is missing."""
    folder = Path(folder)
    mpath = folder / MANIFEST
    if not mpath.is_file():
        raise DatasetFormatError(mpath, "manifest", f"no {MANIFEST} in {folder}")
    raw = mpath.read_bytes()
    digest = _DatasetDigest()
    digest.add(MANIFEST, [raw])
    try:
        manifest = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DatasetFormatError(mpath, "manifest", f"not valid JSON ({e})") from None
    for name in _trajectory_files(manifest):
        path = folder / name
        if not path.is_file():
            raise DatasetFormatError(path, "file", "listed in the manifest but does not exist")
        digest.add(name, _read_chunks(path))
    probes = manifest.get("probes") if isinstance(manifest, dict) else None
    if isinstance(probes, str) and probes:
        # the probes' folder enters as its own hash: a dataset without probes hashes as before
        digest.add(f"{probes}/", [dataset_hash(folder / probes).encode()])
    return digest.hexdigest()


# -- validation ----------------------------------------------------------------------------------

class _Problems:
    """Collects problems in the order they are found."""

    def __init__(self) -> None:
        self.items: list[DatasetProblem] = []

    def add(self, file: Path | str, fld: str, message: str) -> None:
        self.items.append(DatasetProblem(str(file), fld, message))

    def __len__(self) -> int:
        return len(self.items)


_Where = tuple[str, str]  # (file, object); the object is "" for a whole-trajectory array


@dataclass
class _Modality:
    """Which objects of one type carry a point set / crop, over the whole dataset."""

    with_: int = 0
    without: int = 0
    first_with: _Where = ("", "")
    first_without: _Where = ("", "")
    sizes: dict[tuple[int, int], _Where] = field(default_factory=dict)  # crop (H, W) -> first seen at

    def saw(self, where: _Where, present: bool) -> None:
        if present:
            if not self.with_:
                self.first_with = where
            self.with_ += 1
        else:
            if not self.without:
                self.first_without = where
            self.without += 1

    @property
    def mixed(self) -> bool:
        return self.with_ > 0 and self.without > 0


def _is_number(p: Any) -> bool:
    return isinstance(p, (int, float)) and not isinstance(p, bool)


def _str_list(v: Any) -> TypeGuard[list[str]]:
    return isinstance(v, list) and all(isinstance(x, str) for x in v)


def _box_text(ps: ParamSpace) -> str:
    return "[" + ", ".join(f"{n} in [{lo:g}, {hi:g}]" for n, lo, hi in zip(ps.names, ps.low, ps.high,
                                                                          strict=True)) + "]"


def validate_dataset(folder: Path | str, given: GivenDomain | None = None) -> DatasetCheck:
    """Check the dataset in ``folder`` (against ``given`` when there is one) before any learning.

    Reads the manifest and every trajectory file once (the module docstring lists the checks) and
    returns a ``DatasetCheck`` with the counts and the content hash, or raises
    ``DatasetValidationError`` listing the problems (up to ``MAX_LISTED`` in the message). Fatal
    manifest problems (missing, not JSON, another format or version, another domain than
    ``given.name``) stop before the trajectory files; everything else is collected."""
    folder = Path(folder)
    mpath = folder / MANIFEST
    problems = _Problems()

    def fail() -> DatasetValidationError:
        return DatasetValidationError(folder, problems.items)

    if not mpath.is_file():
        problems.add(mpath, "manifest", f"no {MANIFEST} in {folder}")
        raise fail()
    raw = mpath.read_bytes()
    digest = _DatasetDigest()
    digest.add(MANIFEST, [raw])
    total_bytes = len(raw)
    try:
        m = json.loads(raw)
    except json.JSONDecodeError as e:
        problems.add(mpath, "manifest", f"not valid JSON (line {e.lineno}: {e.msg})")
        raise fail() from None
    except UnicodeDecodeError:
        problems.add(mpath, "manifest", "not UTF-8 text")
        raise fail() from None
    if not isinstance(m, dict):
        problems.add(mpath, "manifest", "expected a JSON object")
        raise fail()
    if m.get("format") != FORMAT_NAME:
        problems.add(mpath, "format", f"expected '{FORMAT_NAME}', got {m.get('format')!r}")
        raise fail()
    version = m.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or version != FORMAT_VERSION:
        problems.add(mpath, "format_version",
                     f"version {version!r} is not supported (this reader knows {FORMAT_VERSION})")
        raise fail()

    domain = m.get("domain")
    if not isinstance(domain, str):
        problems.add(mpath, "domain", "missing or not a string")
        domain = ""
    elif given is not None and domain != given.name:
        # another domain differs in every type and controller too: one line says it all
        problems.add(mpath, "domain", f"the dataset is of domain '{domain}', expected '{given.name}'")
        raise fail()

    fnames = _check_types(m.get("types"), mpath, given, problems)
    specs = _check_controllers(m.get("controllers"), mpath, given, problems)
    goal_arity = {p.name: p.arity for p in given.given_predicates} if given is not None else None
    if not isinstance(m.get("meta", {}), (dict, type(None))):
        problems.add(mpath, "meta", "expected an object")

    entries = m.get("trajectories")
    if not isinstance(entries, list):
        problems.add(mpath, "trajectories", "missing or not a list")
        entries = []
    points: dict[str, _Modality] = {}
    crops: dict[str, _Modality] = {}
    images = _Modality()
    seen_files: dict[str, int] = {}
    transitions = states = 0
    for i, entry in enumerate(entries):
        checked = _check_entry(mpath, i, entry, fnames, specs, goal_arity, seen_files, problems)
        if checked is None:
            continue
        file, objects, n_actions = checked
        path = folder / file
        if not path.is_file():
            problems.add(mpath, f"trajectories[{i}].file", f"{path} does not exist")
            continue
        data = path.read_bytes()
        digest.add(file, [data])
        total_bytes += len(data)
        transitions += n_actions
        states += n_actions + 1
        _check_npz(path, data, i, objects, n_actions + 1, fnames, points, crops, images, problems)

    _check_controllers_declared(m.get("controllers"), entries, specs, mpath, problems)
    n_probes = 0
    if "probes" in m:
        try:
            sub: Path | None = probe_folder(m["probes"], folder, mpath)
        except DatasetFormatError as e:
            problems.add(e.file, e.field, e.detail)
            sub = None
        if sub is not None:
            try:
                inner = validate_dataset(sub, given)
            except DatasetValidationError as e:
                problems.items.extend(e.problems)
            else:
                if given is None and inner.types != tuple(fnames):
                    problems.add(sub / MANIFEST, "types", "the probes' types differ from the dataset's")
                digest.add(f"{sub.name}/", [inner.hash.encode()])
                total_bytes += inner.bytes
                n_probes = inner.trajectories
    for kind, noun, table in (("points", "point set", points), ("crops", "crop", crops)):
        for tname in sorted(table):
            mod = table[tname]
            if mod.mixed:
                (file, obj), (file_with, obj_with) = mod.first_without, mod.first_with
                problems.add(file, f"{kind}/{obj}",
                             f"object {obj} has no {noun}, while {mod.with_} of {mod.with_ + mod.without} "
                             f"objects of type {tname} have one (e.g. {obj_with} in {file_with}); give every "
                             f"object of type {tname} a {noun} in every trajectory, or none")
    for tname in sorted(crops):
        sizes = crops[tname].sizes
        if len(sizes) > 1:
            listing = ", ".join(f"{h}x{w} (object {obj} in {file})" for (h, w), (file, obj) in sizes.items())
            (file, obj), *_ = sizes.values()
            problems.add(file, f"crops/{obj}", f"crops of type {tname} must share one size, found {listing}")
    if images.mixed:
        problems.add(images.first_without[0], "image",
                     f"missing, while {images.with_} of {images.with_ + images.without} trajectories have "
                     f"scene images (e.g. {images.first_with[0]}); give them for all trajectories or none")
    if problems:
        raise fail()
    return DatasetCheck(
        folder=folder, domain=domain, format_version=FORMAT_VERSION, trajectories=len(entries),
        transitions=transitions, states=states, hash=digest.hexdigest(), bytes=total_bytes,
        types=tuple(fnames), controllers=tuple(m.get("controllers") or ()),
        point_types=tuple(sorted(t for t, mod in points.items() if mod.with_ and not mod.without)),
        crop_types=tuple(sorted(t for t, mod in crops.items() if mod.with_ and not mod.without)),
        crop_sizes={t: next(iter(mod.sizes)) for t, mod in sorted(crops.items()) if mod.with_ and not mod.without},
        images=images.with_ > 0, probes=n_probes,
    )


def _check_types(types_j: Any, mpath: Path, given: GivenDomain | None,
                 problems: _Problems) -> dict[str, tuple[str, ...]]:
    """The manifest's types as ``{name: feature names}``; their parents and features against ``given``."""
    if not isinstance(types_j, dict):
        problems.add(mpath, "types", "missing or not an object")
        return {}
    known = {t.name: t for t in given.types} if given is not None else None
    fnames: dict[str, tuple[str, ...]] = {}
    for tname, tj in types_j.items():
        fld = f"types.{tname}"
        if not isinstance(tj, dict) or not _str_list(tj.get("parents")) or not _str_list(tj.get("features")):
            problems.add(mpath, fld, "expected {\"parents\": [names], \"features\": [names]}")
            continue
        feats = tuple(tj["features"])
        fnames[tname] = feats
        if known is None:
            continue
        t = known.get(tname)
        if t is None:
            problems.add(mpath, fld, f"type '{tname}' is not a type of domain '{given.name if given else ''}' "
                         f"(its types: {', '.join(sorted(known))})")
            continue
        if feats != t.feature_names:
            problems.add(mpath, f"{fld}.features",
                         f"features {list(feats)}, domain '{given.name if given else ''}' declares "
                         f"{list(t.feature_names)}")
        if tuple(tj["parents"]) != tuple(t.parents):
            problems.add(mpath, f"{fld}.parents", f"parents {tj['parents']}, the domain declares {list(t.parents)}")
    return fnames


def _check_controllers(ctrl_j: Any, mpath: Path, given: GivenDomain | None,
                       problems: _Problems) -> dict[str, ControllerSpec]:
    """The controllers actions are checked against: the given domain's when there is one (the
    manifest's must then agree with them), else the manifest's (possibly none: no action checks)."""
    declared: dict[str, ControllerSpec] = {}
    if ctrl_j is not None and not isinstance(ctrl_j, dict):
        problems.add(mpath, "controllers", "expected an object")
        ctrl_j = {}
    for cname, cj in (ctrl_j or {}).items():
        try:
            declared[cname] = ControllerSpec.from_json(cname, cj)
        except (KeyError, TypeError, ValueError) as e:
            problems.add(mpath, f"controllers.{cname}", f"malformed controller ({e})")
    if given is None:
        return declared
    specs = {c.name: c for c in given.controllers}
    for cname, c in declared.items():
        fld = f"controllers.{cname}"
        g = specs.get(cname)
        if g is None:
            problems.add(mpath, fld, f"controller '{cname}' is not a controller of domain '{given.name}' "
                         f"(its controllers: {', '.join(sorted(specs))})")
            continue
        if c.arg_types != g.arg_types:
            problems.add(mpath, f"{fld}.arg_types", f"{list(c.arg_types)}, the domain declares {list(g.arg_types)}")
        if c.params.names != g.params.names:
            problems.add(mpath, f"{fld}.param_names",
                         f"{list(c.params.names)}, the domain declares {list(g.params.names)}")
        elif not (np.allclose(c.params.low, g.params.low) and np.allclose(c.params.high, g.params.high)):
            problems.add(mpath, fld, f"parameter box {_box_text(c.params)}, the domain declares "
                         f"{_box_text(g.params)}")
    return specs


def _check_controllers_declared(ctrl_j: Any, entries: Sequence[Any], specs: Mapping[str, ControllerSpec],
                                mpath: Path, problems: _Problems) -> None:
    """Every controller the actions use is declared in the manifest: learning reads the controllers
    (argument types, parameter box) from the dataset, not from the domain."""
    declared = set(ctrl_j) if isinstance(ctrl_j, dict) else set()
    used: dict[str, str] = {}  # controller -> the first action that uses it
    for i, e in enumerate(entries):
        acts = e.get("actions") if isinstance(e, dict) else None
        for k, a in enumerate(acts if isinstance(acts, list) else []):
            c = a.get("controller") if isinstance(a, dict) else None
            if isinstance(c, str):
                used.setdefault(c, f"trajectories[{i}].actions[{k}]")
    if used and not declared:
        names = sorted(used)
        problems.add(mpath, "controllers", f"missing: the actions use {', '.join(names[:6])}"
                     f"{' ...' if len(names) > 6 else ''}; declare each with its argument types and parameter box")
        return
    for c, fld in used.items():
        if c in specs and c not in declared:  # an unknown controller is already named at its action
            problems.add(mpath, "controllers", f"controller '{c}' (used by {fld}) is not declared in the manifest")


def _check_entry(
    mpath: Path, i: int, e: Any, fnames: Mapping[str, tuple[str, ...]],
    specs: Mapping[str, ControllerSpec], goal_arity: Mapping[str, int] | None,
    seen_files: dict[str, int], problems: _Problems,
) -> tuple[str, list[tuple[str, str]], int] | None:
    """The manifest entry of trajectory ``i``: ``(file, [(object, type)], number of actions)``, or
    None when it is too malformed to read its file."""
    where = f"trajectories[{i}]"
    if not isinstance(e, dict):
        problems.add(mpath, where, "expected an object")
        return None
    file = e.get("file")
    objs_j = e.get("objects")
    acts_j = e.get("actions")
    bad = False
    if not isinstance(file, str):
        problems.add(mpath, f"{where}.file", "missing or not a string")
        bad = True
    elif file in seen_files:
        problems.add(mpath, f"{where}.file", f"{file} is also the file of trajectory {seen_files[file]}")
        bad = True
    else:
        seen_files[file] = i
    if not isinstance(objs_j, list):
        problems.add(mpath, f"{where}.objects", "missing or not a list")
        return None
    if not isinstance(acts_j, list):
        problems.add(mpath, f"{where}.actions", "missing or not a list")
        return None
    objects: list[tuple[str, str]] = []
    for k, oj in enumerate(objs_j):
        if not (isinstance(oj, list) and len(oj) == 2 and all(isinstance(x, str) for x in oj)):
            problems.add(mpath, f"{where}.objects[{k}]", "expected [name, type]")
            bad = True
        elif oj[1] not in fnames:
            problems.add(mpath, f"{where}.objects[{k}]", f"object {oj[0]}: type {oj[1]!r} is not declared in 'types'")
            bad = True
        elif any(oj[0] == n for n, _ in objects):
            problems.add(mpath, f"{where}.objects[{k}]", f"object {oj[0]} is listed twice")
            bad = True
        else:
            objects.append((oj[0], oj[1]))
    type_of = dict(objects)
    goal_j = e.get("goal")
    if not isinstance(goal_j, list):
        problems.add(mpath, f"{where}.goal", "missing or not a list")
    else:
        for k, g in enumerate(goal_j):
            gf = f"{where}.goal[{k}]"
            if not (isinstance(g, list) and g and all(isinstance(x, str) for x in g)):
                problems.add(mpath, gf, "expected [predicate, arg, ...]")
                continue
            missing = [a for a in g[1:] if a not in type_of]
            if missing:
                problems.add(mpath, gf, f"object {missing[0]!r} is not in the trajectory's objects")
            if goal_arity is not None:
                if g[0] not in goal_arity:
                    problems.add(mpath, gf, f"goal predicate {g[0]!r} is not a given predicate of the domain")
                elif len(g) - 1 != goal_arity[g[0]]:
                    problems.add(mpath, gf, f"{g[0]} takes {goal_arity[g[0]]} arguments, got {len(g) - 1}")
    for k, aj in enumerate(acts_j):
        _check_action(mpath, f"{where}.actions[{k}]", aj, type_of, specs, problems)
    if not isinstance(e.get("meta", {}), (dict, type(None))):
        problems.add(mpath, f"{where}.meta", "expected an object")
    if bad or not isinstance(file, str):
        return None
    return file, objects, len(acts_j)


def _check_action(mpath: Path, fld: str, aj: Any, type_of: Mapping[str, str],
                  specs: Mapping[str, ControllerSpec], problems: _Problems) -> None:
    """One action: controller known, arity, argument types, parameter count, finite and in the box."""
    if not isinstance(aj, dict):
        problems.add(mpath, fld, "expected {\"controller\", \"objects\", \"params\"}")
        return
    c, args, ps = aj.get("controller"), aj.get("objects"), aj.get("params")
    if not isinstance(c, str):
        problems.add(mpath, f"{fld}.controller", "missing or not a string")
        return
    if not _str_list(args):
        problems.add(mpath, f"{fld}.objects", "expected a list of object names")
        return
    if not (isinstance(ps, list) and all(_is_number(p) for p in ps)):
        problems.add(mpath, f"{fld}.params", "expected a list of numbers")
        return
    unknown = [a for a in args if a not in type_of]
    if unknown:
        problems.add(mpath, f"{fld}.objects", f"object {unknown[0]!r} is not in the trajectory's objects")
        return
    spec = specs.get(c)
    if spec is None:
        if specs:
            problems.add(mpath, f"{fld}.controller", f"controller {c!r} is not declared "
                         f"(known: {', '.join(sorted(specs))})")
        return
    if len(args) != len(spec.arg_types):
        problems.add(mpath, f"{fld}.objects",
                     f"{c} takes {len(spec.arg_types)} objects {list(spec.arg_types)}, got {len(args)}: {args}")
        return
    got = [type_of[a] for a in args]
    if tuple(got) != spec.arg_types:
        wrong = next(k for k, (t, want) in enumerate(zip(got, spec.arg_types, strict=True)) if t != want)
        problems.add(mpath, f"{fld}.objects", f"{c} takes {list(spec.arg_types)}, got types {got} "
                     f"(object {args[wrong]} is a {got[wrong]}, not a {spec.arg_types[wrong]})")
        return
    box = spec.params
    if len(ps) != box.dim:
        problems.add(mpath, f"{fld}.params", f"{c} takes {box.dim} parameters {list(box.names)}, got {len(ps)}")
        return
    bad_params: list[str] = []  # one problem per action, naming every offending dimension
    for name, p, lo, hi in zip(box.names, ps, box.low, box.high, strict=True):
        tol = PARAM_TOLERANCE * max(1.0, hi - lo)
        if not math.isfinite(p):
            bad_params.append(f"{c} parameter {name} is {p}")
        elif not (lo - tol <= p <= hi + tol):
            bad_params.append(f"{c} parameter {name} = {p:g} is outside its box [{lo:g}, {hi:g}] (tolerance {tol:g})")
    if bad_params:
        problems.add(mpath, f"{fld}.params", "; ".join(bad_params))


def _load_arrays(path: Path, data: bytes, problems: _Problems) -> dict[str, np.ndarray] | None:
    """Every array of an ``.npz`` from its bytes, or None (with a problem) when the file is unreadable."""
    if not data:
        problems.add(path, "npz", "empty file (0 bytes); expected a zip of .npy arrays")
        return None
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                problems.add(path, "npz", "a single .npy array, expected a zip of .npy arrays (.npz)")
                return None
            names = list(z.files)
            arrays: dict[str, np.ndarray] = {}
            for key in names:
                try:
                    arrays[key] = z[key]
                except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
                    problems.add(path, key, f"cannot read the array: the file is truncated or corrupt ({err})")
                    return None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        problems.add(path, "npz", f"not a readable .npz (truncated or corrupt: {err})")
        return None
    return arrays


def _first_nonfinite(a: np.ndarray) -> tuple[tuple[int, ...], float, int]:
    """Index and value of the first NaN/inf of ``a`` and how many there are."""
    bad = ~np.isfinite(a)
    idx = tuple(int(x) for x in np.argwhere(bad)[0])
    return idx, float(a[idx]), int(bad.sum())


def _check_npz(
    path: Path, data: bytes, i: int, objects: Sequence[tuple[str, str]], n_states: int,
    fnames: Mapping[str, tuple[str, ...]], points: dict[str, _Modality], crops: dict[str, _Modality],
    images: _Modality, problems: _Problems,
) -> None:
    """The arrays of trajectory ``i`` (see the module docstring); records which objects carry point
    sets and crops for the dataset-wide checks."""
    arrays = _load_arrays(path, data, problems)
    if arrays is None:
        return
    by_type: dict[str, list[str]] = {}
    for name, tname in objects:
        by_type.setdefault(tname, []).append(name)
    type_of = dict(objects)
    for tname, names in by_type.items():
        key = f"features/{tname}"
        a = arrays.get(key)
        if a is None:
            problems.add(path, key, f"missing (trajectory {i} has objects {names} of type {tname})")
            continue
        want = (n_states, len(names), len(fnames[tname]))
        if a.shape != want:
            problems.add(path, key, f"shape {a.shape}, expected {want} (states, objects of type {tname} "
                         f"{names}, features {list(fnames[tname])})")
            continue
        if not np.issubdtype(a.dtype, np.floating):
            problems.add(path, key, f"dtype {a.dtype}, expected float32")
            continue
        if not np.isfinite(a).all():
            (s, j, f), v, count = _first_nonfinite(a)
            problems.add(path, key, f"trajectory {i}, state {s}, object {names[j]}, feature "
                         f"'{fnames[tname][f]}' is {v} ({count} non-finite value{'s' if count > 1 else ''} "
                         "in this array)")
    for key, a in arrays.items():
        kind, _, name = key.partition("/")
        if kind == "features":
            if name not in fnames:
                problems.add(path, key, f"type {name!r} is not declared in 'types'")
            continue
        if kind in ("points", "crops"):
            if name not in type_of:
                problems.add(path, key, f"object {name!r} is not in the trajectory's objects")
                continue
            if kind == "points":
                _check_points(path, key, i, name, a, n_states, problems)
            else:
                _check_crop(path, key, name, type_of[name], a, n_states, crops, problems)
        elif key == "image":
            if a.ndim != 4 or a.shape[0] != n_states or a.shape[3] != 3 or a.dtype != np.uint8:
                problems.add(path, key, f"shape {a.shape} dtype {a.dtype}, expected uint8 ({n_states}, H, W, 3)")
        else:
            problems.add(path, key, "unknown array (expected features/, points/, crops/ or image)")
    for name, tname in objects:
        points.setdefault(tname, _Modality()).saw((str(path), name), f"points/{name}" in arrays)
        crops.setdefault(tname, _Modality()).saw((str(path), name), f"crops/{name}" in arrays)
    images.saw((str(path), ""), "image" in arrays)


def _check_points(path: Path, key: str, i: int, name: str, a: np.ndarray, n_states: int,
                  problems: _Problems) -> None:
    if a.ndim != 3 or a.shape[0] != n_states or a.shape[2] != 2:
        problems.add(path, key, f"object {name}: shape {a.shape}, expected ({n_states}, P, 2) "
                     "(states, points, x/y)")
    elif not np.issubdtype(a.dtype, np.floating):
        problems.add(path, key, f"object {name}: dtype {a.dtype}, expected float32")
    elif not np.isfinite(a).all():
        (s, p, _), v, count = _first_nonfinite(a)
        problems.add(path, key, f"object {name}: trajectory {i}, state {s}, point {p} is {v} "
                     f"({count} non-finite value{'s' if count > 1 else ''})")


def _check_crop(path: Path, key: str, name: str, tname: str, a: np.ndarray, n_states: int,
                crops: dict[str, _Modality], problems: _Problems) -> None:
    if a.ndim != 4 or a.shape[0] != n_states or a.shape[3] != 3 or a.dtype != np.uint8:
        problems.add(path, key, f"object {name}: shape {a.shape} dtype {a.dtype}, expected uint8 "
                     f"({n_states}, H, W, 3)")
        return
    crops.setdefault(tname, _Modality()).sizes.setdefault((int(a.shape[1]), int(a.shape[2])), (str(path), name))
