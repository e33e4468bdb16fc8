"""Samplers η^C(ω | x, (o1..ov)): conditional Gaussians over a controller's continuous parameters.

One small MLP per controller maps the concatenated features of the controller's objects to a
mean and a (diagonal) log standard deviation of the parameters, scaled to [-1, 1] over the
controller's parameter box; it is fit by Gaussian negative log-likelihood on the demonstrated
(features, parameters) pairs (Silver et al. 2022's formulation). Sampling draws from the Gaussian
with the caller's numpy generator (the first draw of a refinement can ask for the mean) and mixes in
a few uniform draws over the box so that backtracking can recover from a poor fit.

torch is imported inside functions: importing this module stays light.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from unipred_pddl.data import ControllerSpec, Dataset, State
from unipred_pddl.logic import Object


@dataclass(frozen=True)
class SamplerConfig:
    hidden: int = 32  # width of the two hidden layers
    epochs: int = 250  # full-batch Adam steps
    lr: float = 3e-3  # Adam learning rate
    weight_decay: float = 1e-3  # Adam weight decay
    min_std: float = 0.02  # in [-1, 1] units
    uniform_mix: float = 0.15  # fraction of draws taken uniformly over the box
    marginal_mix: float = 0.25  # fraction drawn from the parameters' marginal Gaussian (ignores the state)
    seed: int = 0  # initial weights (set from the run seed; sampler i adds i)


def _object_features(state: State, o: Object | str) -> np.ndarray:
    """An object's feature vector, plus a summary of its point set when it has one (centroid and
    extent relative to its first two features, its pose: where on a tool a grasp can land)."""
    name = o if isinstance(o, str) else o.name
    v = state.vector(name)
    pts = state.points.get(name)
    if pts is None or len(pts) == 0:
        return v
    ref = v[:2] if v.shape[0] >= 2 else np.zeros(2, np.float32)
    rel = np.asarray(pts, np.float32) - ref
    return np.concatenate([v, rel.mean(0), rel.min(0), rel.max(0)])


def _features(state: State, objects: Sequence[Object | str]) -> np.ndarray:
    return np.concatenate([_object_features(state, o) for o in objects]).astype(np.float32) if objects else \
        np.zeros(0, np.float32)


class ParamSampler:
    """The learned sampler of one controller (numpy at sampling time: no torch call per draw)."""

    def __init__(self, spec: ControllerSpec, config: SamplerConfig, weights: Mapping[str, np.ndarray],
                 x_mean: np.ndarray, x_std: np.ndarray, n_train: int, std_floor: np.ndarray | None = None,
                 marginal: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.spec = spec
        self.config = config
        self.weights = {k: np.asarray(v, np.float64) for k, v in weights.items()}
        self.x_mean = np.asarray(x_mean, np.float64)
        self.x_std = np.asarray(x_std, np.float64)
        self.n_train = n_train
        d = spec.params.dim
        self.std_floor = np.full(d, config.min_std) if std_floor is None else np.asarray(std_floor, np.float64)
        # the parameters' marginal (in [-1, 1] units): a fallback where the net extrapolates badly
        self.marginal = (np.zeros(d), np.ones(d)) if marginal is None else \
            (np.asarray(marginal[0], np.float64), np.asarray(marginal[1], np.float64))
        self._low = np.asarray(spec.params.low, np.float64)
        self._high = np.asarray(spec.params.high, np.float64)

    def _forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = (x - self.x_mean) / self.x_std
        w = self.weights
        h = np.maximum(h @ w["l1.weight"].T + w["l1.bias"], 0.0)
        h = np.maximum(h @ w["l2.weight"].T + w["l2.bias"], 0.0)
        out = h @ w["out.weight"].T + w["out.bias"]
        d = self.spec.params.dim
        mean = np.tanh(out[..., :d])
        std = np.maximum(np.exp(np.clip(out[..., d:], np.log(self.config.min_std), 0.0)), self.std_floor)
        return mean, std

    def _unscale(self, u: np.ndarray) -> np.ndarray:
        return self._low + (np.clip(u, -1.0, 1.0) + 1.0) * 0.5 * (self._high - self._low)

    def mean(self, state: State, objects: Sequence[Object | str]) -> np.ndarray:
        if self.spec.params.dim == 0:
            return np.zeros(0)
        m, _ = self._forward(_features(state, objects).astype(np.float64))
        return self._unscale(m)

    def sample(self, state: State, objects: Sequence[Object | str], rng: np.random.Generator) -> np.ndarray:
        d = self.spec.params.dim
        if d == 0:
            return np.zeros(0)
        r = rng.random()
        if r < self.config.uniform_mix:
            return self._unscale(rng.uniform(-1.0, 1.0, d))
        if r < self.config.uniform_mix + self.config.marginal_mix:
            return self._unscale(self.marginal[0] + self.marginal[1] * rng.standard_normal(d))
        m, s = self._forward(_features(state, objects).astype(np.float64))
        return self._unscale(m + s * rng.standard_normal(d))

    def propose(self, state: State, objects: Sequence[Object | str], rng: np.random.Generator,
                attempt: int) -> np.ndarray:
        """The ``attempt``-th proposal of a refinement step: the conditional mean, then the
        marginal mean, then draws."""
        if self.spec.params.dim == 0:
            return np.zeros(0)
        if attempt == 0:
            return self.mean(state, objects)
        if attempt == 1:
            return self._unscale(self.marginal[0])
        return self.sample(state, objects, rng)

    def to_json(self) -> dict[str, Any]:
        return {"controller": self.spec.name, "config": asdict(self.config),
                "weights": {k: v.tolist() for k, v in self.weights.items()},
                "x_mean": self.x_mean.tolist(), "x_std": self.x_std.tolist(), "n_train": self.n_train,
                "std_floor": self.std_floor.tolist(),
                "marginal": [self.marginal[0].tolist(), self.marginal[1].tolist()]}

    @staticmethod
    def from_json(d: Mapping[str, Any], spec: ControllerSpec) -> ParamSampler:
        return ParamSampler(spec, SamplerConfig(**d["config"]), {k: np.asarray(v) for k, v in d["weights"].items()},
                            np.asarray(d["x_mean"]), np.asarray(d["x_std"]), int(d["n_train"]),
                            np.asarray(d["std_floor"]) if "std_floor" in d else None,
                            (np.asarray(d["marginal"][0]), np.asarray(d["marginal"][1])) if "marginal" in d else None)


def training_pairs(dataset: Dataset, controller: str) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = [], []
    for s, a, _ in dataset.transitions():
        if a.controller == controller:
            xs.append(_features(s, a.objects))
            ys.append(np.asarray(a.params, np.float32))
    if not xs:
        return np.zeros((0, 0), np.float32), np.zeros((0, 0), np.float32)
    return np.stack(xs), np.stack(ys)


def _train_net(x: np.ndarray, u: np.ndarray, d: int, config: SamplerConfig) -> dict[str, np.ndarray]:
    import torch

    k = x.shape[1]
    g = torch.Generator().manual_seed(config.seed)
    net = torch.nn.ModuleDict({
        "l1": torch.nn.Linear(k, config.hidden), "l2": torch.nn.Linear(config.hidden, config.hidden),
        "out": torch.nn.Linear(config.hidden, 2 * d)})
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.empty_like(p).uniform_(-1.0, 1.0, generator=g) / np.sqrt(max(p.shape[-1], 1)))
    xt = torch.as_tensor(x, dtype=torch.float32)
    ut = torch.as_tensor(u, dtype=torch.float32)
    opt = torch.optim.Adam(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    log_min = float(np.log(config.min_std))
    for _ in range(config.epochs):
        h = torch.relu(net["l1"](xt))
        h = torch.relu(net["l2"](h))
        out = net["out"](h)
        mean = torch.tanh(out[:, :d])
        log_std = torch.clamp(out[:, d:], log_min, 0.0)
        nll = (((ut - mean) / torch.exp(log_std)) ** 2 / 2 + log_std).mean()
        opt.zero_grad()
        nll.backward()
        opt.step()
    return {f"{m}.{p}": t.detach().numpy().astype(np.float64) for m in ("l1", "l2", "out")
            for p, t in net[m].named_parameters()}


def fit_sampler(spec: ControllerSpec, x: np.ndarray, y: np.ndarray, config: SamplerConfig) -> ParamSampler:
    """Fit one controller's sampler by Gaussian NLL (full batch, Adam, one torch thread).

    A fifth of the pairs (at least 5 pairs in all) is held out first: the RMS residual of the mean on
    them becomes a floor under the predicted standard deviation, so a net that memorises a handful
    of demonstrations still samples as widely as its real error. Then the net is refit on all pairs.
    """
    import torch

    torch.set_num_threads(1)
    d = spec.params.dim
    n = x.shape[0]
    x_mean = x.mean(0).astype(np.float64)
    x_std = x.std(0).astype(np.float64)
    x_std = np.where(x_std < 1e-3, 1.0, x_std)  # constant in the data: do not blow up a change
    low, high = np.asarray(spec.params.low), np.asarray(spec.params.high)
    u = np.clip(2.0 * (y - low) / np.maximum(high - low, 1e-9) - 1.0, -0.999, 0.999)
    xs = (x - x_mean) / x_std
    floor = np.full(d, config.min_std)
    if n >= 5:
        perm = np.random.default_rng(config.seed).permutation(n)
        n_val = max(1, n // 5)
        val, tr = perm[:n_val], perm[n_val:]
        w = _train_net(xs[tr], u[tr], d, config)
        probe = ParamSampler(spec, config, w, np.zeros(xs.shape[1]), np.ones(xs.shape[1]), len(tr))
        m, _ = probe._forward(xs[val].astype(np.float64))
        floor = np.maximum(floor, np.sqrt(((m - u[val]) ** 2).mean(0)))
    weights = _train_net(xs, u, d, config)
    marginal = (u.mean(0).astype(np.float64), np.maximum(u.std(0), config.min_std).astype(np.float64))
    return ParamSampler(spec, config, weights, x_mean, x_std, n, floor, marginal)


def learn_samplers(dataset: Dataset, controllers: Sequence[ControllerSpec],
                   config: SamplerConfig = SamplerConfig()) -> dict[str, ParamSampler]:
    """A sampler per demonstrated controller with continuous parameters (others need none)."""
    out: dict[str, ParamSampler] = {}
    for i, c in enumerate(controllers):
        if c.params.dim == 0:
            continue
        x, y = training_pairs(dataset, c.name)
        if len(x) == 0:
            continue
        out[c.name] = fit_sampler(c, x, y, SamplerConfig(**{**asdict(config), "seed": config.seed * 1000 + i}))
    return out
