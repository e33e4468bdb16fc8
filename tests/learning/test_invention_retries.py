"""The invention loop's second trainings: absolute positions only where the data needs them, and
weight decay, then other initial weights, for a near miss that fits its training transitions but
not the held-out ones."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from toyworld import make_dataset

from unipred_pddl.data import Action, ControllerSpec, Dataset, ParamSpace, State, Trajectory
from unipred_pddl.learning import ControllerEffect, DatasetIndex, EffectHypothesis, EffectKind
from unipred_pddl.learning import invention as inv
from unipred_pddl.learning.classifiers import TrainConfig, Trainer, TrainResult
from unipred_pddl.logic import Object, Type

ADD, DEL = EffectKind.ADD, EffectKind.DELETE
HELD = EffectHypothesis(("ball",), (ControllerEffect("pick", ADD, (1,)), ControllerEffect("place", DEL, (1,))))
ON_THE_RIGHT = EffectHypothesis(("robot",), (ControllerEffect("go-right", ADD, (0,)),
                                             ControllerEffect("go-left", DEL, (0,))))
CFG = inv.InventionConfig(train=TrainConfig(epochs=40, seed=0))

ROBOT = Type("robot", ("object",), ("x", "y", "battery"))


def line_world(n_traj: int = 24, steps: int = 10, seed: int = 0) -> Dataset:
    """A robot on a line: ``go-right`` takes it to x in [0.6, 1], ``go-left`` to x in [0, 0.4],
    ``wander`` moves it on its side. "On the right" is where it stands: nothing else tells it."""
    rng = np.random.default_rng(seed)
    r = Object("r", ("robot",))
    names = {"robot": ROBOT.feature_names}
    trajs = []
    for _ in range(n_traj):
        x, right = float(rng.uniform(0.0, 0.4)), False
        vals = [x, 0.5, 1.0]

        def state(v: list[float]) -> State:
            return State((r,), {"r": np.asarray(v, np.float32)}, names)

        states, actions = [state(vals)], []
        for _ in range(steps):
            pick = int(rng.integers(3))
            if pick == 0 and not right:
                x, right, name = float(rng.uniform(0.6, 1.0)), True, "go-right"
            elif pick == 1 and right:
                x, right, name = float(rng.uniform(0.0, 0.4)), False, "go-left"
            else:
                x, name = (float(rng.uniform(0.6, 1.0)) if right else float(rng.uniform(0.0, 0.4))), "wander"
            vals = [x, 0.5, vals[2] - 0.01]  # the battery drains at every step, on either side
            actions.append(Action(name, ("r",)))
            states.append(state(vals))
        trajs.append(Trajectory((r,), tuple(states), tuple(actions), ()))
    ctrls = tuple(ControllerSpec(n, ("robot",), ParamSpace()) for n in ("go-right", "go-left", "wander"))
    return Dataset("line", (ROBOT,), trajs, ctrls)


def _trainers(ds: Dataset) -> tuple[Trainer, Trainer]:
    trainer = Trainer(DatasetIndex(ds), CFG.train)
    return trainer.variant(lone_position=False), trainer


def test_a_one_argument_predicate_reads_no_position_when_a_flag_explains_it() -> None:
    first, trainer = _trainers(make_dataset(n_traj=16, n_balls=3, steps=12, seed=0))
    [r], counts = inv._train_with_retries([first, trainer], [HELD], CFG)
    assert r.val_loss < CFG.accept_threshold
    assert r.classifier.net.absolute_hidden == {"ball": (0,)}  # x unread: "held" is the held flag
    assert counts == {"retrained_with_images": 0, "retrained_with_positions": 0, "retrained_with_weight_decay": 0,
                      "retrained_without_near_inputs": 0, "retrained_with_restarts": 0}


def test_a_one_argument_predicate_gets_its_position_back_when_only_the_position_explains_it() -> None:
    first, trainer = _trainers(line_world())
    blind = inv.train_hypotheses(first, [ON_THE_RIGHT])[0]
    assert blind.val_loss >= CFG.accept_threshold  # without x nothing tells the two sides apart
    [r], counts = inv._train_with_retries([first, trainer], [ON_THE_RIGHT], CFG)
    assert counts["retrained_with_positions"] == 1
    assert r.val_loss < CFG.accept_threshold and r.classifier.net.absolute_hidden == {}
    off = inv._train_with_retries([trainer], [ON_THE_RIGHT], CFG)[1]
    assert off["retrained_with_positions"] == 0  # positions from the start: nothing to retry


def _result(h: EffectHypothesis, train: float, val: float) -> TrainResult:
    return TrainResult(h, None, train, val, 0.0)  # type: ignore[arg-type]  # the retry logic reads losses only


@pytest.mark.parametrize(("train", "val", "retried"), [
    (1e-6, 0.02, True),  # fits the training transitions, misses the held-out ones by less than the band
    (1e-6, 0.5, False),  # misses by far more than the band: a wrong hypothesis, not overfitting
    (0.03, 0.04, False),  # does not fit its training transitions either
    (1e-6, 0.001, False),  # accepted already
])
def test_weight_decay_retries_only_near_misses_that_fit_their_training_data(
        monkeypatch: pytest.MonkeyPatch, train: float, val: float, retried: bool) -> None:
    calls: list[float] = []

    def fake(trainer: Trainer, hyps: list[EffectHypothesis]) -> list[TrainResult]:
        wd = trainer.config.weight_decay
        calls.append(wd)
        return [_result(h, 3e-4, 0.002) if wd > 0 else _result(h, train, val) for h in hyps]

    monkeypatch.setattr(inv, "train_hypotheses", fake)
    trainer = Trainer(DatasetIndex(make_dataset(n_traj=4, n_balls=2, steps=4, seed=1)), CFG.train)
    [r], counts = inv._train_with_retries([trainer], [HELD], CFG)
    assert counts["retrained_with_weight_decay"] == int(retried)
    assert calls == ([0.0, CFG.retry_weight_decay] if retried else [0.0])
    assert math.isclose(r.val_loss, 0.002 if retried else val)
    # the retry is kept only when it is better, and never beyond the training cap
    assert inv._train_with_retries([trainer], [HELD], CFG, room=0)[1]["retrained_with_weight_decay"] == 0


def test_a_worse_retry_keeps_the_first_result(monkeypatch: pytest.MonkeyPatch) -> None:
    def fake(trainer: Trainer, hyps: list[EffectHypothesis]) -> list[TrainResult]:
        return [_result(h, 1e-6, 0.03 if trainer.config.weight_decay > 0 else 0.02) for h in hyps]

    monkeypatch.setattr(inv, "train_hypotheses", fake)
    trainer = Trainer(DatasetIndex(make_dataset(n_traj=4, n_balls=2, steps=4, seed=1)), CFG.train)
    [r], counts = inv._train_with_retries([trainer], [HELD], CFG)
    assert counts["retrained_with_weight_decay"] == 1 and r.val_loss == 0.02


def test_a_trainer_variant_shares_data_but_not_the_split() -> None:
    trainer = Trainer(DatasetIndex(make_dataset(n_traj=4, n_balls=2, steps=4, seed=1)), CFG.train)
    other = trainer.variant(weight_decay=1e-3)
    assert other.config.weight_decay == 1e-3 and trainer.config.weight_decay == 0.0
    assert other._prepared is trainer._prepared and (other.val_ids is trainer.val_ids)
    with pytest.raises(ValueError, match="seed"):
        trainer.variant(seed=3)


def _without_held_feature(ds: Dataset) -> Dataset:
    """The same dataset where a ball's crop is the only thing that shows whether it is held."""
    types = tuple(Type(t.name, t.parents, ("x",)) if t.name == "ball" else t for t in ds.types)
    names = {t.name: t.feature_names for t in types}
    trajs = []
    for tr in ds.trajectories:
        states = tuple(State(s.objects, {n: (v[:1] if s.obj(n).type == "ball" else v) for n, v in s.features.items()},
                             names, s.points, s.crops) for s in tr.states)
        trajs.append(Trajectory(tr.objects, states, tr.actions, tr.goal))
    return Dataset(ds.domain, types, trajs, ds.controllers)


