"""The behaviour-cloning baselines train on the demonstrations, plan in closed loop and resume."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from grid_helpers import toy

from envs2d.base import Env
from envs2d.registry import make_env
from unipred_pddl.data import State
from unipred_pddl.experiment.bc import POINT_DIM, BehaviourCloning, Featurizer, _policy, _tensors, policy_scores
from unipred_pddl.experiment.methods import Cell, get_method
from unipred_pddl.experiment.runner import run_grid
from unipred_pddl.learning.image_encoder import image_adapter


def test_the_bc_baselines_train_once_and_evaluate(tmp_path: Path) -> None:
    small = {"epochs": 3, "hidden": 16, "layers": 1}
    cfg = toy(tmp_path, methods=("gnn-bc", "transformer-bc"), tasks=1, max_steps=8,
              method_learn={"gnn-bc": small, "transformer-bc": small})
    rows = run_grid(cfg)
    for r in rows:
        assert r["status"] == "done", r["reason"]
        assert 0.0 <= r["test_success"] <= 1.0 and r["tau_s"] > 0
        folder = tmp_path / "table_clean" / r["method"] / "seed0"
        metrics = json.loads((folder / "metrics.json").read_text())
        assert metrics["transitions"] > 0 and len(metrics["loss_per_epoch"]) == 3
    policy = tmp_path / "table_clean" / "gnn-bc" / "seed0" / "policy.pt"
    trained = policy.stat().st_mtime_ns
    (policy.parent / "cell.json").unlink()
    (policy.parent / "eval_test.json").unlink()
    again = run_grid(cfg)
    assert [r["computed"] for r in again] == [True, False]
    assert policy.stat().st_mtime_ns == trained  # the finished training was loaded, not redone
    assert again[0]["test_success"] == rows[0]["test_success"]


# -- perception: crops and point sets ------------------------------------------------------------------

def _observed(domain: str, n: int) -> tuple[Env, list[State], list[tuple[tuple[str, ...], ...]]]:
    """``n`` observed initial states of training tasks and their goals."""
    env = make_env(domain)
    tasks = [env.sample_task("train", np.random.default_rng([0, k])) for k in range(n)]
    return env, [env.observe(t.init) for t in tasks], [tuple(tuple(a) for a in t.goal) for t in tasks]


def _zero_rows(block: np.ndarray) -> list[bool]:
    return [not np.any(r) for r in block]


def test_tokens_carry_an_image_embedding_only_for_types_with_crops() -> None:
    env, states, goals = _observed("packing", 2)
    feat = Featurizer(env)
    feat.fit(states)
    assert feat.encoders == {"robot": "vector", "box": "builtin", "item": "builtin"}
    assert feat.image_dim == image_adapter().dim > 0 and feat.point_dim == 0
    base = len(feat.types) + feat.fdim + len(feat.slots)
    assert feat.width == base + feat.image_dim
    tok = feat.tokens(states[0], goals[0])
    assert tok.x.shape == (len(states[0].objects), feat.width) and tok.points.shape[0] == 0
    start = len(feat.types) + feat.fdim
    image = tok.x[:, start:start + feat.image_dim]
    assert _zero_rows(image) == [o.type == "robot" for o in states[0].objects]

    env, states, goals = _observed("table_clean", 1)
    plain = Featurizer(env)
    plain.fit(states)
    assert set(plain.encoders.values()) == {"vector"}
    assert plain.width == len(plain.types) + plain.fdim + len(plain.slots)
    assert plain.tokens(states[0], goals[0]).x.shape[1] == plain.width


def test_point_sets_are_embedded_by_a_trained_pointnet_branch() -> None:
    env, states, goals = _observed("tools", 2)
    feat = Featurizer(env)
    feat.fit(states)
    seen = {o.type for s in states for o in s.objects}
    # types the demonstrations never show have no data to choose from: features only
    assert feat.encoders == {t: "pointnet" if t in seen else "vector" for t in feat.types}
    assert feat.image_dim == 0
    assert feat.width == len(feat.types) + feat.fdim + len(feat.slots) + POINT_DIM
    tok = feat.tokens(states[0], goals[0])
    n = len(states[0].objects)
    assert tok.x.shape == (n, feat.width - POINT_DIM)
    assert tok.points.shape == (n, feat.num_points, 2) and list(tok.point_rows) == list(range(n))
    # centred: a translated object gives the same set
    assert np.allclose(tok.points.mean(1), (0.0 - feat.point_mean) / feat.point_std, atol=1e-4)
    arities = [len(c.arg_types) for c in feat.controllers]
    dims = [c.params.dim for c in feat.controllers]
    torch.manual_seed(3)
    net = _policy("gnn", feat.width, feat.point_dim, arities, dims, 16, 1)
    torch.manual_seed(3)
    twin = _policy("gnn", feat.width, feat.point_dim, arities, dims, 16, 1)
    x = _tensors(tok)
    h = net.encode(*x)
    assert torch.equal(h, twin.encode(*x))  # deterministic in the seed
    h.sum().backward()
    assert net.point_mlp[0].weight.grad is not None and float(net.point_mlp[0].weight.grad.abs().sum()) > 0


def test_tokens_are_deterministic() -> None:
    env, states, goals = _observed("packing", 2)
    first, second = Featurizer(env), Featurizer(env)
    first.fit(states)
    a = [first.tokens(s, g).x for s, g in zip(states, goals, strict=True)]
    image_adapter()._cache.clear()  # the second pass embeds the crops afresh, not from the first's cache
    second.fit(states)
    b = [second.tokens(s, g).x for s, g in zip(states, goals, strict=True)]
    assert all(np.array_equal(u, v) for u, v in zip(a, b, strict=True))


def test_a_state_without_the_crop_or_points_of_such_an_object_is_refused() -> None:
    env, states, goals = _observed("packing", 1)
    feat = Featurizer(env)
    feat.fit(states)
    crops = {k: v for k, v in states[0].crops.items() if k != "item2"}
    with pytest.raises(ValueError, match=r"object item2 \(type item\) has no crop"):
        feat.tokens(replace(states[0], crops=crops), goals[0])
    env, states, goals = _observed("tools", 1)
    feat = Featurizer(env)
    feat.fit(states)
    name = states[0].objects[1].name
    points = {k: v for k, v in states[0].points.items() if k != name}
    with pytest.raises(ValueError, match=rf"object {name} .* has no point set"):
        feat.tokens(replace(states[0], points=points), goals[0])


def test_a_tiny_packing_policy_trains_saves_loads_and_is_reused(tmp_path: Path) -> None:
    method = get_method("gnn-bc")
    assert isinstance(method, BehaviourCloning)
    cell = Cell("packing", "gnn-bc", 0, 2, 1, 5.0, tmp_path, method_learn={"epochs": 2, "hidden": 16, "layers": 1},
                max_steps=3)
    env = cell.env()
    ds = method._dataset(cell, env)
    feat, net, metrics = method.fit(cell, env, ds)
    assert metrics["encoders"] == {"box": "builtin", "item": "builtin", "robot": "vector"}
    assert metrics["token_width"] == feat.width
    method.save(cell, feat, net)
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    image_adapter()._cache.clear()  # as in a fresh process
    loaded, loaded_net = method.load(cell, env)
    with torch.no_grad():
        for tr in ds.trajectories:
            for s in tr.states:
                _, scores, params = policy_scores(feat, net, s, tr.goal)
                _, scores2, params2 = policy_scores(loaded, loaded_net, s, tr.goal)
                assert int(torch.argmax(scores)) == int(torch.argmax(scores2))
                j = int(torch.argmax(scores))
                assert torch.allclose(params[j], params2[j], atol=1e-6)

    policy = tmp_path / "policy.pt"
    trained = policy.stat().st_mtime_ns
    assert method.train(cell) == json.loads((tmp_path / "metrics.json").read_text())
    assert policy.stat().st_mtime_ns == trained  # reused, not trained again
    res = method.evaluate(cell, "test", 1, 0, 5.0)
    assert 0.0 <= res["success_rate"] <= 1.0

    # a policy saved under other inputs is refused at loading and trained again by a resumed training
    doc = json.loads((tmp_path / "policy.json").read_text())
    doc["inputs"]["encoders"]["box"] = "vector"
    (tmp_path / "policy.json").write_text(json.dumps(doc))
    (tmp_path / "eval_test.json").write_text("{}")
    with pytest.raises(ValueError, match="other inputs"):
        method.load(cell, env)
    again = method.train(cell)
    assert again["encoders"]["box"] == "builtin" and not (tmp_path / "eval_test.json").exists()
    assert json.loads((tmp_path / "policy.json").read_text())["inputs"]["encoders"]["box"] == "builtin"
    method.load(cell, env)
