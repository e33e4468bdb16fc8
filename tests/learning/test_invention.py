"""The invention loop with the enumerate proposer: recovery, metrics, checkpoint and resume."""

from __future__ import annotations

import json

import numpy as np
import pytest
from toyworld import make_dataset, truth_hand_empty, truth_holding

from unipred_pddl.learning import EnumerateConfig, EnumerateProposer, build_context
from unipred_pddl.learning.classifiers import TrainConfig
from unipred_pddl.learning.config_io import config_from_json
from unipred_pddl.learning.invention import (
    InventionConfig,
    PredicatePool,
    given_truth_tables,
    invent_predicates,
    make_proposer,
    redundant_with_given,
)
from unipred_pddl.logic import GroundAtom, Predicate, PredicateKind, Variable

CFG = InventionConfig(train=TrainConfig(epochs=50, batch_transitions=16, seed=0))
SIGS = (("ball", "robot"), ("robot",))


@pytest.fixture(scope="module")
def data():
    return make_dataset(n_traj=12, n_balls=3, steps=12, seed=0)


@pytest.fixture(scope="module")
def full(data):
    return invent_predicates(data, EnumerateProposer(EnumerateConfig(signatures=SIGS)), (), CFG)


def agreement(entry, truth, states, order) -> float:
    res = entry.classifier.probabilities_batch(states)
    hits = [(p >= 0.5) == truth(s, tuple(objs[i] for i in order))
            for s, (g, ps) in zip(states, res, strict=True) for objs, p in zip(g, ps, strict=True)]
    return float(np.mean(hits))


def test_enumerate_prunes_with_data_and_loss(data) -> None:
    ctx = build_context(data)
    prop = EnumerateProposer()
    sigs = {s.types: s for s in prop.signatures(ctx)}
    # move(r) never touches a ball: fixed to "no effect" for every ball signature
    assert sigs[("ball",)].fixed == ("move",) and sigs[("ball", "robot")].branching == ("pick", "place")
    first = prop.propose(ctx, invent_predicates(data, prop, (), InventionConfig(max_iterations=0)).history)
    assert first and len({h.types for h in first}) == 1  # one signature per proposal: one stacked model
    assert any(not h.is_complete for h in first)
    # a tiny budget: after a few trainings the tree has pruned subtrees
    pool = invent_predicates(data, prop, (), InventionConfig(max_trainings=10, train=TrainConfig(epochs=20)))
    m = pool.metrics
    # a retraining (without then with positions, or with weight decay) is one training more
    assert m["classifier_trainings"] == 10
    assert len(pool.history) + m["retrained_with_positions"] + m["retrained_with_weight_decay"] + \
        m["retrained_without_near_inputs"] + m["retrained_with_restarts"] == 10
    assert prop.tree_size(ctx) > 10


def test_invention_recovers_hidden_predicates(full) -> None:
    pool = full
    m = pool.metrics
    assert m["classifier_trainings"] == len(pool.history) + m["retrained_with_positions"] + \
        m["retrained_with_weight_decay"] + m["retrained_without_near_inputs"] + m["retrained_with_restarts"] \
        and len(pool.history) > 0 \
        and m["tau_predinv_s"] > 0
    assert m["stop"] == "proposer exhausted"
    assert all(e.hypothesis.is_complete and e.val_loss < CFG.accept_threshold for e in pool.entries)
    assert all(e.predicate.kind is PredicateKind.BASIC for e in pool.entries)
    test_states = [s for tr in make_dataset(n_traj=3, n_balls=4, steps=10, seed=7).trajectories for s in tr.states]
    best_holding = max((agreement(e, truth_holding, test_states, (1, 0)) for e in pool.entries
                        if e.hypothesis.types == ("ball", "robot")), default=0.0)
    best_empty = max((agreement(e, truth_hand_empty, test_states, (0,)) for e in pool.entries
                      if e.hypothesis.types == ("robot",)), default=0.0)
    assert best_holding > 0.97 and best_empty > 0.97
    # wrong effect vectors are tried and rejected; scores order by loss
    rejected = [e for e in pool.history if e.hypothesis.is_complete and not e.accepted]
    assert rejected and max(e.score for e in rejected) < min(e.score for e in pool.history if e.accepted) + 1e-9
    # the classifier grounds states for the rest of the pipeline
    e = pool.entries[0]
    atoms = e.classifier.ground_states(test_states[:3])
    assert len(atoms) == 3 and all(isinstance(a, GroundAtom) and a.predicate == e.predicate
                                   for s in atoms for a in s)