HOLDING = EffectHypothesis(("robot", "ball"), (ControllerEffect("pick", ADD, (0, 1)),
                                               ControllerEffect("place", DEL, (0, 1))))


def test_a_relation_reads_image_features_only_where_the_named_features_do_not_explain_it() -> None:
    from toyworld import with_points_and_crops

    from unipred_pddl.learning.encoders import EncoderConfig

    ds = with_points_and_crops(make_dataset(n_traj=16, n_balls=3, steps=12, seed=0))
    cfg = replace(CFG, train=replace(CFG.train, encoders={"ball": EncoderConfig("builtin", components=4)}))
    for data, images in ((ds, False), (_without_held_feature(ds), True)):
        ladder = inv._trainer_ladder(DatasetIndex(data), cfg.train, cfg)
        # without absolute positions first, image features before positions
        assert [(t.config.encoder("ball").kind, t.config.lone_position) for t in ladder] == [
            ("vector", False), ("builtin", False), ("vector", True), ("builtin", True)]
        [r], counts = inv._train_with_retries(ladder, [HOLDING], cfg)
        assert r.val_loss < cfg.accept_threshold
        assert r.classifier.encoders["ball"].kind == ("builtin" if images else "vector")
        assert counts["retrained_with_images"] == int(images)
    off = inv._trainer_ladder(DatasetIndex(ds), cfg.train, replace(cfg, features_first=False))
    assert [t.config.encoder("ball").kind for t in off] == ["builtin", "builtin"]


