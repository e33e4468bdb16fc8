"""Samplers η^C(ω | x, (o1..ov)): conditional Gaussians (or Gaussian mixtures) over a controller's
continuous parameters.

One small MLP per controller maps the concatenated features of the controller's objects to a
mean and a (diagonal) log standard deviation of the parameters, scaled to [-1, 1] over the
controller's parameter box; it is fit by Gaussian negative log-likelihood on the demonstrated
(features, parameters) pairs (Silver et al. 2022's formulation). Sampling draws from the Gaussian
with the caller's numpy generator (the first draw of a refinement can ask for the mean) and mixes in
a few uniform draws over the box so that backtracking can recover from a poor fit.

Where the demonstrated parameters are not one bump around a mean — any spot on a ring around a
target, either side of an object — the mean of a single Gaussian lies between the modes, where no
demonstration went (the ring's centre: the target itself). Each controller's net is therefore also
fit as a mixture of ``K`` Gaussians around one conditional centre: component ``k``'s mean is
``tanh(m(x) + c_k)`` with the net's ``m(x)`` and a learned offset ``c_k``, and each component has
its own learned weight and standard deviation, not conditioned on the state. Offsets shared by every
state cannot memorise a demonstration each, which a mixture whose every part depends on the state
does with a few hundred pairs (held-out NLL worse than the single Gaussian's). The mixture replaces
the single Gaussian only where it explains held-out demonstrations better by ``mixture_margin``
nats per pair (``SamplerConfig.components``). A mixture's "mean" proposal is the mean of the
component that is likeliest under the whole mixture.

Parameters named like features of one of the controller's arguments (``x``, ``y`` of a ``move-to``
whose target has ``x``, ``y``) may be where to go *relative to* that argument: a spot 1-3 units from
the target, in any direction, is a wide bump over the world but a tight ring around the target. Each
such argument is a candidate *frame*: the sampler is also fit to the parameters minus the
argument's features, scaled to the box those offsets span in the demonstrations
(``ParamFrame``), and the held-out NLL (in the parameters' own units, so frames compare) chooses
the frame with the number of components; anything but the plain single Gaussian over the
controller's box only when it is better by ``mixture_margin``. Samples in a frame are moved back
by the argument's features and clipped to the controller's box.

torch is imported inside functions: importing this module stays light.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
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
    # numbers of mixture components tried per controller (1: a single Gaussian); the held-out NLL
    # chooses, a larger number only when it is lower by mixture_margin nats per pair
    components: tuple[int, ...] = (1, 8)
    mixture_margin: float = 0.1
    # also fit parameters relative to an argument whose features are named like them (module docstring)
    frames: bool = True
    # held-out NLL checked every this many steps: the final fit runs as many steps as were best
    # there (at most ``epochs``), so a net does not memorise where the parameters are noise
    check_every: int = 10


@dataclass(frozen=True)
class ParamFrame:
    """Parameters relative to argument ``arg``: its feature columns ``columns`` (one per parameter)
    are subtracted; ``low`` / ``high`` is the box of the offsets the sampler is fit in."""

    arg: int
    columns: tuple[int, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]

    def reference(self, state: State, objects: Sequence[Object | str]) -> np.ndarray:
        return np.asarray(state.vector(objects[self.arg]), np.float64)[list(self.columns)]

    def as_json(self) -> dict[str, Any]:
        return {"arg": self.arg, "columns": list(self.columns), "low": list(self.low), "high": list(self.high)}

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> ParamFrame:
        return ParamFrame(int(d["arg"]), tuple(int(c) for c in d["columns"]), tuple(float(v) for v in d["low"]),
                          tuple(float(v) for v in d["high"]))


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
                 marginal: tuple[np.ndarray, np.ndarray] | None = None, components: int = 1,
                 frame: ParamFrame | None = None) -> None:
        self.spec = spec
        self.components = int(components)
        self.frame = frame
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
        self._low = np.asarray(spec.params.low if frame is None else frame.low, np.float64)
        self._high = np.asarray(spec.params.high if frame is None else frame.high, np.float64)

    def _mixture(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per component: weights ``(K,)``, means and standard deviations ``(..., K, d)`` in
        [-1, 1] units (the standard deviations at least the floor)."""
        h = (x - self.x_mean) / self.x_std
        w = self.weights
        h = np.maximum(h @ w["l1.weight"].T + w["l1.bias"], 0.0)
        h = np.maximum(h @ w["l2.weight"].T + w["l2.bias"], 0.0)
        out = h @ w["out.weight"].T + w["out.bias"]
        d, log_min = self.spec.params.dim, np.log(self.config.min_std)
        if self.components == 1:
            mean = np.tanh(out[..., None, :d])
            std = np.exp(np.clip(out[..., None, d:], log_min, 0.0))
            weight = np.ones(1)
        else:
            mean = np.tanh(out[..., None, :] + w["mix.offsets"])
            std = np.broadcast_to(np.exp(np.clip(w["mix.log_std"], log_min, 0.0)), mean.shape)
            e = np.exp(w["mix.logits"] - w["mix.logits"].max())
            weight = e / e.sum()
        return weight, mean, np.maximum(std, self.std_floor)

    def _forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The mean and standard deviation of the component whose mean is likeliest under the mixture
        (the Gaussian's, for one component)."""
        weight, mean, std = self._mixture(x)
        if self.components == 1:
            return mean[..., 0, :], std[..., 0, :]
        # the component whose mean is the likeliest point under the whole mixture (a broad component
        # that carries much weight but whose mean lies where few demonstrations went does not win)
        z = (mean[..., :, None, :] - mean[..., None, :, :]) / std[..., None, :, :]
        log_density = np.log(weight) - np.log(std).sum(-1)  # per component k', broadcast over k
        at_means = np.log(np.exp(log_density[..., None, :] - 0.5 * (z ** 2).sum(-1)).sum(-1) + 1e-300)
        top = np.argmax(at_means, -1)[..., None, None]
        return np.take_along_axis(mean, top, -2)[..., 0, :], np.take_along_axis(std, top, -2)[..., 0, :]

    def _unscale(self, u: np.ndarray) -> np.ndarray:
        return self._low + (np.clip(u, -1.0, 1.0) + 1.0) * 0.5 * (self._high - self._low)

    def _world(self, u: np.ndarray, state: State, objects: Sequence[Object | str]) -> np.ndarray:
        """Parameters of the controller from ``u`` in [-1, 1] units of the sampler's box (its frame's)."""
        v = self._unscale(u)
        if self.frame is None:
            return v
        return self.spec.params.clip(v + self.frame.reference(state, objects))

    def mean(self, state: State, objects: Sequence[Object | str]) -> np.ndarray:
        if self.spec.params.dim == 0:
            return np.zeros(0)
        m, _ = self._forward(_features(state, objects).astype(np.float64))
        return self._world(m, state, objects)

    def sample(self, state: State, objects: Sequence[Object | str], rng: np.random.Generator) -> np.ndarray:
        d = self.spec.params.dim
        if d == 0:
            return np.zeros(0)
        r = rng.random()
        if r < self.config.uniform_mix:
            return self.spec.params.sample(rng)
        if r < self.config.uniform_mix + self.config.marginal_mix:
            return self._world(self.marginal[0] + self.marginal[1] * rng.standard_normal(d), state, objects)
        weight, mean, std = self._mixture(_features(state, objects).astype(np.float64))
        c = int(rng.choice(self.components, p=weight)) if self.components > 1 else 0
        return self._world(mean[c] + std[c] * rng.standard_normal(d), state, objects)

    def propose(self, state: State, objects: Sequence[Object | str], rng: np.random.Generator,
                attempt: int) -> np.ndarray:
        """The ``attempt``-th proposal of a refinement step: the conditional mean (a mixture's: see
        ``_forward``), then the marginal mean, then draws."""
        if self.spec.params.dim == 0:
            return np.zeros(0)
        if attempt == 0:
            return self.mean(state, objects)
        if attempt == 1:
            return self._world(self.marginal[0], state, objects)
        return self.sample(state, objects, rng)

    def to_json(self) -> dict[str, Any]:
        return {"controller": self.spec.name, "config": asdict(self.config),
                "weights": {k: v.tolist() for k, v in self.weights.items()},
                "x_mean": self.x_mean.tolist(), "x_std": self.x_std.tolist(), "n_train": self.n_train,
                "std_floor": self.std_floor.tolist(),
                "marginal": [self.marginal[0].tolist(), self.marginal[1].tolist()], "components": self.components,
                **({"frame": self.frame.as_json()} if self.frame is not None else {})}

    @staticmethod
    def from_json(d: Mapping[str, Any], spec: ControllerSpec) -> ParamSampler:
        config = {**d["config"]}
        if "components" in config:
            config["components"] = tuple(config["components"])
        return ParamSampler(spec, SamplerConfig(**config), {k: np.asarray(v) for k, v in d["weights"].items()},
                            np.asarray(d["x_mean"]), np.asarray(d["x_std"]), int(d["n_train"]),
                            np.asarray(d["std_floor"]) if "std_floor" in d else None,
                            (np.asarray(d["marginal"][0]), np.asarray(d["marginal"][1])) if "marginal" in d else None,
                            int(d.get("components", 1)),
                            ParamFrame.from_json(d["frame"]) if "frame" in d else None)


def training_pairs(dataset: Dataset, controller: str) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = [], []
    for s, a, _ in dataset.transitions():
        if a.controller == controller:
            xs.append(_features(s, a.objects))
            ys.append(np.asarray(a.params, np.float32))
    if not xs:
        return np.zeros((0, 0), np.float32), np.zeros((0, 0), np.float32)
    return np.stack(xs), np.stack(ys)


def _nll(out: Any, mix: Mapping[str, Any] | None, u: Any, d: int, log_min: float) -> Any:
    """Per pair, the negative log-likelihood (up to a constant) of ``u`` under the net's output
    ``out``: a diagonal Gaussian (``mix`` None) or the mixture of the module docstring."""
    import torch

    if mix is None:
        mean = torch.tanh(out[:, :d])
        log_std = torch.clamp(out[:, d:], log_min, 0.0)
        return (((u - mean) / torch.exp(log_std)) ** 2 / 2 + log_std).sum(-1)
    mean = torch.tanh(out[:, None, :] + mix["mix.offsets"][None])
    log_std = torch.clamp(mix["mix.log_std"], log_min, 0.0)
    per = (((u[:, None, :] - mean) / torch.exp(log_std)) ** 2 / 2 + log_std).sum(-1)
    return -torch.logsumexp(torch.log_softmax(mix["mix.logits"], -1) - per, -1)


def _train_net(x: np.ndarray, u: np.ndarray, d: int, config: SamplerConfig, k: int = 1,
               epochs: int | None = None, held_out: tuple[np.ndarray, np.ndarray] | None = None
               ) -> tuple[dict[str, np.ndarray], int, float]:
    """Fit a net for ``epochs`` (default ``config.epochs``) full-batch steps. With ``held_out``
    pairs, returns the weights after the number of steps (a multiple of ``config.check_every``) at
    which their mean NLL was lowest, that number and that NLL; else the last weights, the steps and
    NaN."""
    import torch

    g = torch.Generator().manual_seed(config.seed)
    net = torch.nn.ModuleDict({
        "l1": torch.nn.Linear(x.shape[1], config.hidden), "l2": torch.nn.Linear(config.hidden, config.hidden),
        "out": torch.nn.Linear(config.hidden, 2 * d if k == 1 else d)})
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.empty_like(p).uniform_(-1.0, 1.0, generator=g) / np.sqrt(max(p.shape[-1], 1)))
    xt = torch.as_tensor(x, dtype=torch.float32)
    ut = torch.as_tensor(u, dtype=torch.float32)
    mix: dict[str, Any] | None = None
    params = list(net.parameters())
    if k > 1:  # the offsets start at k demonstrated parameters, so the components do not start alike
        pick = torch.randperm(u.shape[0], generator=g)[:k] if u.shape[0] >= k else \
            torch.randint(u.shape[0], (k,), generator=g)
        pre = torch.atanh(ut.clamp(-0.95, 0.95))
        mix = {"mix.offsets": torch.nn.Parameter(pre[pick] - pre.mean(0)),
               "mix.log_std": torch.nn.Parameter(torch.full((k, d), float(np.log(0.3)))),
               "mix.logits": torch.nn.Parameter(torch.zeros(k))}
        params += list(mix.values())
    opt = torch.optim.Adam(params, lr=config.lr, weight_decay=config.weight_decay)
    log_min = float(np.log(config.min_std))

    def weights() -> dict[str, np.ndarray]:
        out = {f"{m}.{p}": t.detach().numpy().astype(np.float64).copy() for m in ("l1", "l2", "out")
               for p, t in net[m].named_parameters()}
        return {**out, **{key: t.detach().numpy().astype(np.float64).copy() for key, t in (mix or {}).items()}}

    def nll_of(x_in: Any, u_in: Any) -> Any:
        h = torch.relu(net["l2"](torch.relu(net["l1"](x_in))))
        return _nll(net["out"](h), mix, u_in, d, log_min)

    xv, uv = ((torch.as_tensor(held_out[0], dtype=torch.float32), torch.as_tensor(held_out[1], dtype=torch.float32))
              if held_out is not None else (None, None))
    steps = config.epochs if epochs is None else epochs
    best: tuple[dict[str, np.ndarray], int, float] | None = None
    for step in range(1, steps + 1):
        nll = nll_of(xt, ut).mean() / d
        opt.zero_grad()
        nll.backward()
        opt.step()
        if xv is not None and (step % max(1, config.check_every) == 0 or step == steps):
            with torch.no_grad():
                v = float(nll_of(xv, uv).mean())
            if best is None or v < best[2]:
                best = (weights(), step, v)  # copied only when it is the best so far
    return best if best is not None else (weights(), steps, float("nan"))


