"""Unlabeled object crops for pretraining the built-in image encoder (``unipred pretrain-encoder``).

Crops come from what an environment's ``observe`` shows: the initial states of tasks sampled from
a split (the train split by default; the test split is never used for pretraining) and the states
of random controller executions from them (random ground controllers with parameters drawn
uniformly from their boxes; each step takes the first one that changes the state, so items do get
picked and placed and dividers moved). No oracle, plan, atom or hidden
state is read: only pixels.
"""

from __future__ import annotations

import hashlib
import itertools
from collections.abc import Sequence

import numpy as np

from unipred_pddl.data import Action, State

from .base import Env
from .registry import make_env


def random_action(env: Env, state: State, rng: np.random.Generator) -> Action | None:
    """A random ground controller of the state's objects with uniformly drawn parameters."""
    specs = list(env.controllers)
    for _ in range(20):
        c = specs[int(rng.integers(len(specs)))]
        pools = [[o.name for o in state.objects if t in o.types] for t in c.arg_types]
        if any(not p for p in pools):
            continue
        objs = [p[int(rng.integers(len(p)))] for p in pools]
        if len(set(objs)) != len(objs):
            continue
        return Action.make(c.name, objs, c.params.sample(rng).tolist())
    return None


def random_step(env: Env, state: State, rng: np.random.Generator, tries: int = 40) -> State:
    """The state after a random action that changes something: random ground controllers are tried
    until one does (infeasible ones change nothing), at most ``tries`` of them."""
    for _ in range(tries):
        a = random_action(env, state, rng)
        if a is None:
            break
        nxt = env.step(state, a)
        if any(not np.array_equal(nxt.features[o], state.features[o]) for o in state.features):
            return nxt
    return state


def _resize(crop: np.ndarray, size: int) -> np.ndarray:
    if crop.shape[:2] == (size, size):
        return crop
    from PIL import Image

    return np.asarray(Image.fromarray(crop).resize((size, size), Image.Resampling.BILINEAR))


def collect_crops(envs: Sequence[str], samples: int, seed: int = 0, split: str = "train", steps: int = 12,
                  size: int = 64) -> np.ndarray:
    """``samples`` distinct crops uint8 [samples, size, size, 3], in equal shares from ``envs``
    (each resized to ``size`` when its crops have another size). Deterministic in ``seed``."""
    if split == "test":
        raise ValueError("pretraining crops come from the train split only")
    out: list[np.ndarray] = []
    for e_i, name in enumerate(envs):
        env = make_env(name)
        want = samples // len(envs) + (1 if e_i < samples % len(envs) else 0)
        seen: set[bytes] = set()
        got: list[np.ndarray] = []
        for k in itertools.count():
            if len(got) >= want:
                break
            if k > 50 * want + 100:
                raise RuntimeError(f"{name}: could not collect {want} distinct crops")
            rng = np.random.default_rng([seed, e_i, k])
            task = env.sample_task(split, rng)
            state = task.init
            for step in range(steps + 1):
                if step:
                    state = random_step(env, state, rng)
                obs = env.observe(state)
                if not obs.crops:
                    raise ValueError(f"{name}: its observations have no object crops")
                for o in sorted(obs.crops):
                    c = _resize(np.asarray(obs.crops[o], np.uint8), size)
                    key = hashlib.blake2b(c.tobytes(), digest_size=16).digest()
                    if key not in seen:
                        seen.add(key)
                        got.append(c)
        order = np.random.default_rng([seed, e_i, 10**6]).permutation(len(got))[:want]
        out.extend(got[i] for i in sorted(order))
    return np.stack(out).astype(np.uint8)