def test_a_predicate_over_one_object_with_crops_reads_its_crop_from_the_start() -> None:
    from toyworld import with_points_and_crops

    from unipred_pddl.learning.encoders import EncoderConfig

    ds = with_points_and_crops(make_dataset(n_traj=16, n_balls=3, steps=12, seed=0))
    cfg = replace(CFG, train=replace(CFG.train, encoders={"ball": EncoderConfig("builtin", components=4)}))
    ladder = inv._trainer_ladder(DatasetIndex(ds), cfg.train, cfg)
    assert [t.config.encoder("ball").kind for t in inv._rungs_for(ladder, ("ball",))] == ["builtin", "builtin"]
    assert inv._rungs_for(ladder, ("robot",)) == ladder  # no crops: every rung
    assert inv._rungs_for(ladder, ("robot", "ball")) == ladder
    # trained with HOLDING in one call: each starts on its own first rung, neither is retrained
    [held, holding], counts = inv._train_with_retries(ladder, [HELD, HOLDING], cfg)
    assert held.classifier.encoders["ball"].kind == "builtin" and held.val_loss < cfg.accept_threshold
    assert holding.classifier.encoders["ball"].kind == "vector" and holding.val_loss < cfg.accept_threshold
    assert sum(counts.values()) == 0


def test_restarts_retry_a_near_miss_from_other_initial_weights_until_one_is_accepted(
        monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[float, int]] = []
    val_of_restart = {0: 0.02, 1: 0.009, 2: 0.003, 3: 0.001}

    def fake(trainer: Trainer, hyps: list[EffectHypothesis]) -> list[TrainResult]:
        c = trainer.config
        calls.append((c.weight_decay, c.restart))
        if c.weight_decay > 0:
            return [_result(h, 1e-6, 0.03) for h in hyps]  # weight decay does not help here
        return [_result(h, 1e-6, val_of_restart[c.restart]) for h in hyps]

    monkeypatch.setattr(inv, "train_hypotheses", fake)
    trainer = Trainer(DatasetIndex(make_dataset(n_traj=4, n_balls=2, steps=4, seed=1)), CFG.train)
    cfg = replace(CFG, retry_without_near_inputs=False)
    [r], counts = inv._train_with_retries([trainer], [HELD], cfg)
    # the second restart is accepted, so the third never runs
    assert calls == [(0.0, 0), (CFG.retry_weight_decay, 0), (0.0, 1), (0.0, 2)]
    assert counts["retrained_with_restarts"] == 2 and math.isclose(r.val_loss, 0.003)
    calls.clear()
    [r], counts = inv._train_with_retries([trainer], [HELD], replace(cfg, retry_restarts=0))
    assert counts["retrained_with_restarts"] == 0 and calls == [(0.0, 0), (CFG.retry_weight_decay, 0)]


def test_a_near_miss_that_weight_decay_does_not_rescue_is_trained_without_the_near_inputs(
        monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[float, bool, int]] = []

    def fake(trainer: Trainer, hyps: list[EffectHypothesis]) -> list[TrainResult]:
        c = trainer.config
        calls.append((c.weight_decay, bool(c.pair_locality), c.restart))
        # with weight decay and without the near inputs it passes; every other variant narrowly misses
        val = 0.003 if c.weight_decay > 0 and not c.pair_locality else 0.02 if c.weight_decay == 0 else 0.006
        return [_result(h, 1e-6, val) for h in hyps]

    monkeypatch.setattr(inv, "train_hypotheses", fake)
    trainer = Trainer(DatasetIndex(make_dataset(n_traj=4, n_balls=2, steps=4, seed=1)), CFG.train)
    assert CFG.train.pair_locality
    [r], counts = inv._train_with_retries([trainer], [HELD], CFG)
    wd = CFG.retry_weight_decay
    # it keeps the weight decay of its best result so far; accepted, so no restart runs
    assert calls == [(0.0, True, 0), (wd, True, 0), (wd, False, 0)]
    assert counts["retrained_without_near_inputs"] == 1 and counts["retrained_with_restarts"] == 0
    assert math.isclose(r.val_loss, 0.003)
    calls.clear()
    no_near = Trainer(DatasetIndex(make_dataset(n_traj=4, n_balls=2, steps=4, seed=1)),
                      replace(CFG.train, pair_locality=()))
    counts = inv._train_with_retries([no_near], [HELD], CFG)[1]
    assert counts["retrained_without_near_inputs"] == 0  # nothing to leave out


