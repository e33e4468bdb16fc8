"""The built-in frozen image encoder: pretraining, shapes, determinism, files, the shipped weights."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from toyworld import make_dataset, with_points_and_crops

from unipred_pddl.learning import ControllerEffect, DatasetIndex, EffectHypothesis, EffectKind
from unipred_pddl.learning.classifiers import LearnedClassifier, TrainConfig, Trainer, train_hypotheses
from unipred_pddl.learning.encoders import EncoderConfig, auto_encoders, image_encoder_config
from unipred_pddl.learning.image_encoder import (
    ImageEncoderSpec,
    ImageFeatureAdapter,
    KeypointEncoder,
    PretrainConfig,
    builtin_weights_path,
    image_adapter,
    load_encoder,
    pretrain_encoder,
    save_encoder,
)

TINY = ImageEncoderSpec(size=32, channels=(8, 8), keypoints=8, grid=(2, 2))  # 24 + 32 features


def box_crops(n: int, left_px: int, seed: int, size: int = 64) -> np.ndarray:
    """Top-down boxes as Packing draws them (beige table, brown 1 px wall, cream interior, dark 1 px
    divider) whose left region is ``left_px`` wide; box size and an item on the right vary."""
    rng = np.random.default_rng(seed)
    out = np.empty((n, size, size, 3), np.uint8)
    for k in range(n):
        img = np.full((size, size, 3), (226, 220, 205), np.uint8)
        w, d = int(rng.integers(34, 50)), int(rng.integers(13, 17))
        x0, y0 = size // 2 - w // 2, size // 2 - d // 2
        img[y0 - 1:y0 + d + 1, x0 - 1:x0 + w + 1] = (90, 60, 30)
        img[y0:y0 + d, x0:x0 + w] = (245, 240, 230)
        div = x0 + left_px
        img[y0:y0 + d, div] = (40, 40, 40)
        if rng.random() < 0.5:
            iw = int(rng.integers(6, 10))
            ix = div + 2 + int(rng.integers(0, max(1, x0 + w - div - iw - 2)))
            img[y0 + 2:y0 + d - 2, ix:ix + iw] = rng.integers(40, 230, 3)
        out[k] = img
    return out


def test_a_tiny_pretrained_encoder_separates_region_widths() -> None:
    narrow, wide = box_crops(60, 9, seed=1), box_crops(60, 16, seed=2)
    enc, info = pretrain_encoder(np.concatenate([narrow, wide]), config=PretrainConfig(epochs=2, batch=16, seed=0))
    assert info["crops"] == 120 and len(info["data_sha256"]) == 64
    assert info["losses"][1] < info["losses"][0]
    ad = ImageFeatureAdapter(enc)
    n = 300
    x = np.concatenate([ad.embed(box_crops(n, 9, seed=3)), ad.embed(box_crops(n, 16, seed=4))])
    y = np.repeat([0.0, 1.0], n)
    # a linear probe on the standardised frozen features, fitted on one half and scored on the other
    z = (x - x.mean(0)) / (x.std(0) + 1e-6)
    a = np.concatenate([z, np.ones((2 * n, 1))], 1)
    fit = np.arange(2 * n) % 2 == 0
    w = np.linalg.solve(a[fit].T @ a[fit] + 0.1 * np.eye(a.shape[1]), a[fit].T @ y[fit])
    acc = float(np.mean((a[~fit] @ w > 0.5) == (y[~fit] > 0.5)))
    assert acc >= 0.9, acc


def test_pretraining_is_deterministic_and_files_round_trip(tmp_path: Path) -> None:
    crops = box_crops(24, 12, seed=5)
    cfg = PretrainConfig(epochs=1, batch=8, seed=3)
    a, _ = pretrain_encoder(crops, TINY, cfg)
    b, _ = pretrain_encoder(crops, TINY, cfg)
    for k, v in a.state_dict().items():
        assert torch.equal(v, b.state_dict()[k]), k
    path = save_encoder(tmp_path / "enc.pt", a, {"note": "test"})
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["spec"]["keypoints"] == 8 and meta["out_dim"] == 56 and meta["note"] == "test"
    torch.load(path, weights_only=True)  # plain tensors only
    back = load_encoder(path)
    x = box_crops(5, 10, seed=6)
    e1, e2 = ImageFeatureAdapter(a).embed(x), ImageFeatureAdapter(back).embed(x)
    assert e1.shape == (5, 56) and e1.dtype == np.float32
    assert np.array_equal(e1, e2)
    with pytest.raises(FileNotFoundError):
        load_encoder(tmp_path / "missing.pt")


def test_features_have_the_documented_shape_and_are_deterministic() -> None:
    torch.manual_seed(0)
    ad = ImageFeatureAdapter(KeypointEncoder(ImageEncoderSpec()).eval())
    x = box_crops(7, 12, seed=7)
    e = ad.embed(x)
    assert e.shape == (7, 608)  # 32 keypoint x, 32 keypoint y, 32 amounts, 32 maps x 4 x 4 grid cells
    assert np.all(np.abs(e[:, :64]) <= 1.0)  # keypoint positions lie in [-1, 1]
    assert np.all(e[:, 64:] >= 0.0)  # amounts and grid cells are mean ReLU activations
    assert np.array_equal(ad.embed(x[::-1]), e[::-1])  # cached or not, the same numbers
    fresh = ImageFeatureAdapter(ad.encoder)
    assert np.allclose(fresh.embed(x), e, atol=1e-6)
    small = box_crops(3, 6, seed=8, size=32)  # other sizes are resized to the native 64 x 64
    assert ad.embed(small).shape == (3, 608)
    assert ad.embed(np.zeros((0, 64, 64, 3), np.uint8)).shape == (0, 608)


def test_the_shipped_weights_embed_packing_crops() -> None:
    from envs2d.registry import make_env

    path = builtin_weights_path()
    meta = json.loads(path.with_suffix(".json").read_text())
    assert path.stat().st_size < 2_000_000 and meta["out_dim"] == 608
    assert meta["data"]["split"] == "train" and "packing" in meta["data"]["envs"]
    env = make_env("packing")
    task = env.sample_task("train", np.random.default_rng(0))
    obs = env.observe(task.init)
    crops = np.stack([obs.crops[n] for n in sorted(obs.crops)])
    assert crops.shape[1:] == (64, 64, 3)
    e = image_adapter().embed(crops)
    assert e.shape == (crops.shape[0], 608) and np.all(np.isfinite(e))
    assert image_adapter() is image_adapter(path)


HELD = EffectHypothesis(("ball",), (ControllerEffect("pick", EffectKind.ADD, (1,)),
                                    ControllerEffect("place", EffectKind.DELETE, (1,))))


def test_builtin_encoder_trains_a_head_on_frozen_features_computed_once(tmp_path: Path,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    index = DatasetIndex(with_points_and_crops(make_dataset(n_traj=8, n_balls=2, steps=6, seed=3)))
    calls: list[int] = []
    forward = ImageFeatureAdapter._forward

    def counted(self: ImageFeatureAdapter, crops: np.ndarray, batch: int = 256) -> np.ndarray:
        calls.append(int(crops.shape[0]))
        return forward(self, crops, batch)

    monkeypatch.setattr(ImageFeatureAdapter, "_forward", counted)
    image_adapter()._cache.clear()
    cfg = TrainConfig(epochs=20, batch_transitions=16, encoders={"ball": EncoderConfig("builtin")})
    trainer = Trainer(index, cfg)
    r = train_hypotheses(trainer, [HELD])[0]
    train_hypotheses(trainer, [HELD])
    assert len(calls) == 1  # one pass over the dataset's crops, then reused by every training
    assert r.classifier.feature_dims["ball"] == 2 + 608
    assert r.val_loss < 0.2
    r.classifier.save(tmp_path / "c.pt")
    back = LearnedClassifier.load(tmp_path / "c.pt")
    s = index.dataset.trajectories[0].states[2]
    assert np.allclose(back.probabilities(s)[1], r.classifier.probabilities(s)[1], atol=1e-6)


def test_auto_encoders_pick_the_image_encoder_choice() -> None:
    index = DatasetIndex(with_points_and_crops(make_dataset(n_traj=2, n_balls=1, steps=2, seed=0)))
    crops_only = SimpleNamespace(points=None, crops=index.tables["ball"].crops)
    tables = {"ball": crops_only, "robot": index.tables["robot"]}
    assert auto_encoders(tables)["ball"].kind == "builtin"
    assert auto_encoders(tables, "cnn")["ball"].kind == "cnn"
    assert auto_encoders(tables, "dino:/w.pth")["ball"].dino_path == "/w.pth"
    assert image_encoder_config("builtin:/x.pt").image_weights == "/x.pt"
    for bad in ("dino", "vit", "cnn:x"):
        with pytest.raises(ValueError, match="image encoder must be one of"):
            image_encoder_config(bad)


def test_a_classifier_refuses_image_features_of_other_weights(tmp_path: Path) -> None:
    from unipred_pddl.learning import image_encoder

    index = DatasetIndex(with_points_and_crops(make_dataset(n_traj=4, n_balls=1, steps=4, seed=4)))
    path = tmp_path / "enc.pt"
    save_encoder(path, KeypointEncoder(TINY))
    enc = EncoderConfig("builtin", image_weights=str(path))
    r = train_hypotheses(Trainer(index, TrainConfig(epochs=2, encoders={"ball": enc})), [HELD])[0]
    s = index.dataset.trajectories[0].states[1]
    r.classifier.probabilities(s)
    save_encoder(path, KeypointEncoder(ImageEncoderSpec(size=32, channels=(8, 8), keypoints=4, grid=(0, 0))))
    image_encoder._ADAPTERS.clear()
    with pytest.raises(ValueError, match="weights changed"):
        r.classifier.probabilities(s)


def test_one_call_may_embed_more_distinct_crops_than_the_cache_keeps() -> None:
    torch.manual_seed(0)
    encoder = KeypointEncoder(ImageEncoderSpec()).eval()
    ad = ImageFeatureAdapter(encoder, cache_size=4)
    first = box_crops(3, 10, seed=1)
    ad.embed(first)  # cached: the oldest entries when the next call overflows the cache
    x = np.concatenate([first, box_crops(6, 14, seed=2), first[:1]])
    e = ad.embed(x)
    assert e.shape == (10, 608)
    assert np.allclose(e, ImageFeatureAdapter(encoder).embed(x), atol=1e-6)
    assert len(ad._cache) == 4
