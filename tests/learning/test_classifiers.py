"""Batched (stacked, vmapped) training equals sequential training; classifiers recover the truth."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from toyworld import make_dataset, truth_hand_empty, truth_holding

from unipred_pddl.learning import ControllerEffect, DatasetIndex, EffectHypothesis, EffectKind
from unipred_pddl.learning.classifiers import (
    LearnedClassifier,
    TrainConfig,
    Trainer,
    train_hypotheses,
    train_sequential,
)

ADD, DEL = EffectKind.ADD, EffectKind.DELETE
HOLDING = EffectHypothesis(("robot", "ball"), (ControllerEffect("pick", ADD, (0, 1)),
                                               ControllerEffect("place", DEL, (0, 1))))
ONLY_ADD = EffectHypothesis(("robot", "ball"), (ControllerEffect("pick", ADD, (0, 1)),))
WRONG = EffectHypothesis(("robot", "ball"), (ControllerEffect("pick", DEL, (0, 1)),
                                             ControllerEffect("place", DEL, (0, 1))))
HAND_EMPTY = EffectHypothesis(("robot",), (ControllerEffect("pick", DEL, (0,)), ControllerEffect("place", ADD, (0,))))


@pytest.fixture(scope="module")
def toy() -> tuple:
    ds = make_dataset(n_traj=16, n_balls=3, steps=12, seed=0)
    return ds, DatasetIndex(ds)


def test_batched_training_equals_sequential(toy: tuple) -> None:
    _, index = toy
    cfg = TrainConfig(epochs=15, seed=3)
    hyps = [HOLDING, ONLY_ADD, WRONG, HOLDING.with_scope(("pick", "place"))]
    batched = train_hypotheses(Trainer(index, cfg), hyps)
    seq = train_sequential(Trainer(index, cfg), hyps)
    for b, s in zip(batched, seq, strict=True):
        assert b.hypothesis == s.hypothesis
        assert b.train_loss == pytest.approx(s.train_loss, rel=1e-4, abs=1e-6)
        assert b.val_loss == pytest.approx(s.val_loss, rel=1e-4, abs=1e-6)
        sb, ss = b.classifier.net.state_dict(), s.classifier.net.state_dict()
        assert sb.keys() == ss.keys()
        for k in sb:
            # float32 reductions differ between bmm and mm, and Adam turns a sign flip of a ~0 gradient
            # into a step of size lr: a few weights may drift by a few lr steps, nearly all agree to 1e-5
            diff = (sb[k] - ss[k]).abs()
            assert float(diff.max()) < 1e-2, k
            assert float((diff > 1e-5).float().mean()) < 0.05, k
        s0 = index.dataset.trajectories[0].states[5]
        assert np.allclose(b.classifier.probabilities(s0)[1], s.classifier.probabilities(s0)[1], atol=1e-4)
    # a hypothesis trains to the same result alone and inside a group
    alone = train_hypotheses(Trainer(index, cfg), [WRONG])[0]
    assert alone.val_loss == pytest.approx(batched[2].val_loss, rel=1e-4, abs=1e-6)


def test_correct_effects_train_to_low_loss_and_agree_with_truth(toy: tuple) -> None:
    _, index = toy
    trainer = Trainer(index, TrainConfig(epochs=60, seed=0))
    good, add_only, wrong, hand = train_hypotheses(trainer, [HOLDING, ONLY_ADD, WRONG, HAND_EMPTY])
    assert trainer.trainings == 4
    assert good.val_loss < 0.02 and hand.val_loss < 0.02
    assert add_only.val_loss > 10 * good.val_loss and wrong.val_loss > 10 * good.val_loss
    test = make_dataset(n_traj=3, n_balls=4, steps=10, seed=99)  # more objects than in training
    agree = total = 0
    for tr in test.trajectories:
        for s in tr.states:
            for objs, p in zip(*good.classifier.probabilities(s), strict=True):
                agree += (p >= 0.5) == truth_holding(s, objs)
                total += 1
            for objs, p in zip(*hand.classifier.probabilities(s), strict=True):
                agree += (p >= 0.5) == truth_hand_empty(s, objs)
                total += 1
    assert agree / total > 0.97


def test_classifier_save_load_roundtrip(toy: tuple, tmp_path) -> None:
    ds, index = toy
    r = train_hypotheses(Trainer(index, TrainConfig(epochs=2)), [HOLDING])[0]
    r.classifier.save(tmp_path / "c.pt")
    back = LearnedClassifier.load(tmp_path / "c.pt")
    s = ds.trajectories[0].states[2]
    g1, p1 = r.classifier.probabilities(s)
    g2, p2 = back.probabilities(s)
    assert g1 == g2 and np.allclose(p1, p2)
    assert back(s, g1[0]) == bool(p1[0] >= 0.5)
    batch = back.probabilities_batch(ds.trajectories[0].states[:4])
    assert np.allclose(batch[2][1], back.probabilities(ds.trajectories[0].states[2])[1], atol=1e-6)


def test_training_is_deterministic_in_the_seed(toy: tuple) -> None:
    _, index = toy
    a = train_hypotheses(Trainer(index, TrainConfig(epochs=3, seed=5)), [HOLDING, WRONG])
    b = train_hypotheses(Trainer(index, TrainConfig(epochs=3, seed=5)), [HOLDING, WRONG])
    c = train_hypotheses(Trainer(index, TrainConfig(epochs=3, seed=6)), [HOLDING, WRONG])
    for x, y in zip(a, b, strict=True):
        assert x.val_loss == y.val_loss
        sx, sy = x.classifier.net.state_dict(), y.classifier.net.state_dict()
        assert all(bool((sx[k] == sy[k]).all()) for k in sx)
    assert a[0].val_loss != c[0].val_loss


def test_pair_differences_use_same_named_features(toy: tuple, tmp_path) -> None:
    ds, index = toy
    hyp = EffectHypothesis(("ball", "robot"), (ControllerEffect("pick", ADD, (1, 0)),))
    r = train_hypotheses(Trainer(index, TrainConfig(epochs=1)), [hyp])[0]
    net = r.classifier.net
    assert net.pairs == ((0, 1, (0,), (0,)),)  # ball.x - robot.x ("x" is the only shared name)
    s = ds.trajectories[0].states[1]
    inputs, offsets = r.classifier._state_inputs([s])
    g = r.classifier.groundings(s)
    idx = [torch.as_tensor([offsets[0][c[j].name] for c in g]) for j in range(2)]
    d = net.pair_features(inputs, idx)
    want = [s.get(c[0], "x") - s.get(c[1], "x") for c in g]
    assert d[:, 0].tolist() == pytest.approx(want, abs=1e-6)
    r.classifier.save(tmp_path / "p.pt")
    back = LearnedClassifier.load(tmp_path / "p.pt")
    assert back.net.pairs == net.pairs and back.net.fine == net.fine
    assert np.allclose(back.probabilities(s)[1], r.classifier.probabilities(s)[1], atol=1e-6)
    plain = train_hypotheses(Trainer(index, TrainConfig(epochs=1, pair_differences=False)), [hyp])[0]
    assert plain.classifier.net.pairs == ()