def fit_sampler(spec: ControllerSpec, x: np.ndarray, y: np.ndarray, config: SamplerConfig,
                references: Mapping[tuple[int, tuple[int, ...]], np.ndarray] | None = None) -> ParamSampler:
    """Fit one controller's sampler by Gaussian (mixture) NLL (full batch, Adam, one torch thread).

    ``references`` maps a candidate frame (argument position, its feature columns named like the
    parameters) to those features per pair. A fifth of the pairs (at least 5 pairs in all) is held
    out first. Every frame (the controller's own box, and each reference) and every number of
    components in ``config.components`` is fit on the rest; the held-out NLL in the parameters'
    units chooses (anything but the single Gaussian over the controller's box only when it lowers it
    by ``mixture_margin`` nats per pair). The RMS residual of the chosen net's mean (a mixture's: of
    the component mean nearest to each held-out pair) becomes a floor under the predicted standard
    deviation, so a net that memorises a handful of demonstrations still samples as widely as its
    real error. Then the chosen net is refit on all pairs.
    """
    import torch

    torch.set_num_threads(1)
    d = spec.params.dim
    n = x.shape[0]
    x_mean = x.mean(0).astype(np.float64)
    x_std = x.std(0).astype(np.float64)
    x_std = np.where(x_std < 1e-3, 1.0, x_std)  # constant in the data: do not blow up a change
    xs = (x - x_mean) / x_std
    # candidate frames: (frame, the parameters in it, its box)
    frames: list[tuple[ParamFrame | None, np.ndarray, np.ndarray, np.ndarray]] = [
        (None, y, np.asarray(spec.params.low, np.float64), np.asarray(spec.params.high, np.float64))]
    if config.frames:
        for (arg, cols), ref in sorted((references or {}).items()):
            off = (y - ref).astype(np.float64)
            lo, hi = off.min(0), off.max(0)
            pad = np.maximum(0.1 * (hi - lo), 1e-3)
            frames.append((ParamFrame(arg, cols, tuple(lo - pad), tuple(hi + pad)), off, lo - pad, hi + pad))

    def scaled(v: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        return np.clip(2.0 * (v - low) / np.maximum(high - low, 1e-9) - 1.0, -0.999, 0.999)

    ks = sorted({max(1, int(c)) for c in config.components}) or [1]
    choice = (0, ks[0])
    steps = config.epochs
    floor = np.full(d, config.min_std)
    if n >= 5:
        perm = np.random.default_rng(config.seed).permutation(n)
        n_val = max(1, n // 5)
        val, tr = perm[:n_val], perm[n_val:]
        fits: dict[tuple[int, int], dict[str, np.ndarray]] = {}
        nll: dict[tuple[int, int], float] = {}
        best_steps: dict[tuple[int, int], int] = {}
        for f, (_, v, low, high) in enumerate(frames):
            u = scaled(v, low, high)
            jacobian = float(np.log(np.maximum(high - low, 1e-9) / 2.0).sum())  # NLL in the parameters' units
            for c in ks:
                if c > len(tr):
                    continue
                w, steps_at_best, loss = _train_net(xs[tr], u[tr], d, config, c, held_out=(xs[val], u[val]))
                fits[f, c], best_steps[f, c], nll[f, c] = w, steps_at_best, loss + jacobian
        best = min(nll, key=lambda key: nll[key])
        if best != choice and nll[best] < nll[choice] - config.mixture_margin:
            choice = best
        frame, v, low, high = frames[choice[0]]
        u_val = scaled(v, low, high)[val]
        probe = ParamSampler(spec, config, fits[choice], np.zeros(xs.shape[1]), np.ones(xs.shape[1]), len(tr),
                             components=choice[1], frame=frame)
        _, means, _ = probe._mixture(xs[val].astype(np.float64))
        nearest = np.argmin(((means - u_val[:, None, :]) ** 2).sum(-1), -1)
        m = means[np.arange(len(val)), nearest]
        floor = np.maximum(floor, np.sqrt(((m - u_val) ** 2).mean(0)))
        steps = best_steps[choice]
    frame, v, low, high = frames[choice[0]]
    u = scaled(v, low, high)
    weights = _train_net(xs, u, d, config, choice[1], epochs=steps)[0]
    marginal = (u.mean(0).astype(np.float64), np.maximum(u.std(0), config.min_std).astype(np.float64))
    return ParamSampler(spec, config, weights, x_mean, x_std, n, floor, marginal, choice[1], frame)


def reference_features(dataset: Dataset, spec: ControllerSpec) -> dict[tuple[int, tuple[int, ...]], np.ndarray]:
    """Per argument whose type has a feature named like every parameter: (argument, feature
    columns) → those features at each demonstrated use of the controller (in ``training_pairs``
    order)."""
    names = {t.name: tuple(t.feature_names) for t in dataset.types}
    cands: dict[tuple[int, tuple[int, ...]], list[np.ndarray]] = {}
    for j, t in enumerate(spec.arg_types):
        have = names.get(t, ())
        if spec.params.dim and all(p in have for p in spec.params.names):
            cands[j, tuple(have.index(p) for p in spec.params.names)] = []
    if not cands:
        return {}
    for s, a, _ in dataset.transitions():
        if a.controller == spec.name:
            for (j, cols), rows in cands.items():
                rows.append(np.asarray(s.vector(a.objects[j]), np.float32)[list(cols)])
    return {key: np.stack(rows) for key, rows in cands.items() if rows}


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
        out[c.name] = fit_sampler(c, x, y, replace(config, seed=config.seed * 1000 + i),
                                  reference_features(dataset, c) if config.frames else None)
    return out
