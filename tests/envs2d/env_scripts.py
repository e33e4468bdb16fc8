"""Scripted actions and oracle-atom checks, for the tests of one env's physics."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from envs2d.base import Classifier, Env, EnvTask
from unipred_pddl.data import Action, State


def run(env: Env, state: State, *steps: tuple[str, tuple[str, ...], tuple[float, ...]]) -> State:
    """The state after ``(controller, objects, params)`` steps from ``state``."""
    for c, objs, p in steps:
        state = env.step(state, Action.make(c, objs, p))
    return state


def holds(classifiers: Mapping[str, Classifier], state: State, name: str, *objs: str) -> bool:
    """Whether the atom ``(name, *objs)`` holds in ``state`` by ``classifiers[name]``."""
    return classifiers[name](state, tuple(state.obj(o) for o in objs))


def seeded_task(env: Env, split: str, k: int, seed: int = 3) -> tuple[EnvTask, np.random.Generator]:
    """Task ``k`` of ``split`` sampled from ``rng([seed, k])``, and that generator (for the oracle)."""
    rng = np.random.default_rng([seed, k])
    return env.sample_task(split, rng), rng
