"""Per-object feature extractors behind one interface, chosen per object type.

A classifier for ψ(o1, ..., ok) embeds every argument object with its type's extractor and feeds the
concatenated embeddings to an MLP head. Extractors (``FeatureExtractor``) take a dict of batched
per-object inputs — always ``"features"`` float [M, K]; ``"points"`` float [M, P, 2] and ``"crops"``
float [M, 3, H, W] in [0, 1] where the modality needs them — and return [M, out_dim]:

- ``vector``: the standardised feature vector (the MLP on concatenated features);
- ``pointnet``: a PointNet-style set encoder (shared point MLP + max pool) on the object's 2D point
  set, optionally concatenated with its features (Tools);
- ``cnn``: a small CNN on the object's RGB crop, optionally with its features (Packing, Table Clean
  image mode);
- ``builtin``: the package's own frozen image encoder (``image_encoder.py``: a spatial-keypoint
  convolutional autoencoder pretrained self-supervised on unlabeled crops; no download, no GPU), or
  one rebuilt by ``unipred pretrain-encoder`` (``image_weights``); its features of the crop are
  computed once per dataset and then treated as features, appended after the named ones;
- ``dino``: a frozen pretrained ViT (DINO / DINOv2 key layout, timm naming) loaded from a local file
  the user has; its CLS embedding of the crop is computed once per dataset and then treated as
  features (never downloads anything).

Standardisation statistics are buffers, fitted on the dataset the classifier is trained on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch
from torch import nn

KINDS = ("vector", "pointnet", "cnn", "builtin", "dino")
FROZEN = ("builtin", "dino")  # kinds whose crop embeddings are computed once and read as features
IMAGE_KINDS = ("cnn", *FROZEN)  # kinds that read crops
IMAGE_COMPONENTS = 4  # principal components of a frozen embedding under the image-encoder choice
IMAGE_ENCODERS = ("builtin", "cnn", "dino:PATH", "builtin:PATH")  # choices of ``image_encoder_config``


@dataclass(frozen=True)
class EncoderConfig:
    """How objects of one type are embedded."""

    kind: str = "vector"  # vector | pointnet | cnn | builtin | dino
    out_dim: int = 32  # embedding size of the pointnet / cnn branch
    hidden: int = 32  # hidden width of the branch
    with_features: bool = True  # concatenate the standardised feature vector (pointnet, cnn, builtin, dino)
    image_weights: str | None = None  # builtin: a weights file of `unipred pretrain-encoder` (None: the shipped)
    # pointnet with features: read each point set relative to its own centroid, so the embedding
    # describes the object's shape wherever it stands (its position reaches the head through the
    # features and the pair differences). Without features, or False: world coordinates as they are.
    centre_points: bool = True
    # builtin / dino: the embedding reaches the head as its first `components` principal components
    # (whitened), fitted without labels on the dataset's crops of the type; 0 keeps every dimension.
    # A predicate learned from ~20 demonstrated changes cannot fit a head on 608 image features and
    # generalise, but a few components suffice (Packing's region widths, see docs/benchmarks.md)
    components: int = 0
    dino_path: str | None = None  # local state dict (dino)
    dino_heads: int | None = None  # attention heads (default: embed_dim // 64, at least 1)

    @property
    def centres_points(self) -> bool:
        return self.kind == "pointnet" and self.centre_points and self.with_features

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"encoder kind must be one of {KINDS}, got {self.kind!r}")
        if self.kind == "dino" and not self.dino_path:
            raise ValueError("encoder kind 'dino' needs dino_path (a local state-dict file)")

    def to_json(self) -> dict[str, Any]:
        from .config_io import config_to_json

        out: dict[str, Any] = config_to_json(self)
        return out

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> EncoderConfig:
        from .config_io import config_from_json

        return config_from_json(EncoderConfig, d)


class FeatureExtractor(nn.Module):
    """Maps batched per-object inputs to embeddings [M, out_dim]."""

    out_dim: int
    needs: tuple[str, ...] = ("features",)
    # every output column is one named feature (standardised), no embedding dimension
    named_only: bool = False

    def forward(self, inputs: Mapping[str, torch.Tensor]) -> torch.Tensor:  # pragma: no cover - abstract
        raise NotImplementedError


class _Standardise(nn.Module):
    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, mean: np.ndarray, std: np.ndarray) -> None:
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(np.asarray(mean, np.float32)))
        self.register_buffer("std", torch.as_tensor(np.maximum(np.asarray(std, np.float32), 1e-6)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


def feature_stats(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-dimension mean and std; constant dimensions get std 1 (they carry no information)."""
    x = np.asarray(x, np.float64).reshape(x.shape[0], -1) if x.size else np.zeros((1, x.shape[-1]))
    mean, std = x.mean(0), x.std(0)
    std[std < 1e-6] = 1.0
    return mean.astype(np.float32), std.astype(np.float32)


