"""Observed states, ground controller steps and trajectories: what learning reads.

A ``State`` is object-centric: every object has a feature vector whose entries are named by its
type's ``feature_names``; objects may also carry a 2D point set (outline) and an RGB crop, and the
state may hold the full-scene image. ``hidden`` is simulator-only information (e.g. where dirt
spots lie) that environments need for ``step`` but that learning must never read: it is dropped
by ``observation()`` and never written to a dataset.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from unipred_pddl.logic import Object


def _frozen_array(a: Any, dtype: type) -> np.ndarray:
    arr: np.ndarray = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class State:
    """Per-object features (+ optional point sets, crops, scene image) of one moment.

    ``features[name]`` is a read-only float32 vector of ``feature_names[type]`` entries, where
    ``type`` is the object's first declared type.
    """

    objects: tuple[Object, ...]
    features: Mapping[str, np.ndarray]
    feature_names: Mapping[str, tuple[str, ...]]
    points: Mapping[str, np.ndarray] = field(default_factory=dict)
    crops: Mapping[str, np.ndarray] = field(default_factory=dict)
    image: np.ndarray | None = None
    hidden: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        feats: dict[str, np.ndarray] = {}
        for o in self.objects:
            if o.name not in self.features:
                raise ValueError(f"state has no features for object {o.name}")
            names = self.feature_names.get(o.type)
            if names is None:
                raise ValueError(f"state has no feature names for type {o.type} (object {o.name})")
            v = _frozen_array(self.features[o.name], np.float32).reshape(-1)
            if v.shape[0] != len(names):
                raise ValueError(
                    f"object {o.name}: {v.shape[0]} features, type {o.type} declares {len(names)}"
                )
            feats[o.name] = v
        object.__setattr__(self, "features", MappingProxyType(feats))
        object.__setattr__(self, "feature_names", MappingProxyType(
            {k: tuple(v) for k, v in self.feature_names.items()}))
        object.__setattr__(self, "points", MappingProxyType(
            {k: _frozen_array(v, np.float32).reshape(-1, 2) for k, v in self.points.items()}))
        object.__setattr__(self, "crops", MappingProxyType(
            {k: _frozen_array(v, np.uint8) for k, v in self.crops.items()}))
        if self.image is not None:
            object.__setattr__(self, "image", _frozen_array(self.image, np.uint8))
        object.__setattr__(self, "hidden", MappingProxyType(dict(self.hidden)))

    def __reduce__(self) -> tuple[type[State], tuple[Any, ...]]:
        # mapping proxies do not pickle: rebuild from plain dicts (multiprocessing, caches)
        return (State, (self.objects, dict(self.features), dict(self.feature_names), dict(self.points),
                        dict(self.crops), self.image, dict(self.hidden)))

    # -- lookup -----------------------------------------------------------------------------
    def obj(self, name: str) -> Object:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"no object {name} in state")

    def objects_of_type(self, type_name: str) -> tuple[Object, ...]:
        return tuple(o for o in self.objects if type_name in o.types)

    def vector(self, obj: Object | str) -> np.ndarray:
        return self.features[obj if isinstance(obj, str) else obj.name]

    def get(self, obj: Object | str, feature: str) -> float:
        o = self.obj(obj) if isinstance(obj, str) else obj
        try:
            i = self.feature_names[o.type].index(feature)
        except ValueError:
            raise KeyError(f"type {o.type} has no feature {feature}") from None
        return float(self.features[o.name][i])

    def matrix(self, type_name: str) -> np.ndarray:
        """Features of every object whose first type is ``type_name``: float32 [n, K]."""
        objs = [o for o in self.objects if o.type == type_name]
        k = len(self.feature_names.get(type_name, ()))
        if not objs:
            return np.zeros((0, k), np.float32)
        return np.stack([self.features[o.name] for o in objs])

    # -- derived states ---------------------------------------------------------------------
    def with_features(self, updates: Mapping[str, Mapping[str, float]]) -> State:
        """A copy where ``updates[object][feature] = value`` (unnamed entries unchanged)."""
        feats = {k: v.copy() for k, v in self.features.items()}
        for name, changes in updates.items():
            o = self.obj(name)
            names = self.feature_names[o.type]
            for f, val in changes.items():
                feats[name][names.index(f)] = val
        return replace(self, features=feats)

    def with_hidden(self, **hidden: Any) -> State:
        return replace(self, hidden={**self.hidden, **hidden})

    def observation(self) -> State:
        """The state as learning sees it: no simulator-only information."""
        return replace(self, hidden={}) if self.hidden else self

    def allclose(self, other: State, atol: float = 1e-5) -> bool:
        if [o.name for o in self.objects] != [o.name for o in other.objects]:
            return False
        return all(np.allclose(self.features[n], other.features[n], atol=atol) for n in self.features)

    def equal(self, other: State) -> bool:
        """Bit-identical observation (features, points, crops, image); for determinism checks."""
        if [repr(o) for o in self.objects] != [repr(o) for o in other.objects]:
            return False

        def same(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]) -> bool:
            return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)

        if not (same(self.features, other.features) and same(self.points, other.points)
                and same(self.crops, other.crops)):
            return False
        if self.image is None or other.image is None:
            return self.image is None and other.image is None
        return np.array_equal(self.image, other.image)

    def pretty(self) -> str:
        lines = []
        for o in self.objects:
            names = self.feature_names[o.type]
            vals = ", ".join(f"{n}={v:.3g}" for n, v in zip(names, self.features[o.name], strict=True))
            lines.append(f"{o.name}:{o.type} {vals}")
        return "\n".join(lines)


@dataclass(frozen=True, slots=True)
class Action:
    """A ground controller: its name, the object names it is bound to, continuous parameters."""

    controller: str
    objects: tuple[str, ...]
    params: tuple[float, ...] = ()

    @staticmethod
    def make(controller: str, objects: Sequence[Object | str], params: Sequence[float] | np.ndarray = ()) -> Action:
        return Action(controller, tuple(o if isinstance(o, str) else o.name for o in objects),
                      tuple(float(p) for p in np.asarray(params, dtype=np.float64).reshape(-1)))

    @property
    def param_array(self) -> np.ndarray:
        return np.asarray(self.params, dtype=np.float32)

    def __str__(self) -> str:
        ps = ", ".join(f"{p:.3g}" for p in self.params)
        return f"{self.controller}({', '.join(self.objects)}; [{ps}])"


GroundController = Action

GoalAtom = tuple[str, ...]
"""A ground atom as names: ``("in-box", "toy1", "box1")``."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """States ``s0..sT``, actions ``a1..aT`` (``states[i+1] = step(states[i], actions[i])``), goal."""

    objects: tuple[Object, ...]
    states: tuple[State, ...]
    actions: tuple[Action, ...]
    goal: tuple[GoalAtom, ...]
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "actions", tuple(self.actions))
        object.__setattr__(self, "goal", tuple(tuple(g) for g in self.goal))
        if len(self.states) != len(self.actions) + 1:
            raise ValueError(f"a trajectory needs one more state than actions, got "
                             f"{len(self.states)} states and {len(self.actions)} actions")

    def __len__(self) -> int:
        return len(self.actions)

    def transitions(self) -> list[tuple[State, Action, State]]:
        return [(self.states[i], a, self.states[i + 1]) for i, a in enumerate(self.actions)]
