"""Encoders per modality and the local DINO-style weight adapter."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from toyworld import make_dataset, with_points_and_crops

from unipred_pddl.learning import ControllerEffect, DatasetIndex, EffectHypothesis, EffectKind
from unipred_pddl.learning.classifiers import LearnedClassifier, TrainConfig, Trainer, train_hypotheses
from unipred_pddl.learning.encoders import DinoFeatureAdapter, EncoderConfig, _ViT

HELD = EffectHypothesis(("ball",), (ControllerEffect("pick", EffectKind.ADD, (1,)),
                                    ControllerEffect("place", EffectKind.DELETE, (1,))))
WRONG = EffectHypothesis(("ball",), (ControllerEffect("pick", EffectKind.DELETE, (1,)),))


@pytest.fixture(scope="module")
def rich() -> DatasetIndex:
    return DatasetIndex(with_points_and_crops(make_dataset(n_traj=10, n_balls=2, steps=8, seed=2)))


@pytest.mark.parametrize("kind", ["pointnet", "cnn"])
def test_set_and_crop_encoders_learn_without_features(rich: DatasetIndex, kind: str, tmp_path) -> None:
    # with_features=False: the predicate must be read off the point set / the crop alone
    enc = EncoderConfig(kind, out_dim=8, hidden=8, with_features=False)
    cfg = TrainConfig(epochs=40, batch_transitions=16, seed=0, encoders={"ball": enc})
    good, wrong = train_hypotheses(Trainer(rich, cfg), [HELD, WRONG])
    assert good.val_loss < 0.1 < wrong.val_loss
    good.classifier.save(tmp_path / "c.pt")
    back = LearnedClassifier.load(tmp_path / "c.pt")
    s = rich.dataset.trajectories[0].states[3]
    assert np.allclose(back.probabilities(s)[1], good.classifier.probabilities(s)[1], atol=1e-6)


def _tiny_vit_file(path, prefix: str = "module.") -> _ViT:
    torch.manual_seed(0)
    vit = _ViT(dim=16, patch=4, grid=2, depth=2, heads=2, mlp_dim=32, registers=1, layerscale=True)
    for p in vit.parameters():
        torch.nn.init.normal_(p, std=0.2)
    sd = {prefix + k: v for k, v in vit.state_dict().items()}
    sd[prefix + "head.weight"] = torch.zeros(3, 16)  # a classification head is ignored
    torch.save({"teacher": sd}, path)
    return vit.eval()


def test_dino_adapter_loads_local_weights_and_embeds(tmp_path, rich: DatasetIndex) -> None:
    vit = _tiny_vit_file(tmp_path / "dino.pth")
    ad = DinoFeatureAdapter(tmp_path / "dino.pth", num_heads=2)
    assert ad.dim == 16 and ad.image_size == 8
    crops = rich.tables["ball"].crops[:5]
    emb = ad.embed(crops)
    x = torch.as_tensor(crops).permute(0, 3, 1, 2).float() / 255.0
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    with torch.no_grad():
        want = vit((x - mean) / std).numpy()
    assert emb.shape == (5, 16) and np.allclose(emb, want, atol=1e-5)
    # as an encoder: frozen embeddings (+ features) under a trained MLP
    cfg = TrainConfig(epochs=10, encoders={"ball": EncoderConfig("dino", dino_path=str(tmp_path / "dino.pth"),
                                                                 dino_heads=2)})
    r = train_hypotheses(Trainer(rich, cfg), [HELD])[0]
    assert r.classifier.feature_dims["ball"] == 16 + 2
    assert np.isfinite(r.val_loss)


def test_dino_adapter_errors_are_clear(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="nothing is downloaded"):
        DinoFeatureAdapter(tmp_path / "missing.pth")
    torch.save({"foo": torch.zeros(2)}, tmp_path / "bad.pth")
    with pytest.raises(ValueError, match="not a DINO/ViT state dict"):
        DinoFeatureAdapter(tmp_path / "bad.pth")
    with pytest.raises(ValueError, match="dino_path"):
        EncoderConfig("dino")


def test_auto_encoders_follow_the_data(rich: DatasetIndex) -> None:
    from unipred_pddl.learning.encoders import auto_encoders

    enc = auto_encoders(rich.tables)
    assert enc["ball"].kind == "pointnet" and enc["robot"].kind == "vector"


def test_a_point_set_classifier_grounds_states_without_objects_of_its_type(rich: DatasetIndex) -> None:
    """States with no object of an argument type have no groundings: nothing to embed, no error."""
    from dataclasses import replace as dc_replace

    enc = EncoderConfig("pointnet", out_dim=8, hidden=8)
    cfg = TrainConfig(epochs=2, batch_transitions=16, seed=0, encoders={"ball": enc})
    clf = train_hypotheses(Trainer(rich, cfg), [HELD])[0].classifier
    s = rich.dataset.trajectories[0].states[0]
    robot_only = dc_replace(s, objects=tuple(o for o in s.objects if o.type != "ball"),
                            points={k: v for k, v in s.points.items() if k == "r"})
    got = clf.probabilities_batch([robot_only, robot_only])
    assert [len(g) for g, _ in got] == [0, 0] and all(p.shape == (0,) for _, p in got)


def test_principal_components_of_frozen_features_are_whitened_and_leave_named_columns() -> None:
    from unipred_pddl.learning.encoders import VectorEncoder, principal_basis

    rng = np.random.default_rng(0)
    named = rng.normal(size=(400, 2))
    latent = rng.normal(size=(400, 2)) * [3.0, 1.0]  # two directions carry the image's variance
    image = latent @ rng.normal(size=(2, 30)) + 0.01 * rng.normal(size=(400, 30))
    z = np.c_[named, image].astype(np.float32)
    z = (z - z.mean(0)) / z.std(0)
    cols = np.r_[np.zeros(2, bool), np.ones(30, bool)]
    basis = principal_basis(z, cols, 3)
    assert basis.shape == (3, 32) and np.all(basis[:, :2] == 0)
    comp = z @ basis.T
    assert np.allclose(comp[:, :2].std(0), 1.0, atol=0.02)  # whitened
    assert comp[:, 2].std() < 0.5 or np.allclose(comp[:, 2].std(), 1.0, atol=0.05)
    enc = VectorEncoder(np.zeros(32), np.ones(32), ~cols, basis)
    out = enc({"features": torch.as_tensor(z)})
    assert enc.out_dim == 5 and out.shape == (400, 5)
    assert torch.allclose(out[:, :2], torch.as_tensor(z[:, :2]))  # named features pass unchanged


def test_a_builtin_classifier_with_components_saves_and_loads(rich: DatasetIndex, tmp_path) -> None:
    enc = EncoderConfig("builtin", components=3)
    cfg = TrainConfig(epochs=5, batch_transitions=16, seed=0, encoders={"ball": enc})
    [r] = train_hypotheses(Trainer(rich, cfg), [HELD])
    ex = r.classifier.net.extractors[r.classifier.net.slot["ball"]]
    assert ex.out_dim == len(rich.tables["ball"].feature_names) + 3
    r.classifier.save(tmp_path / "c.pt")
    back = LearnedClassifier.load(tmp_path / "c.pt")
    s = rich.dataset.trajectories[0].states[3]
    assert np.allclose(back.probabilities(s)[1], r.classifier.probabilities(s)[1], atol=1e-6)


def test_only_plain_vector_encoders_count_as_named_inputs() -> None:
    """The group lasso of ``TrainConfig.input_sparsity`` weighs a classifier only when every input
    is a named feature: plain standardised features are; point-set, crop and projected image
    embeddings are not."""
    from unipred_pddl.learning.encoders import CropCNNEncoder, PointNetEncoder, VectorEncoder

    assert VectorEncoder(np.zeros(3), np.ones(3)).named_only
    projected = VectorEncoder(np.zeros(4), np.ones(4), keep=np.array([1, 1, 0, 0], bool), basis=np.ones((1, 4)))
    assert not projected.named_only
    assert not PointNetEncoder(np.zeros(2), np.ones(2)).named_only
    assert not CropCNNEncoder().named_only


def test_a_learned_encoder_trains_in_a_group_as_alone(rich: DatasetIndex) -> None:
    """A point set encoder has weights, so its group trains through ``vmap`` (a vector encoder's
    through the precomputed head inputs); either way a hypothesis trains alike alone and in a group."""
    from unipred_pddl.learning.classifiers import train_sequential

    enc = EncoderConfig("pointnet", out_dim=8, hidden=8)
    cfg = TrainConfig(epochs=4, batch_transitions=16, seed=0, encoders={"ball": enc}, relative_positions=False)
    trainer = Trainer(rich, cfg)
    assert not trainer.new_net(trainer.prepared(("ball",)), HELD).fixed_inputs
    assert Trainer(rich, TrainConfig()).new_net(Trainer(rich, TrainConfig()).prepared(("ball",)), HELD).fixed_inputs
    grouped = train_hypotheses(trainer, [HELD, WRONG])
    alone = train_sequential(Trainer(rich, cfg), [HELD, WRONG])
    for g, a in zip(grouped, alone, strict=True):
        assert g.val_loss == pytest.approx(a.val_loss, rel=1e-4, abs=1e-6)
