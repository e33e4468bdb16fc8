"""The built-in frozen image encoder: a spatial-keypoint convolutional autoencoder, pretrained
self-supervised on unlabeled object crops, whose encoder half ships with the package.

Architecture (``ImageEncoderSpec``): an RGB crop, resized to ``size`` x ``size`` (64), goes through
three 3x3/5x5 convolutions (the first with stride 2, so the maps are ``size/2`` square) to
``keypoints`` score maps. Each map becomes, by a spatial softmax with a learned temperature, the
expected image position (x, y in [-1, 1], x to the right, y down) of what that channel detects,
and its mean activation ("how much of it there is"). The features are ``[x_1..x_K, y_1..y_K,
a_1..a_K]``: 3K numbers (96 for K = 32). Positions keep the layout a predicate may need (where an
edge, a wall or a divider lies; a distance between two of them is a difference of two features,
which an MLP head reads off linearly); the amounts say whether something is there at all.

Objective (the deep spatial autoencoder of Finn et al., 2016): a small MLP decoder reconstructs the
crop at half resolution from the 3K features alone, under a pixel loss plus a gradient-difference
loss (the squared error of horizontal and vertical finite differences), which weighs thin lines and
edges as much as large uniform areas. No labels are involved: only pixels. After pretraining the
decoder is dropped and the encoder is frozen.

Everything here is generic: it takes uint8 crops ``[N, H, W, 3]`` from anywhere. Which crops the
shipped weights were trained on is recorded in their JSON (see ``unipred pretrain-encoder``).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

FORMAT = "unipred-image-encoder"
FORMAT_VERSION = 1
WEIGHTS_PACKAGE = "unipred_pddl.learning.weights"
WEIGHTS_NAME = "image_encoder.pt"


@dataclass(frozen=True)
class ImageEncoderSpec:
    """The encoder's architecture (what is needed to rebuild it before loading weights)."""

    size: int = 64  # crops are resized to size x size
    channels: tuple[int, int] = (16, 32)  # widths of the first two convolutions
    keypoints: int = 32  # score maps: 3 * keypoints features (positions and amounts)
    grid: tuple[int, int] = (4, 4)  # rows x columns of the pooled grid of every map's activation ((0, 0): none)

    @property
    def code_dim(self) -> int:
        """What the decoder reads: keypoint positions and amounts."""
        return 3 * self.keypoints

    @property
    def out_dim(self) -> int:
        return self.code_dim + self.keypoints * self.grid[0] * self.grid[1]


@dataclass(frozen=True)
class PretrainConfig:
    """Self-supervised pretraining of the keypoint autoencoder."""

    epochs: int = 30  # passes over the crops
    batch: int = 64  # crops per minibatch
    lr: float = 2e-3  # Adam learning rate
    decoder_hidden: int = 256  # hidden width of the MLP decoder (dropped after training)
    gradient_weight: float = 4.0  # weight of the gradient-difference term against the pixel term
    seed: int = 0  # initial weights and minibatch order
    threads: int = 1  # torch threads