def test_resume_retrains_nothing_finished(data, full, tmp_path) -> None:
    prop = EnumerateProposer(EnumerateConfig(signatures=SIGS))
    part = invent_predicates(data, prop, (), InventionConfig(max_trainings=7, train=CFG.train), tmp_path)
    assert part.metrics["classifier_trainings"] == 7 and PredicatePool.exists(tmp_path)
    resumed = invent_predicates(data, prop, (), CFG, tmp_path)
    assert resumed.metrics["classifier_trainings"] == full.metrics["classifier_trainings"]
    # the interruption cut a proposal batch, so the order may differ, never what was trained
    assert sorted(h.hypothesis.key for h in resumed.history) == sorted(h.hypothesis.key for h in full.history)
    assert len({h.hypothesis.key for h in resumed.history}) == len(resumed.history)
    assert sorted(e.name for e in resumed.entries) == sorted(e.name for e in full.entries)
    # a further call finds nothing to do and trains nothing
    again = invent_predicates(data, prop, (), CFG, tmp_path)
    assert again.metrics["classifier_trainings"] == full.metrics["classifier_trainings"]
    # same seeds → same classifiers, trained before or after the interruption
    s = data.trajectories[0].states[4]
    by_name = {e.name: e for e in full.entries}
    for a in resumed.entries:
        b = by_name[a.name]
        assert np.allclose(a.classifier.probabilities(s)[1], b.classifier.probabilities(s)[1], atol=1e-4)
    doc = json.loads((tmp_path / "invention.json").read_text())
    assert len(doc["pool"]) == len(full.entries) and doc["metrics"]["classifier_trainings"] > 7
    loaded = PredicatePool.load(tmp_path)
    assert [e.predicate for e in loaded.entries] == [e.predicate for e in resumed.entries]
    assert loaded.entries[0].classifier.predicate == loaded.entries[0].predicate


def test_config_from_json_and_proposer_registry() -> None:
    c = config_from_json(InventionConfig, {"accept_threshold": 0.01, "train": {
        "epochs": 7, "hidden": [8], "encoders": {"ball": {"kind": "pointnet"}}}})
    assert c.train.epochs == 7 and c.accept_threshold == 0.01 and c.train.hidden == (8,)
    assert c.train.encoder("ball").kind == "pointnet" and c.train.encoder("robot").kind == "vector"
    with pytest.raises(ValueError, match="unknown option epoch"):
        config_from_json(InventionConfig, {"epoch": 3})
    proposer = make_proposer("enumerate", {"max_arity": 1})
    assert isinstance(proposer, EnumerateProposer) and proposer.config.max_arity == 1
    with pytest.raises(ValueError, match="unknown proposer"):
        make_proposer("nope")


def test_predicates_equal_to_a_given_one_or_its_negation_are_redundant(data, full) -> None:
    # given: held(b) (= holding(b, r) without the robot argument) and busy(r) (= ¬hand-empty(r))
    held = Predicate("held", (Variable("?b", ("ball",)),), PredicateKind.GOAL)
    busy = Predicate("busy", (Variable("?r", ("robot",)),), PredicateKind.GOAL)
    given = {"held": lambda s, o: truth_holding(s, (None, o[0])),
             "busy": lambda s, o: not truth_hand_empty(s, o)}
    prop = EnumerateProposer(EnumerateConfig(signatures=SIGS))
    pool = invent_predicates(data, prop, (held, busy), CFG, given_classifiers=given)
    # without the given classifiers the same run accepts holding and hand-empty (the `full` pool)
    assert {e.hypothesis.types for e in full.entries} == set(SIGS)
    assert len(pool) == 0 and pool.metrics["redundant_given"] >= 2
    why = {e.name for e in pool.history if e.name.startswith("=given")}
    assert "=given held(x0)" in why and "=given not busy(x0)" in why
    # the check itself: a classifier that reproduces a given predicate matches it, a given predicate
    # constant on the states or of another type matches nothing
    states = [s for tr in data.trajectories for s in tr.states]
    holding = next(e for e in full.entries if e.hypothesis.types == ("ball", "robot")
                   and agreement(e, truth_holding, states, (1, 0)) > 0.99)
    tables = given_truth_tables(states, (held, busy), given)
    assert redundant_with_given(holding.classifier, states, tables, 0.99) == "held(x0)"
    assert redundant_with_given(holding.classifier, states, tables[1:], 0.99) is None
    never = given_truth_tables(states, (held,), {"held": lambda s, o: False})
    assert redundant_with_given(holding.classifier, states, never, 0.5) is None
