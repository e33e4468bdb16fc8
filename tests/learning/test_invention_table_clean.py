"""Table Clean: enumerate + invention recovers the oracle's dynamic predicates (oracle only evaluates)."""

from __future__ import annotations

import pytest
from oracle_match import best_oracle_match

from unipred_pddl.learning import EnumerateConfig, EnumerateProposer
from unipred_pddl.learning.classifiers import TrainConfig
from unipred_pddl.learning.invention import InventionConfig, invent_predicates

envs2d = pytest.importorskip("envs2d.registry")
oracle_mod = pytest.importorskip("envs2d.oracle")

# oracle dynamic predicates and the signatures (sorted parameter types) they live in
EXPECTED = {"holding-toy": ("robot", "toy"), "on-table": ("table", "toy"), "near": ("box", "robot"),
            "holding-towel": ("robot", "towel"), "towel-in-box": ("box", "towel")}


def _run(demos: int, signatures: tuple[tuple[str, ...], ...] | None, epochs: int):
    env = envs2d.make_env("table_clean")
    ds, _ = oracle_mod.collect_demos(env, "train", demos, 0)
    test, _ = oracle_mod.collect_demos(env, "test", 6, 1000)
    states = [s for tr in test.trajectories for s in tr.states]
    pool = invent_predicates(ds, EnumerateProposer(EnumerateConfig(signatures=signatures)), env.given_predicates,
                             InventionConfig(train=TrainConfig(epochs=epochs, seed=0)))
    found: dict[str, float] = {}
    for e in pool.entries:
        name, frac = best_oracle_match(env, e.classifier, states)
        name = name.removeprefix("not ")
        found[name] = max(found.get(name, 0.0), frac)
    return pool, found


def test_table_clean_recovers_dynamic_predicates_on_held_out_states() -> None:
    sigs = tuple(sorted(set(EXPECTED.values())))
    pool, found = _run(30, sigs, 80)
    for name in EXPECTED:
        assert found.get(name, 0.0) > 0.97, (name, found)
    assert pool.metrics["classifier_trainings"] == len(pool.history)


@pytest.mark.slow
def test_table_clean_full_enumeration() -> None:
    pool, found = _run(30, None, 100)
    assert pool.metrics["stop"] == "proposer exhausted"
    for name in (*EXPECTED, "hand-empty"):
        assert found.get(name, 0.0) > 0.97, (name, found)