class VectorEncoder(FeatureExtractor):
    """The standardised features; with ``keep`` and ``basis``, the kept columns as they are and the
    others replaced by ``basis`` [k, D] applied to the whole standardised vector (principal
    components of frozen image features, see ``principal_basis``)."""

    keep: torch.Tensor
    basis: torch.Tensor

    def __init__(self, mean: np.ndarray, std: np.ndarray, keep: np.ndarray | None = None,
                 basis: np.ndarray | None = None) -> None:
        super().__init__()
        self.norm = _Standardise(mean, std)
        self.projected = basis is not None
        self.named_only = not self.projected
        if basis is not None:
            self.register_buffer("keep", torch.as_tensor(np.asarray(keep, bool)))
            self.register_buffer("basis", torch.as_tensor(np.asarray(basis, np.float32)))
            self._keep_idx = torch.as_tensor(np.flatnonzero(np.asarray(keep, bool)))
            self.out_dim = int(np.asarray(keep, bool).sum()) + int(basis.shape[0])
        else:
            self.out_dim = int(np.asarray(mean).shape[0])

    def forward(self, inputs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        z = self.norm(inputs["features"])
        if not self.projected:
            return z
        return torch.cat([z[..., self._keep_idx], z @ self.basis.T], dim=-1)


def principal_basis(z: np.ndarray, columns: np.ndarray, k: int) -> np.ndarray:
    """[k, D]: the first ``k`` principal directions of the standardised ``z`` [N, D] restricted to
    ``columns`` (zero elsewhere), scaled so each component has unit variance over ``z``'s rows
    (fewer when the data has fewer non-degenerate directions; constant ones get weight 0)."""
    cols = np.flatnonzero(columns)
    x = np.asarray(z, np.float64)[:, cols]
    x = x - x.mean(axis=0)
    cov = x.T @ x / max(1, x.shape[0] - 1)
    vals, vecs = np.linalg.eigh(cov)
    order = np.argsort(vals)[::-1][:k]
    out = np.zeros((k, z.shape[1]), np.float32)
    for r, i in enumerate(order):
        if vals[i] > 1e-9:
            out[r, cols] = vecs[:, i] / np.sqrt(vals[i])
    return out


def _image_columns(config: EncoderConfig, total: int, named: int) -> np.ndarray:
    """Which of a frozen kind's ``total`` input columns are the image embedding (``builtin`` appends
    it after the ``named`` features, ``dino`` puts it first; without features all are)."""
    mask = np.ones(total, bool)
    if config.with_features:
        if config.kind == "builtin":
            mask[:named] = False
        else:
            mask[total - named:] = False
    return mask


def centred(points: np.ndarray) -> np.ndarray:
    """Point sets [..., P, 2] relative to their own centroids."""
    return points - points.mean(axis=-2, keepdims=True)


class PointNetEncoder(FeatureExtractor):
    """Shared MLP on every point (2 → hidden → out_dim), max-pooled over the set. With ``centre``
    the points are first taken relative to the set's centroid (translation invariant)."""

    needs = ("features", "points")

    def __init__(self, point_mean: np.ndarray, point_std: np.ndarray, hidden: int = 32, out_dim: int = 32,
                 feature_mean: np.ndarray | None = None, feature_std: np.ndarray | None = None,
                 centre: bool = False) -> None:
        super().__init__()
        self.centre = centre
        self.pnorm = _Standardise(point_mean, point_std)
        self.point_mlp = nn.Sequential(nn.Linear(2, hidden), nn.ReLU(), nn.Linear(hidden, out_dim), nn.ReLU())
        self.post = nn.Linear(out_dim, out_dim)
        self.fnorm = None if feature_mean is None else _Standardise(feature_mean, _given(feature_std))
        self.out_dim = out_dim + (0 if feature_mean is None else int(np.asarray(feature_mean).shape[0]))

    def forward(self, inputs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        pts = inputs["points"]
        inverse: torch.Tensor | None = None
        if self.centre:
            pts = pts - pts.mean(dim=-2, keepdim=True)
            # a rigid object shows the same centred set in every state: embed each distinct set once
            key = torch.round(pts.reshape(pts.shape[0], -1) * 1e4)
            _, inverse = torch.unique(key, dim=0, return_inverse=True)
            first = torch.zeros(int(inverse.max()) + 1 if inverse.numel() else 0, dtype=torch.int64)
            first.scatter_(0, inverse, torch.arange(inverse.shape[0]))
            pts = pts[first]
        h = self.point_mlp(self.pnorm(pts))  # [M or distinct sets, P, out]
        emb = self.post(h.max(dim=-2).values)
        if inverse is not None:
            emb = emb[inverse]
        if self.fnorm is None:
            return emb
        return torch.cat([emb, self.fnorm(inputs["features"])], dim=-1)


class CropCNNEncoder(FeatureExtractor):
    """Two strided 3x3 convolutions, global average pooling and a linear layer on an RGB crop."""

    needs = ("features", "crops")

    def __init__(self, hidden: int = 16, out_dim: int = 32, feature_mean: np.ndarray | None = None,
                 feature_std: np.ndarray | None = None) -> None:
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(3, hidden, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(hidden, hidden, 3, stride=2, padding=1), nn.ReLU(),
        )
        self.head = nn.Linear(hidden, out_dim)
        self.fnorm = None if feature_mean is None else _Standardise(feature_mean, _given(feature_std))
        self.out_dim = out_dim + (0 if feature_mean is None else int(np.asarray(feature_mean).shape[0]))

    def forward(self, inputs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        h = self.conv(inputs["crops"] - 0.5).mean(dim=(-2, -1))
        emb = self.head(h)
        if self.fnorm is None:
            return emb
        return torch.cat([emb, self.fnorm(inputs["features"])], dim=-1)


# -- DINO-style pretrained backbone (frozen) ---------------------------------------------------------

class _Attention(nn.Module):  # the timm / DINO key layout: attn.qkv, attn.proj
    def __init__(self, dim: int) -> None:
        super().__init__()
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)


class _Mlp(nn.Module):  # mlp.fc1, mlp.fc2
    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.fc2 = nn.Linear(hidden, dim)


class _LayerScale(nn.Module):  # ls1.gamma, ls2.gamma
    def __init__(self, dim: int) -> None:
        super().__init__()
        self.gamma = nn.Parameter(torch.ones(dim))


class _PatchEmbed(nn.Module):  # patch_embed.proj
    def __init__(self, dim: int, patch: int) -> None:
        super().__init__()
        self.proj = nn.Conv2d(3, dim, patch, stride=patch)


class _Block(nn.Module):
    def __init__(self, dim: int, heads: int, mlp_dim: int, layerscale: bool) -> None:
        super().__init__()
        self.heads = heads
        self.norm1 = nn.LayerNorm(dim, eps=1e-6)
        self.attn = _Attention(dim)
        self.norm2 = nn.LayerNorm(dim, eps=1e-6)
        self.mlp = _Mlp(dim, mlp_dim)
        if layerscale:
            self.ls1 = _LayerScale(dim)
            self.ls2 = _LayerScale(dim)
        self.layerscale = layerscale

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        qkv = self.attn.qkv(self.norm1(x)).reshape(b, n, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        a = torch.nn.functional.scaled_dot_product_attention(qkv[0], qkv[1], qkv[2])
        a = self.attn.proj(a.transpose(1, 2).reshape(b, n, d))
        x = x + (a * self.ls1.gamma if self.layerscale else a)
        m = self.mlp.fc2(torch.nn.functional.gelu(self.mlp.fc1(self.norm2(x))))
        return x + (m * self.ls2.gamma if self.layerscale else m)


class _ViT(nn.Module):
    def __init__(self, dim: int, patch: int, grid: int, depth: int, heads: int, mlp_dim: int,
                 registers: int, layerscale: bool) -> None:
        super().__init__()
        self.patch, self.grid = patch, grid
        self.patch_embed = _PatchEmbed(dim, patch)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + grid * grid, dim))
        self.register_tokens = nn.Parameter(torch.zeros(1, registers, dim)) if registers else None
        self.blocks = nn.ModuleList(_Block(dim, heads, mlp_dim, layerscale) for _ in range(depth))
        self.norm = nn.LayerNorm(dim, eps=1e-6)

    def forward(self, img: torch.Tensor) -> torch.Tensor:
        x = self.patch_embed.proj(img).flatten(2).transpose(1, 2)
        x = torch.cat([self.cls_token.expand(x.shape[0], -1, -1), x], dim=1) + self.pos_embed
        if self.register_tokens is not None:
            x = torch.cat([x[:, :1], self.register_tokens.expand(x.shape[0], -1, -1), x[:, 1:]], dim=1)
        for blk in self.blocks:
            x = blk(x)
        return self.norm(x)[:, 0]


IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class DinoFeatureAdapter:
    """A frozen ViT built from a DINO-style state dict on local disk; ``embed`` gives CLS features.

    Accepted files: a ``torch.save``'d state dict (optionally under ``"model"``, ``"state_dict"`` or
    ``"teacher"``, optionally with ``module.`` / ``backbone.`` prefixes) with the timm / DINOv2 key
    layout (``patch_embed.proj``, ``cls_token``, ``pos_embed``, ``blocks.N.{norm1,attn.qkv,attn.proj,
    norm2,mlp.fc1,mlp.fc2[,ls1.gamma,ls2.gamma]}``, ``norm``, optional ``register_tokens``). The
    architecture (width, depth, patch and grid size) is read off the tensor shapes; the number of
    heads is not stored in the weights, so pass ``num_heads`` when it is not ``width // 64``.
    """

    def __init__(self, path: str | Path, num_heads: int | None = None) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"DINO weights not found at {self.path} (a local state-dict file; "
                                    "nothing is downloaded)")
        raw = torch.load(self.path, map_location="cpu", weights_only=True)
        for key in ("model", "state_dict", "teacher"):
            if isinstance(raw, dict) and key in raw and isinstance(raw[key], dict):
                raw = raw[key]
        sd = {}
        for k, v in raw.items():
            for pre in ("module.", "backbone."):
                if k.startswith(pre):
                    k = k[len(pre):]
            sd[k] = v
        sd = {k: v for k, v in sd.items() if not k.startswith(("head.", "mask_token"))}
        try:
            w = sd["patch_embed.proj.weight"]
            dim, patch = int(w.shape[0]), int(w.shape[-1])
            n_pos = int(sd["pos_embed"].shape[1]) - 1
            depth = 1 + max(int(k.split(".")[1]) for k in sd if k.startswith("blocks."))
            mlp_dim = int(sd["blocks.0.mlp.fc1.weight"].shape[0])
        except (KeyError, ValueError) as e:
            raise ValueError(f"{self.path}: not a DINO/ViT state dict (missing or malformed {e})") from None
        grid = round(math.sqrt(n_pos))
        if grid * grid != n_pos:
            raise ValueError(f"{self.path}: pos_embed has {n_pos} patch positions, not a square grid")
        heads = num_heads or max(1, dim // 64)
        if dim % heads:
            raise ValueError(f"{self.path}: width {dim} is not divisible by num_heads={heads}")
        registers = int(sd["register_tokens"].shape[1]) if "register_tokens" in sd else 0
        self.model = _ViT(dim, patch, grid, depth, heads, mlp_dim, registers, "blocks.0.ls1.gamma" in sd)
        missing, unexpected = self.model.load_state_dict(sd, strict=False)
        if missing or unexpected:
            raise ValueError(f"{self.path}: state dict does not fit the ViT layout "
                             f"(missing {sorted(missing)[:5]}, unexpected {sorted(unexpected)[:5]})")
        self.model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.dim = dim
        self.image_size = patch * grid

    @torch.no_grad()
    def embed(self, crops: np.ndarray, batch: int = 64) -> np.ndarray:
        """CLS embeddings float32 [N, dim] of RGB crops uint8 [N, H, W, 3] (resized to the native size)."""
        out = []
        mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
        std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
        for i in range(0, crops.shape[0], batch):
            x = torch.as_tensor(np.asarray(crops[i:i + batch])).permute(0, 3, 1, 2).float() / 255.0
            x = torch.nn.functional.interpolate(x, size=(self.image_size, self.image_size), mode="bilinear",
                                                align_corners=False)
            out.append(self.model((x - mean) / std))
        return torch.cat(out).numpy().astype(np.float32) if out else np.zeros((0, self.dim), np.float32)


_ADAPTERS: dict[tuple[str, int | None], DinoFeatureAdapter] = {}


def dino_adapter(path: str | Path, num_heads: int | None = None) -> DinoFeatureAdapter:
    """A cached adapter per (file, heads)."""
    key = (str(Path(path).resolve()), num_heads)
    if key not in _ADAPTERS:
        _ADAPTERS[key] = DinoFeatureAdapter(path, num_heads)
    return _ADAPTERS[key]


# -- inputs -------------------------------------------------------------------------------------------

def raw_inputs(config: EncoderConfig, features: np.ndarray, points: np.ndarray | None,
               crops: np.ndarray | None, type_name: str = "") -> dict[str, np.ndarray]:
    """The arrays an extractor of ``config`` reads, from one type's table (or one state's objects).

    For ``builtin`` and ``dino`` the crops are embedded here (once per array; the caller keeps the
    result, e.g. ``Trainer`` per dataset type) and become features: ``builtin`` appends them after the
    named features (whose columns keep their places), ``dino`` puts them first."""
    out: dict[str, np.ndarray] = {"features": np.asarray(features, np.float32)}
    if config.kind == "pointnet":
        if points is None:
            raise ValueError(f"type {type_name}: encoder 'pointnet' needs a point set for every object "
                             "in every state (dataset arrays points/<object>)")
        out["points"] = np.asarray(points, np.float32)
    elif config.kind in ("cnn", *FROZEN):
        if crops is None:
            raise ValueError(f"type {type_name}: encoder '{config.kind}' needs an RGB crop of one size for "
                             "every object in every state (dataset arrays crops/<object>)")
        if config.kind == "cnn":
            out["crops"] = np.asarray(crops, np.uint8)
        elif config.kind == "builtin":
            from .image_encoder import image_adapter

            emb = image_adapter(config.image_weights).embed(np.asarray(crops, np.uint8))
            out["features"] = (np.concatenate([out["features"], emb], axis=1) if config.with_features else emb)
        else:
            emb = dino_adapter(_given(config.dino_path), config.dino_heads).embed(np.asarray(crops, np.uint8))
            out["features"] = (np.concatenate([emb, out["features"]], axis=1) if config.with_features else emb)
    return out


def to_tensors(raw: Mapping[str, np.ndarray]) -> dict[str, torch.Tensor]:
    out = {k: torch.as_tensor(v) for k, v in raw.items() if k != "crops"}
    if "crops" in raw:
        out["crops"] = torch.as_tensor(raw["crops"]).permute(0, 3, 1, 2).float() / 255.0
    return out


def build_extractor(config: EncoderConfig, raw: Mapping[str, np.ndarray], named: int | None = None
                    ) -> FeatureExtractor:
    """An extractor with its standardisation (and, for a frozen kind with ``components``, its
    principal components) fitted on ``raw`` (see ``raw_inputs``); ``named``: how many of the input
    columns are the type's named features."""
    fm, fs = feature_stats(raw["features"])
    if config.kind in FROZEN and config.components > 0:
        f = np.asarray(raw["features"], np.float32)
        image = _image_columns(config, f.shape[1], f.shape[1] if named is None else named)
        basis = principal_basis((f - fm) / fs, image, config.components)
        return VectorEncoder(fm, fs, ~image, basis)
    if config.kind in ("vector", *FROZEN):
        return VectorEncoder(fm, fs)
    feats = (fm, fs) if config.with_features else (None, None)
    if config.kind == "pointnet":
        pts = centred(raw["points"]) if config.centres_points else raw["points"]
        pm, ps = feature_stats(pts.reshape(-1, 2))
        return PointNetEncoder(pm, ps, config.hidden, config.out_dim, feats[0], feats[1],
                               centre=config.centres_points)
    return CropCNNEncoder(config.hidden, config.out_dim, *feats)


def empty_extractor(config: EncoderConfig, feature_dim: int, named: int | None = None) -> FeatureExtractor:
    """An extractor of the right shapes whose buffers a saved state dict will overwrite."""
    z, o = np.zeros(feature_dim, np.float32), np.ones(feature_dim, np.float32)
    if config.kind in FROZEN and config.components > 0:
        image = _image_columns(config, feature_dim, feature_dim if named is None else named)
        return VectorEncoder(z, o, ~image, np.zeros((config.components, feature_dim), np.float32))
    if config.kind in ("vector", *FROZEN):
        return VectorEncoder(z, o)
    feats = (z, o) if config.with_features else (None, None)
    if config.kind == "pointnet":
        return PointNetEncoder(np.zeros(2), np.ones(2), config.hidden, config.out_dim, feats[0], feats[1],
                               centre=config.centres_points)
    return CropCNNEncoder(config.hidden, config.out_dim, *feats)


def image_encoder_config(choice: str = "builtin") -> EncoderConfig:
    """The encoder of a type with crops for a user's choice: ``builtin`` (the shipped frozen
    encoder), ``builtin:PATH`` (one rebuilt by ``unipred pretrain-encoder``), ``cnn`` (a small CNN
    trained with each classifier) or ``dino:PATH`` (a local DINO-style state dict)."""
    kind, sep, path = choice.partition(":")
    if kind == "builtin":
        return EncoderConfig("builtin", image_weights=path or None, components=IMAGE_COMPONENTS)
    if kind == "cnn" and not sep:
        return EncoderConfig("cnn")
    if kind == "dino" and path:
        return EncoderConfig("dino", dino_path=path, components=IMAGE_COMPONENTS)
    raise ValueError(f"image encoder must be one of {', '.join(IMAGE_ENCODERS)}, got {choice!r}")


def auto_encoders(tables: Mapping[str, Any], image_encoder: str = "builtin") -> dict[str, EncoderConfig]:
    """A default per type from what the data holds: ``pointnet`` where every object of the type has a
    point set, ``image_encoder_config(image_encoder)`` where it has a crop (default: the built-in
    frozen encoder), else ``vector`` (features are always concatenated)."""
    out: dict[str, EncoderConfig] = {}
    image = image_encoder_config(image_encoder)
    for t, tab in sorted(tables.items()):
        if getattr(tab, "points", None) is not None:
            out[t] = EncoderConfig("pointnet")
        elif getattr(tab, "crops", None) is not None:
            out[t] = image
        else:
            out[t] = EncoderConfig("vector")
    return out


T = TypeVar("T")


def _given(x: T | None) -> T:
    """``x``, which the caller's own check guarantees is set (means come with their deviations;
    the dino kind requires its weights file)."""
    if x is None:
        raise ValueError("a required encoder input is missing")
    return x