def test_a_wrong_hypothesis_gets_no_restarts(monkeypatch: pytest.MonkeyPatch) -> None:
    def fake(trainer: Trainer, hyps: list[EffectHypothesis]) -> list[TrainResult]:
        return [_result(h, 1e-6, 0.5) for h in hyps]  # misses by far more than the band

    monkeypatch.setattr(inv, "train_hypotheses", fake)
    trainer = Trainer(DatasetIndex(make_dataset(n_traj=4, n_balls=2, steps=4, seed=1)), CFG.train)
    assert inv._train_with_retries([trainer], [HELD], CFG)[1]["retrained_with_restarts"] == 0


HELD_UNTIL_KICKED = EffectHypothesis(("ball",), (*HELD.effects, ControllerEffect("kick", DEL, (1,))))


@pytest.mark.parametrize("where", ["pool", "batch"])
def test_a_near_miss_that_only_extends_an_accepted_hypothesis_gets_no_restarts(
        monkeypatch: pytest.MonkeyPatch, where: str) -> None:
    restarts: list[EffectHypothesis] = []

    def fake(trainer: Trainer, hyps: list[EffectHypothesis]) -> list[TrainResult]:
        if trainer.config.restart:
            restarts.extend(hyps)
        # HELD explains its data; the extension fits its training transitions and narrowly misses
        return [_result(h, 1e-6, 0.001 if h == HELD else 0.02) for h in hyps]

    monkeypatch.setattr(inv, "train_hypotheses", fake)
    trainer = Trainer(DatasetIndex(make_dataset(n_traj=4, n_balls=2, steps=4, seed=1)), CFG.train)
    batch, accepted = ([HELD_UNTIL_KICKED], [HELD]) if where == "pool" else ([HELD, HELD_UNTIL_KICKED], [])
    counts = inv._train_with_retries([trainer], batch, CFG, accepted=accepted)[1]
    assert counts["retrained_with_restarts"] == 0 and restarts == []
    assert counts["retrained_with_weight_decay"] == 1  # the weight-decay retry still runs
    # the same near miss beside an unrelated accepted hypothesis is restarted
    counts = inv._train_with_retries([trainer], [HELD_UNTIL_KICKED], CFG, accepted=[ON_THE_RIGHT])[1]
    assert counts["retrained_with_restarts"] == CFG.retry_restarts and set(restarts) == {HELD_UNTIL_KICKED}


def test_extends_compares_effects_in_every_parameter_order() -> None:
    on = EffectHypothesis(("block", "block"), (ControllerEffect("stack", ADD, (0, 1)),))
    on_swapped_until_unstack = EffectHypothesis(("block", "block"), (
        ControllerEffect("stack", ADD, (1, 0)), ControllerEffect("unstack", DEL, (1, 0))))
    assert inv._extends(on_swapped_until_unstack, [on])
    assert not inv._extends(on, [on_swapped_until_unstack])
    assert not inv._extends(on, [on])  # the same effects do not extend
    assert not inv._extends(HELD_UNTIL_KICKED, [on])  # other types


def test_a_restart_draws_other_initial_weights_deterministically() -> None:
    trainer = Trainer(DatasetIndex(make_dataset(n_traj=8, n_balls=2, steps=6, seed=1)), replace(CFG.train, epochs=2))

    def weights(t: Trainer) -> list[np.ndarray]:
        [r] = inv.train_hypotheses(t, [HELD])
        return [p.detach().numpy().copy() for p in r.classifier.net.parameters()]

    first, again, other = weights(trainer), weights(trainer), weights(trainer.variant(restart=1))
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not all(np.array_equal(a, b) for a, b in zip(first, other, strict=True))
    assert other[0].shape == first[0].shape and trainer.variant(restart=1).val_ids is trainer.val_ids


@pytest.mark.parametrize(("second", "kept"), [
    ((1e-4, 0.002), "second"),  # explains the training and the held-out transitions: it counts
    ((1e-4, 0.02), "first"),  # rejected on the held-out ones: the first, accepted there, stays
])
def test_a_result_that_passes_validation_without_fitting_its_training_data_reads_more_inputs(
        monkeypatch: pytest.MonkeyPatch, second: tuple[float, float], kept: str) -> None:
    def fake(trainer: Trainer, hyps: list[EffectHypothesis]) -> list[TrainResult]:
        train, val = second if trainer.config.lone_position else (0.04, 0.001)  # a lucky split
        return [_result(h, train, val) for h in hyps]

    monkeypatch.setattr(inv, "train_hypotheses", fake)
    first, trainer = _trainers(line_world(n_traj=4, steps=3))
    [r], counts = inv._train_with_retries([first, trainer], [ON_THE_RIGHT], CFG)
    assert counts["retrained_with_positions"] == 1
    assert (r.train_loss, r.val_loss) == (second if kept == "second" else (0.04, 0.001))
