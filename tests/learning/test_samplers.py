"""Learned samplers: a single Gaussian where the demonstrated parameters form one bump, a mixture
where they do not (a ring around a target), in the frame of an argument whose features are named
like the parameters where that explains them better, all chosen on held-out pairs; save/load keeps
the choice."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from unipred_pddl.data import ControllerSpec, ParamSpace, State
from unipred_pddl.learning.samplers import ParamSampler, SamplerConfig, fit_sampler
from unipred_pddl.logic import Object

SPEC = ControllerSpec("go-near", ("target",), ParamSpace.of(x=(0.0, 10.0), y=(0.0, 10.0)))
TARGET = Object("t", ("target",))
NAMES = {"target": ("x", "y")}


def _state(xy: np.ndarray) -> State:
    return State((TARGET,), {"t": np.asarray(xy, np.float32)}, NAMES)


def _ring(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Demonstrations go anywhere 1.5-2.5 away from the target, at any angle."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(3.0, 7.0, (n, 2))
    r, a = rng.uniform(1.5, 2.5, n), rng.uniform(-np.pi, np.pi, n)
    return t.astype(np.float32), (t + np.stack([r * np.cos(a), r * np.sin(a)], 1)).astype(np.float32)


def _bump(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Demonstrations go one unit to the right of the target, give or take a little."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(3.0, 7.0, (n, 2))
    return t.astype(np.float32), (t + np.array([1.0, 0.0]) + rng.normal(0.0, 0.1, (n, 2))).astype(np.float32)


def _distances(sampler: ParamSampler, seed: int, draws: int) -> tuple[float, np.ndarray]:
    """The mean proposal's distance to a fresh target, and the distances of ``draws`` proposals."""
    rng = np.random.default_rng(seed)
    t = np.array([5.0, 5.0])
    s = _state(t)
    first = float(np.linalg.norm(sampler.propose(s, [TARGET], rng, 0) - t))
    return first, np.array([np.linalg.norm(sampler.sample(s, [TARGET], rng) - t) for _ in range(draws)])


def test_a_ring_of_demonstrations_gets_a_mixture_whose_first_proposal_lies_on_the_ring() -> None:
    x, y = _ring(300, seed=0)
    conditional_only = SamplerConfig(seed=0, uniform_mix=0.0, marginal_mix=0.0)  # those ignore the ring by design
    mixture = fit_sampler(SPEC, x, y, conditional_only, {(0, (0, 1)): x})
    single = fit_sampler(SPEC, x, y, replace(conditional_only, components=(1,), frames=False))
    assert mixture.components > 1 and single.components == 1
    assert mixture.frame is not None and mixture.frame.arg == 0 and single.frame is None
    first, draws = _distances(mixture, 1, 400)
    single_first, single_draws = _distances(single, 1, 400)
    assert 1.2 < first < 2.8
    assert single_first < 1.0  # a single Gaussian's mean is the ring's centre: the target itself
    on_ring, single_on_ring = (float(np.mean((d > 1.2) & (d < 2.8))) for d in (draws, single_draws))
    assert on_ring > single_on_ring + 0.15, (on_ring, single_on_ring)  # measured: 0.73 against 0.53


def test_one_bump_keeps_a_single_gaussian() -> None:
    x, y = _bump(200, seed=0)
    sampler = fit_sampler(SPEC, x, y, SamplerConfig(seed=0, frames=False))
    assert sampler.components == 1
    assert abs(_distances(sampler, 2, 1)[0] - 1.0) < 0.3


def test_parameters_named_like_an_arguments_features_are_offered_that_arguments_frame() -> None:
    from unipred_pddl.data import Action, Dataset, Trajectory
    from unipred_pddl.learning.samplers import learn_samplers, reference_features
    from unipred_pddl.logic import Type

    x, y = _ring(80, seed=5)
    trajs = [Trajectory((TARGET,), (_state(t), _state(t)), (Action("go-near", ("t",), tuple(map(float, p))),), ())
             for t, p in zip(x, y, strict=True)]
    ds = Dataset("ring", (Type("target", ("object",), ("x", "y")),), trajs, (SPEC,))
    refs = reference_features(ds, SPEC)
    assert list(refs) == [(0, (0, 1))] and np.allclose(refs[0, (0, 1)], x)
    other = ControllerSpec("turn", ("target",), ParamSpace.of(angle=(-3.2, 3.2)))
    assert reference_features(ds, other) == {}  # no feature named "angle"
    [sampler] = learn_samplers(ds, (SPEC,), SamplerConfig(seed=0)).values()
    assert 1.2 < _distances(sampler, 3, 1)[0] < 2.8


@pytest.mark.parametrize("make", [_ring, _bump])
def test_save_and_load_keep_the_sampler(make) -> None:  # type: ignore[no-untyped-def]
    x, y = make(120, seed=3)
    a = fit_sampler(SPEC, x, y, replace(SamplerConfig(seed=1), epochs=60))
    b = ParamSampler.from_json(json.loads(json.dumps(a.to_json())), SPEC)
    assert b.components == a.components and b.config == a.config
    s = _state(np.array([4.0, 6.0]))
    assert np.allclose(a.propose(s, [TARGET], np.random.default_rng(0), 0),
                       b.propose(s, [TARGET], np.random.default_rng(0), 0))
    assert np.allclose(a.sample(s, [TARGET], np.random.default_rng(5)), b.sample(s, [TARGET], np.random.default_rng(5)))


def test_a_sampler_saved_before_mixtures_loads_as_a_single_gaussian() -> None:
    x, y = _bump(60, seed=4)
    d = fit_sampler(SPEC, x, y, replace(SamplerConfig(seed=0, components=(1,)), epochs=30)).to_json()
    d.pop("components")
    d["config"].pop("components")
    d["config"].pop("mixture_margin")
    old = ParamSampler.from_json(d, SPEC)
    assert old.components == 1
    assert old.propose(_state(np.array([5.0, 5.0])), [TARGET], np.random.default_rng(0), 0).shape == (2,)
