"""Batched (stacked, vmapped) training equals sequential training; classifiers recover the truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from toyworld import make_dataset, truth_hand_empty, truth_holding

from unipred_pddl.data import Action, ControllerSpec, Dataset, State, Trajectory
from unipred_pddl.learning import ControllerEffect, DatasetIndex, EffectHypothesis, EffectKind
from unipred_pddl.learning.classifiers import (
    LearnedClassifier,
    TrainConfig,
    Trainer,
    orientation_columns,
    pose_inputs,
    position_columns,
    train_hypotheses,
    train_sequential,
)
from unipred_pddl.logic import Object, Type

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
    # absolute positions kept: with them hidden, "holding" is read off the held flag alone and is
    # learned in a few epochs, after which Adam amplifies float noise of ~0 gradients; the pose test
    # below checks the same equivalence with positions hidden. The near inputs of the pair
    # differences (exp of a difference's square) add more near-zero gradients, and so does the group
    # lasso (the gradient of a column norm near 0 is its sign): the losses agree with them too, the
    # weight-by-weight check is made without them
    cfg = TrainConfig(epochs=15, seed=3, relative_positions=False)
    for b, s in zip(train_hypotheses(Trainer(index, cfg), [HOLDING, WRONG]),
                    train_sequential(Trainer(index, cfg), [HOLDING, WRONG]), strict=True):
        assert b.val_loss == pytest.approx(s.val_loss, rel=1e-4, abs=1e-6)
    cfg = replace(cfg, pair_locality=(), input_sparsity=0.0)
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


# -- pose features: a "target in my narrow field of view" concept on synthetic SE2 data ---------------

VIEWER = Type("viewer", ("object",), ("x", "y", "cos_theta", "sin_theta", "busy"))
THING = Type("thing", ("object",), ("x", "y", "size"))
SE2_FN = {t.name: t.feature_names for t in (VIEWER, THING)}
SE2_CONTROLLERS = (ControllerSpec("turn-to", ("viewer", "thing")), ControllerSpec("poke", ("viewer", "thing")))
SEES = EffectHypothesis(("viewer", "thing"), (ControllerEffect("turn-to", ADD, (0, 1), exclusive=1),))


def _se2_state(objs: tuple[Object, ...], vals: dict[str, list[float]]) -> State:
    return State(objs, {k: np.asarray(v, np.float32) for k, v in vals.items()}, SE2_FN)


def _bearing(v: list[float], t: list[float]) -> float:
    return float(np.arctan2(t[1] - v[1], t[0] - v[0]) - np.arctan2(v[3], v[2]) + np.pi) % (2 * np.pi) - np.pi


def se2_world(n_traj: int, n_things: int = 3, steps: int = 8, seed: int = 0) -> Dataset:
    """``turn-to(v, t)`` flies the viewer to a random spot 1.2-2.6 from t and faces it (no other thing
    within 0.3 rad of the heading, nor at first); ``poke(v, t)`` does nothing visible. The hidden concept:
    sees(v, t) = t within 0.12 rad of the heading and 0.8-3.0 away."""
    rng = np.random.default_rng(seed)
    trajs = []
    for _ in range(n_traj):
        things = tuple(Object(f"t{i}", ("thing",)) for i in range(n_things))
        objs = (Object("v", ("viewer",)), *things)
        pts: list[np.ndarray] = []
        while len(pts) < n_things:  # spread out, so that every thing can be faced alone
            p = rng.uniform(0, 10, 2)
            if all(np.hypot(*(p - q)) > 1.6 for q in pts):
                pts.append(p)
        vals = {t.name: [*p.tolist(), float(rng.uniform(0.2, 0.4))] for t, p in zip(things, pts, strict=True)}
        while True:  # at first the viewer faces nothing
            th = float(rng.uniform(-np.pi, np.pi))
            vals["v"] = [*rng.uniform(0, 10, 2).tolist(), np.cos(th), np.sin(th), 0.0]
            if all(abs(_bearing(vals["v"], vals[t.name])) > 0.3 for t in things):
                break
        states, actions, seen = [_se2_state(objs, vals)], [], None
        for _ in range(steps):
            if seen is not None and rng.random() < 0.3:
                actions.append(Action("poke", ("v", seen)))
            else:
                t = str(rng.choice([x.name for x in things if x.name != seen]))
                while True:
                    a, r = rng.uniform(-np.pi, np.pi), rng.uniform(1.2, 2.6)
                    x, y = vals[t][0] - r * np.cos(a), vals[t][1] - r * np.sin(a)
                    cand = [float(x), float(y), float(np.cos(a)), float(np.sin(a)), 0.0]
                    if all(abs(_bearing(cand, vals[o.name])) > 0.3 for o in things if o.name != t):
                        break
                vals["v"], seen = cand, t
                actions.append(Action("turn-to", ("v", t)))
            states.append(_se2_state(objs, {k: list(v) for k, v in vals.items()}))
        trajs.append(Trajectory(objs, tuple(states), tuple(actions), ()))
    return Dataset("se2", (VIEWER, THING), trajs, SE2_CONTROLLERS)


def truth_sees(state: State, objs: tuple[Object, ...]) -> bool:
    v, t = state.features[objs[0].name].tolist(), state.features[objs[1].name].tolist()
    return abs(_bearing(v, t)) <= 0.12 and 0.8 <= float(np.hypot(t[0] - v[0], t[1] - v[1])) <= 3.0


def test_pose_inputs_follow_the_feature_name_convention() -> None:
    assert orientation_columns(("x", "y", "cos_theta", "sin_theta")) == (2, 3)
    assert orientation_columns(("theta", "x", "y")) == (0,)
    assert orientation_columns(("x", "y", "size")) is None
    assert position_columns(("a", "y", "x")) == (2, 1) and position_columns(("x", "z")) is None
    th = np.array([0.3, -2.0, 3.0], np.float32)
    fi_cs = torch.as_tensor(np.stack([[1.0, 2.0, np.cos(t), np.sin(t)] for t in th]), dtype=torch.float32)
    fi_th = torch.as_tensor(np.stack([[t, 1.0, 2.0] for t in th]), dtype=torch.float32)
    fj = torch.as_tensor([[2.0, 3.0], [0.0, 2.0], [1.0, 1.5]])
    a = pose_inputs(fi_cs, fj, (0, 1, (0, 1), (2, 3), (0, 1)))
    b = pose_inputs(fi_th, fj, (0, 1, (1, 2), (0,), (0, 1)))
    for k in range(3):
        dx, dy = float(fj[k, 0]) - 1.0, float(fj[k, 1]) - 2.0
        fwd, lat = dx * np.cos(th[k]) + dy * np.sin(th[k]), dy * np.cos(th[k]) - dx * np.sin(th[k])
        want = [fwd, lat, np.hypot(dx, dy), np.arctan2(lat, fwd), abs(np.arctan2(lat, fwd))]
        assert a[k].tolist() == pytest.approx(want, abs=1e-5)
        assert b[k].tolist() == pytest.approx(want, abs=1e-5)


def test_pose_features_learn_a_narrow_field_of_view_that_pair_differences_do_not(tmp_path) -> None:
    # 32 trajectories of 8 steps: with pose inputs the loss ends near 1e-3 (seeds 0-3 measured: 3e-4
    # to 1.5e-3); from pair differences alone 0.09-0.3 (they need products of dx, dy and cos/sin theta)
    index = DatasetIndex(se2_world(32, seed=1))
    cfg = TrainConfig(epochs=60, seed=1)
    with_pose = train_hypotheses(Trainer(index, cfg), [SEES])[0]
    without = train_hypotheses(Trainer(index, replace(cfg, pose_features=False)), [SEES])[0]
    net = with_pose.classifier.net
    assert net.poses == ((0, 1, (0, 1), (2, 3), (0, 1)),)  # thing's position in the viewer's frame only
    assert without.classifier.net.poses == ()
    assert with_pose.val_loss < 0.005 < without.val_loss
    assert without.val_loss > 10 * with_pose.val_loss
    test = se2_world(6, n_things=4, seed=7)  # more things than in training
    agree = total = 0
    for tr in test.trajectories:
        for s in tr.states[1:]:
            for objs, p in zip(*with_pose.classifier.probabilities(s), strict=True):
                agree += (p >= 0.5) == truth_sees(s, objs)
                total += 1
    assert agree / total > 0.97
    with_pose.classifier.save(tmp_path / "s.pt")
    back = LearnedClassifier.load(tmp_path / "s.pt")
    assert back.net.poses == net.poses
    s = test.trajectories[0].states[3]
    assert np.allclose(back.probabilities(s)[1], with_pose.classifier.probabilities(s)[1], atol=1e-6)


def test_batched_training_equals_sequential_with_pose_inputs() -> None:
    index = DatasetIndex(se2_world(8, seed=2))
    cfg = TrainConfig(epochs=4, seed=2)
    plain = EffectHypothesis(("viewer", "thing"), (ControllerEffect("turn-to", ADD, (0, 1)),))
    batched = train_hypotheses(Trainer(index, cfg), [SEES, plain])
    seq = train_sequential(Trainer(index, cfg), [SEES, plain])
    for b, s in zip(batched, seq, strict=True):
        assert b.classifier.net.poses and b.classifier.net.poses == s.classifier.net.poses
        assert b.val_loss == pytest.approx(s.val_loss, rel=1e-4, abs=1e-6)
        s0 = index.dataset.trajectories[0].states[3]
        assert np.allclose(b.classifier.probabilities(s0)[1], s.classifier.probabilities(s0)[1], atol=1e-4)


def test_a_relational_classifier_reads_positions_only_relative_to_each_other(tmp_path) -> None:
    """holding(r, b) over two positioned arguments: moving the whole scene changes no output, and
    the hidden columns survive save/load; a unary classifier keeps its absolute position."""
    from dataclasses import replace as dc_replace

    from toyworld import make_dataset

    from unipred_pddl.learning import ControllerEffect, DatasetIndex, EffectHypothesis, EffectKind
    from unipred_pddl.learning.classifiers import LearnedClassifier, TrainConfig, Trainer, train_hypotheses

    ds = make_dataset(n_traj=8, n_balls=2, steps=8, seed=4)
    holding = EffectHypothesis(("robot", "ball"), (ControllerEffect("pick", EffectKind.ADD, (0, 1)),
                                                   ControllerEffect("place", EffectKind.DELETE, (0, 1))))
    empty = EffectHypothesis(("robot",), (ControllerEffect("pick", EffectKind.DELETE, (0,)),
                                          ControllerEffect("place", EffectKind.ADD, (0,))))
    trainer = Trainer(DatasetIndex(ds), TrainConfig(epochs=30, seed=0))
    rel, unary = train_hypotheses(trainer, [holding, empty])
    assert rel.classifier.net.absolute_hidden == {"ball": (0,), "robot": (0,)}
    assert unary.classifier.net.absolute_hidden == {}
    states = [s for t in ds.trajectories for s in t.states]

    def moved(s, dx):
        return dc_replace(s, features={o.name: s.features[o.name] + np.array([dx, 0.0], np.float32)
                                       for o in s.objects})

    rel.classifier.save(tmp_path / "rel.pt")
    loaded = LearnedClassifier.load(tmp_path / "rel.pt")
    assert loaded.net.absolute_hidden == rel.classifier.net.absolute_hidden
    for clf in (rel.classifier, loaded):
        base = [p for _, p in clf.probabilities_batch(states)]
        for dx in (3.0, -50.0):
            far = [p for _, p in clf.probabilities_batch([moved(s, dx) for s in states])]
            assert all(np.allclose(a, b, atol=1e-5) for a, b in zip(base, far, strict=True))


def _boxes_far_apart(seed: int = 0, n_traj: int = 12) -> Dataset:
    """Two boxes 12 apart on a line (features x, y); items start on the table (y 0) and ``put(item,
    box)`` drops one into a box (y 5, within 1 of the box's x). in(box, item) is put's add effect."""
    box_t, item_t = Type("box", ("object",), ("x", "y")), Type("item", ("object",), ("x", "y"))
    fn = {"box": ("x", "y"), "item": ("x", "y")}
    rng = np.random.default_rng(seed)
    trajs = []
    for _ in range(n_traj):
        boxes = (Object("box1", ("box",)), Object("box2", ("box",)))
        items = tuple(Object(f"item{i}", ("item",)) for i in range(3))
        objs = (*boxes, *items)
        vals = {"box1": [0.0, 5.0], "box2": [12.0, 5.0], **{i.name: [float(rng.uniform(-2, 14)), 0.0] for i in items}}
        states = [State(objs, {k: np.asarray(v, np.float32) for k, v in vals.items()}, fn)]
        actions = []
        for it in items:
            b = boxes[int(rng.integers(2))]
            vals[it.name] = [vals[b.name][0] + float(rng.uniform(-1, 1)), 5.0]
            actions.append(Action("put", (it.name, b.name)))
            states.append(State(objs, {k: np.asarray(v, np.float32) for k, v in vals.items()}, fn))
        trajs.append(Trajectory(objs, tuple(states), tuple(actions), ()))
    return Dataset("boxes", (box_t, item_t), trajs, (ControllerSpec("put", ("item", "box")),))


def test_pair_locality_keeps_a_relation_local_between_objects_closer_than_any_seen_apart(tmp_path) -> None:
    """Boxes always stood 12 apart in the data; with the boxes 6 apart, an item in one box is not "in"
    the other. The locality inputs read every far pair alike; they survive save/load."""
    ds = _boxes_far_apart(n_traj=30)
    inside = EffectHypothesis(("box", "item"), (ControllerEffect("put", ADD, (1, 0)),))
    index = DatasetIndex(ds)
    plain, local = (train_hypotheses(Trainer(index, TrainConfig(epochs=60, seed=0, pair_locality=w)), [inside])[0]
                    for w in ((), (0.3, 0.1)))
    assert plain.val_loss < 5e-3 and local.val_loss < 5e-3  # both explain the data
    assert local.classifier.net.locality == (0.3, 0.1)
    boxes = (Object("box1", ("box",)), Object("box2", ("box",)))
    items = tuple(Object(f"item{i}", ("item",)) for i in range(8))
    xs = np.linspace(-0.9, 0.9, 8)  # every item in box1, box2 stands 6 to its right
    near = State((*boxes, *items), {"box1": np.array([0.0, 5.0], np.float32), "box2": np.array([6.0, 5.0], np.float32),
                                    **{i.name: np.array([x, 5.0], np.float32) for i, x in zip(items, xs, strict=True)}},
                 {"box": ("x", "y"), "item": ("x", "y")})
    true = {(g[0].name, g[1].name) for g in local.classifier.true_groundings(near)}
    assert true == {("box1", i.name) for i in items}
    # without them the boundary falls halfway between the distances seen: items in box1's right
    # half are "in" box2 as well
    assert {g[0].name for g in plain.classifier.true_groundings(near)} == {"box1", "box2"}
    local.classifier.save(tmp_path / "in.pt")
    back = LearnedClassifier.load(tmp_path / "in.pt")
    assert back.net.locality == (0.3, 0.1)
    assert np.allclose(back.probabilities(near)[1], local.classifier.probabilities(near)[1], atol=1e-6)


LAMP = Type("lamp", ("object",), ("switch", "dust", "warm"))
LIT = EffectHypothesis(("lamp",), (ControllerEffect("switch-on", ADD, (0,)), ControllerEffect("switch-off", DEL, (0,))))


def _lamp_world(n_traj: int = 24, steps: int = 8, seed: int = 0) -> Dataset:
    """``switch-on`` / ``switch-off`` set a lamp's switch; ``warm`` is below 0.5 whenever the lamp
    is on and anything while it is off (no demonstration shows a warm lit lamp), and ``dust`` is
    noise. Whether it is lit is the switch."""
    rng = np.random.default_rng(seed)
    fn = {"lamp": LAMP.feature_names}
    trajs = []
    for _ in range(n_traj):
        lamps = tuple(Object(f"l{i}", ("lamp",)) for i in range(2))
        vals = {o.name: [0.0, float(rng.uniform()), 0.0] for o in lamps}
        states = [State(lamps, {k: np.asarray(v, np.float32) for k, v in vals.items()}, fn)]
        actions = []
        for _ in range(steps):
            o = str(rng.choice([x.name for x in lamps]))
            on = vals[o][0] < 0.5
            actions.append(Action("switch-on" if on else "switch-off", (o,)))
            vals[o] = [float(on), float(rng.uniform()), float(rng.uniform(0.0, 0.5 if on else 1.0))]
            states.append(State(lamps, {k: np.asarray(v, np.float32) for k, v in vals.items()}, fn))
        trajs.append(Trajectory(lamps, tuple(states), tuple(actions), ()))
    return Dataset("lamps", (LAMP,), trajs, (ControllerSpec("switch-on", ("lamp",)),
                                                ControllerSpec("switch-off", ("lamp",))))


def test_input_sparsity_drops_an_input_the_labels_do_not_need() -> None:
    """Without the group lasso the classifier reads ``warm`` and ``dust`` too (their columns keep
    their weights), so a warm lit lamp, never demonstrated, is anybody's guess; with it their
    columns go to zero and the switch alone decides."""
    index = DatasetIndex(_lamp_world(n_traj=64))
    lamps = (Object("l0", ("lamp",)), Object("l1", ("lamp",)))
    # l0 on and warm (never demonstrated), l1 off and warm
    probe = State(lamps, {"l0": np.asarray([1.0, 0.5, 1.0], np.float32), "l1": np.asarray([0.0, 0.5, 1.0], np.float32)},
                  {"lamp": LAMP.feature_names})
    norms = {}
    for lam in (0.0, 1e-5):
        (res,) = train_hypotheses(Trainer(index, TrainConfig(epochs=100, seed=1, input_sparsity=lam)), [LIT])
        assert res.val_loss < 0.005 and res.classifier.net.named_inputs_only
        norms[lam] = res.classifier.net.head[0].weight.detach().norm(dim=0).numpy()
        if lam > 0:
            assert {o.name for (o,) in res.classifier.true_groundings(probe)} == {"l0"}
    switch, dust, warm = (LAMP.feature_names.index(n) for n in ("switch", "dust", "warm"))
    assert norms[0.0][warm] > 0.5 and norms[0.0][dust] > 0.5  # read without the penalty
    assert norms[1e-5][warm] < 0.05 * norms[1e-5][switch] and norms[1e-5][dust] < 0.05 * norms[1e-5][switch]
    assert norms[1e-5][switch] > 0.02  # the input that decides stays
