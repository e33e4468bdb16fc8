"""Blocks: the relational ``on`` is recovered by enumerate + invention (oracle only evaluates)."""

from __future__ import annotations

import pytest
from oracle_match import best_oracle_match

from unipred_pddl.learning import EnumerateConfig, EnumerateProposer
from unipred_pddl.learning.classifiers import TrainConfig
from unipred_pddl.learning.invention import InventionConfig, invent_predicates

envs2d = pytest.importorskip("envs2d.registry")
oracle_mod = pytest.importorskip("envs2d.oracle")


def _found(demos: int, signatures: tuple[tuple[str, ...], ...] | None) -> tuple[dict[str, float], dict]:
    env = envs2d.make_env("blocks")
    ds, _ = oracle_mod.collect_demos(env, "train", demos, 0)
    test, _ = oracle_mod.collect_demos(env, "test", 5, 1000)  # more blocks than in training
    states = [s for tr in test.trajectories for s in tr.states]
    pool = invent_predicates(ds, EnumerateProposer(EnumerateConfig(signatures=signatures)), env.given_predicates,
                             InventionConfig(train=TrainConfig(epochs=100, seed=0)))
    found: dict[str, float] = {}
    for e in pool.entries:
        name, frac = best_oracle_match(env, e.classifier, states)
        name = name.removeprefix("not ")
        found[name] = max(found.get(name, 0.0), frac)
    return found, pool.metrics


def test_blocks_on_is_recovered() -> None:
    found, _ = _found(30, (("block", "block"),))
    assert found.get("on", 0.0) > 0.99, found


@pytest.mark.slow
def test_blocks_full_enumeration() -> None:
    found, metrics = _found(50, None)
    for name in ("on", "holding", "hand-empty", "ontable"):
        assert found.get(name, 0.0) > 0.99, (name, found)
    assert metrics["stop"] == "proposer exhausted"
