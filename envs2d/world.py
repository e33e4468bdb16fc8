"""A state's features as mutable dicts, for writing transitions in place.

Envs whose physics reads and writes named features (Table Clean, Blocks, Satellites) copy a
state into a ``World``, change its ``{object: {feature: value}}`` dicts, and turn it back into
the next state; ``state_from_dicts`` is the inverse of ``feature_dicts``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from unipred_pddl.data import State
from unipred_pddl.logic import Object

__all__ = ["FeatureDicts", "World", "feature_dicts", "object_features", "state_from_dicts"]

FeatureDicts = dict[str, dict[str, float]]
"""``{object: {feature: value}}``: a mutable copy of a state's features (see ``feature_dicts``)."""


def object_features(state: State, obj: Object) -> dict[str, float]:
    """``{feature: value}`` of one object of a state (a copy)."""
    return dict(zip(state.feature_names[obj.type], state.features[obj.name].tolist(), strict=True))


def feature_dicts(state: State) -> FeatureDicts:
    """Mutable ``{object: {feature: value}}`` copy of a state's features, for writing transitions."""
    return {o.name: object_features(state, o) for o in state.objects}


def state_from_dicts(
    objects: tuple[Object, ...], values: Mapping[str, Mapping[str, float]],
    feature_names: Mapping[str, tuple[str, ...]], hidden: Mapping[str, Any] | None = None,
) -> State:
    """The state whose features are ``values`` (the inverse of ``feature_dicts``)."""
    feats = {o.name: np.array([values[o.name][f] for f in feature_names[o.type]], np.float32)
             for o in objects}
    return State(objects, feats, feature_names, hidden=hidden or {})


@dataclass
class World:
    """A mutable copy of a state, for writing a transition in place: the features by object
    (``values``) and the simulator-only data (``hidden``); ``to_state`` makes the next state."""

    state: State
    values: FeatureDicts
    hidden: dict[str, Any]

    @staticmethod
    def of(state: State) -> World:
        return World(state, feature_dicts(state), dict(state.hidden))

    def names(self, type_name: str) -> list[str]:
        """The names of the state's objects of type ``type_name``, in the state's order."""
        return [o.name for o in self.state.objects_of_type(type_name)]

    def to_state(self) -> State:
        return state_from_dicts(self.state.objects, self.values, self.state.feature_names, self.hidden)