class KeypointEncoder(nn.Module):
    """Crops [N, 3, size, size] in [0, 1] -> features [N, 3K] (keypoint x, keypoint y, amount)."""

    xs: torch.Tensor
    ys: torch.Tensor

    def __init__(self, spec: ImageEncoderSpec = ImageEncoderSpec()) -> None:
        super().__init__()
        c1, c2 = spec.channels
        k = spec.keypoints
        self.spec = spec
        self.conv = nn.Sequential(
            nn.Conv2d(3, c1, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(c1, c2, 3, padding=1), nn.ReLU(),
            nn.Conv2d(c2, k, 3, padding=1),
        )
        self.log_temperature = nn.Parameter(torch.zeros(k))
        m = spec.size // 2
        grid = torch.linspace(-1.0, 1.0, m)
        self.register_buffer("xs", grid.repeat(m), persistent=False)  # x varies fastest (row-major)
        self.register_buffer("ys", grid.repeat_interleave(m), persistent=False)
        self.out_dim = spec.out_dim

    def _code(self, maps: torch.Tensor) -> torch.Tensor:
        h = maps.flatten(2)  # [N, K, M*M]
        p = torch.softmax(h * self.log_temperature.exp().unsqueeze(-1), dim=-1)
        kx, ky = p @ self.xs, p @ self.ys
        amount = torch.relu(h).mean(-1)
        return torch.cat([kx, ky, amount], dim=-1)

    def code(self, x: torch.Tensor) -> torch.Tensor:
        """The autoencoder's bottleneck [N, 3K]: keypoint x, keypoint y, amount."""
        return self._code(self.conv(x - 0.5))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The frozen features [N, out_dim]: the code, then each map's mean activation over a
        coarse grid (row-major per map), which keeps where several things lie when a map's
        keypoint can only say where one does."""
        maps = self.conv(x - 0.5)
        out = self._code(maps)
        gh, gw = self.spec.grid
        if gh and gw:
            out = torch.cat([out, nn.functional.adaptive_avg_pool2d(torch.relu(maps), (gh, gw)).flatten(1)], -1)
        return out


class _Decoder(nn.Module):
    def __init__(self, spec: ImageEncoderSpec, hidden: int) -> None:
        super().__init__()
        self.m = spec.size // 2
        self.net = nn.Sequential(nn.Linear(spec.code_dim, hidden), nn.ReLU(), nn.Linear(hidden, 3 * self.m * self.m))

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.net(z)).view(-1, 3, self.m, self.m)


def to_input(crops: np.ndarray, size: int) -> torch.Tensor:
    """uint8 [N, H, W, 3] -> float [N, 3, size, size] in [0, 1] (bilinear resize when needed)."""
    x = torch.as_tensor(np.ascontiguousarray(crops)).permute(0, 3, 1, 2).float() / 255.0
    if x.shape[-2:] != (size, size):
        x = nn.functional.interpolate(x, size=(size, size), mode="bilinear", align_corners=False)
    return x


def _gradient_difference(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    dxa, dxb = a[..., :, 1:] - a[..., :, :-1], b[..., :, 1:] - b[..., :, :-1]
    dya, dyb = a[..., 1:, :] - a[..., :-1, :], b[..., 1:, :] - b[..., :-1, :]
    return ((dxa - dxb) ** 2).mean() + ((dya - dyb) ** 2).mean()


def crops_hash(crops: np.ndarray) -> str:
    """sha256 of the crop array (shape and bytes): the training data's identity."""
    h = hashlib.sha256(json.dumps(list(crops.shape)).encode())
    h.update(np.ascontiguousarray(crops, np.uint8).tobytes())
    return h.hexdigest()


def pretrain_encoder(crops: np.ndarray, spec: ImageEncoderSpec = ImageEncoderSpec(),
                     config: PretrainConfig = PretrainConfig(),
                     progress: Callable[[int, float], None] | None = None) -> tuple[KeypointEncoder, dict[str, Any]]:
    """Train the keypoint autoencoder on uint8 crops [N, H, W, 3]; the frozen encoder and a record
    of the run (losses, seconds, data hash). Deterministic on CPU for a given seed and thread count.
    ``progress(epoch, loss)`` is called after every epoch."""
    if crops.ndim != 4 or crops.shape[-1] != 3 or crops.shape[0] == 0:
        raise ValueError(f"pretraining needs RGB crops [N, H, W, 3] with N > 0, got shape {crops.shape}")
    threads = torch.get_num_threads()
    torch.set_num_threads(config.threads)
    t0 = time.perf_counter()
    try:
        torch.manual_seed(config.seed)
        enc = KeypointEncoder(spec)
        dec = _Decoder(spec, config.decoder_hidden)
        x_all = to_input(crops, spec.size)
        target_all = nn.functional.avg_pool2d(x_all, 2)
        opt = torch.optim.Adam([*enc.parameters(), *dec.parameters()], lr=config.lr)
        rng = np.random.default_rng(config.seed)
        n = x_all.shape[0]
        losses: list[float] = []
        for epoch in range(config.epochs):
            perm = torch.as_tensor(rng.permutation(n))
            total = 0.0
            for s in range(0, n, config.batch):
                idx = perm[s:s + config.batch]
                rec = dec(enc.code(x_all[idx]))
                tgt = target_all[idx]
                loss = ((rec - tgt) ** 2).mean() + config.gradient_weight * _gradient_difference(rec, tgt)
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += float(loss.detach()) * idx.shape[0]
            losses.append(total / n)
            if progress is not None:
                progress(epoch + 1, losses[-1])
    finally:
        torch.set_num_threads(threads)
    enc.eval()
    for p in enc.parameters():
        p.requires_grad_(False)
    info = {"crops": int(n), "crop_shape": list(crops.shape[1:]), "data_sha256": crops_hash(crops),
            "losses": [round(v, 6) for v in losses], "seconds": round(time.perf_counter() - t0, 1)}
    return enc, info


# -- files --------------------------------------------------------------------------------------------

def save_encoder(path: Path | str, encoder: KeypointEncoder, record: Mapping[str, Any] | None = None) -> Path:
    """``path`` (a ``torch.save``'d state dict of tensors, loadable with ``weights_only=True``) and
    ``path.json`` (format, architecture, and ``record``: training config, data, losses)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sd = OrderedDict((k, v.detach().clone().contiguous()) for k, v in sorted(encoder.state_dict().items()))
    torch.save(sd, path)
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "spec": asdict(encoder.spec),
            "out_dim": encoder.out_dim, "weights_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            **dict(record or {})}
    path.with_suffix(".json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return path


def load_encoder(path: Path | str) -> KeypointEncoder:
    """The frozen encoder saved at ``path`` (its architecture from ``path.json``)."""
    path = Path(path)
    meta_path = path.with_suffix(".json")
    if not path.is_file() or not meta_path.is_file():
        raise FileNotFoundError(f"image encoder weights not found: {path} and {meta_path} are both needed")
    meta = json.loads(meta_path.read_text())
    if meta.get("format") != FORMAT or meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{meta_path}: not a {FORMAT} file of version {FORMAT_VERSION}")
    s = meta["spec"]
    grid = s.get("grid", (0, 0))
    spec = ImageEncoderSpec(int(s["size"]), (int(s["channels"][0]), int(s["channels"][1])), int(s["keypoints"]),
                            (int(grid[0]), int(grid[1])))
    enc = KeypointEncoder(spec)
    enc.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
    enc.eval()
    for p in enc.parameters():
        p.requires_grad_(False)
    return enc


def builtin_weights_path() -> Path:
    """The shipped weights (package data of ``unipred_pddl.learning.weights``)."""
    return Path(str(resources.files(WEIGHTS_PACKAGE).joinpath(WEIGHTS_NAME)))


class ImageFeatureAdapter:
    """A frozen image encoder with ``embed(crops)``; embeddings of crops seen before come from a
    cache keyed by the crop's bytes (classifiers embed the same observed crops many times); the
    cache keeps the ``cache_size`` most recent (20,000 x 608 floats: about 50 MB)."""

    def __init__(self, encoder: KeypointEncoder, cache_size: int = 20_000) -> None:
        self.encoder = encoder
        self.dim = encoder.out_dim
        self.size = encoder.spec.size
        self._cache: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self._cache_size = cache_size

    @torch.no_grad()
    def _forward(self, crops: np.ndarray, batch: int = 256) -> np.ndarray:
        out = [self.encoder(to_input(crops[i:i + batch], self.size)).numpy()
               for i in range(0, crops.shape[0], batch)]
        return np.concatenate(out).astype(np.float32)

    def embed(self, crops: np.ndarray) -> np.ndarray:
        """Features float32 [N, dim] of RGB crops uint8 [N, H, W, 3]."""
        crops = np.asarray(crops, np.uint8)
        if crops.shape[0] == 0:
            return np.zeros((0, self.dim), np.float32)
        keys = [hashlib.blake2b(c.tobytes(), digest_size=16, person=str(c.shape).encode()[:16]).digest()
                for c in crops]
        # this call's embeddings are collected before the cache evicts anything: one call may hold
        # more distinct crops than the cache keeps
        got: dict[bytes, np.ndarray] = {}
        first: dict[bytes, int] = {}
        for i, k in enumerate(keys):
            if k in got or k in first:
                continue
            hit = self._cache.get(k)
            if hit is None:
                first[k] = i
            else:
                got[k] = hit
                self._cache.move_to_end(k)  # recently used: evicted last
        if first:
            emb = self._forward(crops[list(first.values())])
            for k, e in zip(first, emb, strict=True):
                got[k] = e
                self._cache[k] = e
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        return np.stack([got[k] for k in keys])


_ADAPTERS: dict[str, ImageFeatureAdapter] = {}


def image_adapter(path: Path | str | None = None) -> ImageFeatureAdapter:
    """A cached adapter per weights file (None: the shipped weights)."""
    p = Path(path) if path is not None else builtin_weights_path()
    key = str(p.resolve())
    if key not in _ADAPTERS:
        _ADAPTERS[key] = ImageFeatureAdapter(load_encoder(p))
    return _ADAPTERS[key]
