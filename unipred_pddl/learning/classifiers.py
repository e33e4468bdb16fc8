"""Neural predicate classifiers trained with the effect loss, many hypotheses at once.

Hypotheses that share a signature (parameter types) see the same inputs — the same atom rows of the
same transitions — and differ only in their ground effect vectors and the transitions they speak
about. ``train_hypotheses`` therefore trains them as one stacked model: the per-hypothesis networks'
parameters are stacked (``torch.func.stack_module_state``) and evaluated with ``torch.func.vmap`` on
each minibatch; the summed loss has per-hypothesis gradients, and Adam is element-wise, so this is
numerically the same as training each network alone (``train_sequential``, the reference, checks it).
When no argument's extractor has weights (standardised named features, frozen image features:
``PredicateNet.fixed_inputs``), the head's inputs of every atom row are computed once per
signature and input layout (``Trainer.fixed_head_inputs``) and the stacked heads run as batched
matrix products on them; only point set and crop encoders, which train with the head, go through
``vmap``. The loss backpropagates through its closed-form slopes and Adam runs fused: on small
CPUs the per-operation overhead, not arithmetic, bounds a minibatch of 32 transitions.

Determinism: a hypothesis's initial weights depend only on (seed, hypothesis key) and the minibatch
order only on (seed, signature), so a hypothesis trains to the same weights whether it is trained
alone, in any group, or in a resumed run. ``torch.set_num_threads(config.threads)`` (default 1) is
set before training: on small shared machines more threads collapse under contention.

Relational inputs (generic, read off feature names; see docs/dataset.md, "Feature names the learner reads"): for
every pair of arguments the differences of their same-named features (``pair_differences``), and
for every ordered pair (i, j) where argument i has an orientation (features ``cos_theta`` and
``sin_theta``, else ``theta``) and both have positions ``x``, ``y``, j's position in i's frame:
forward, lateral, distance, bearing and |bearing| (``pose_features``). "j lies within ±ε of i's
heading" is a threshold on one input, where from (dx, dy, cos θ, sin θ) a ReLU MLP would have to form
products — which it learns poorly from a few hundred transitions.
"""

from __future__ import annotations

import contextlib
import copy
import gc
import hashlib
import itertools
import json
import math
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from torch import nn
from torch.func import functional_call, stack_module_state, vmap

from unipred_pddl.data import State
from unipred_pddl.logic import GroundAtom, Object, Predicate, PredicateKind, Variable

from .effects import EffectHypothesis
from .encoders import (
    FROZEN,
    EncoderConfig,
    FeatureExtractor,
    _Standardise,
    build_extractor,
    empty_extractor,
    feature_stats,
    raw_inputs,
    to_tensors,
)
from .grounding_index import DatasetIndex, SignatureGroundings, _resample_points
from .loss import LossConfig, per_transition_loss, transition_weights
from .naming import parameter_names


@dataclass(frozen=True)
class TrainConfig:
    """Classifier training; the defaults follow the paper (100 epochs) where it says."""

    epochs: int = 100  # passes over the training transitions
    batch_transitions: int = 32  # transitions per minibatch
    lr: float = 3e-3  # Adam learning rate
    weight_decay: float = 0.0  # Adam weight decay
    # group lasso on the head's inputs: this weight (per training transition) times the sum over
    # input columns of the L2 norm of the first layer's weights on that column. An input the labels
    # do not need is driven to zero, so the classifier does not read it where the demonstrations
    # never varied it together with the inputs that matter. Only for a classifier whose inputs are
    # all named features and the pair and pose inputs built from them: an embedding dimension of a
    # point set or image is no single quantity of the world (0: off)
    input_sparsity: float = 0.0
    hidden: tuple[int, ...] = (64, 64)  # hidden layer widths of the MLP head
    val_fraction: float = 0.2  # share of trajectories held out for the validation loss
    seed: int = 0  # initial weights, minibatch order and the split (set from the run seed)
    # another draw of initial weights and minibatch order on the same split (0: the seed's own)
    restart: int = 0
    encoders: Mapping[str, EncoderConfig] = field(default_factory=dict)  # per type; default "vector"
    max_group: int = 64  # at most this many hypotheses in one stacked model
    threads: int = 1  # torch threads while training (pin per process on shared machines)
    loss: LossConfig = field(default_factory=LossConfig)  # the effect loss (JS reduction)
    eval_batch_transitions: int = 2048  # transitions per batch when computing losses
    pair_differences: bool = True  # feed same-named feature differences of argument pairs to the head
    pair_fine_scale: float = 10.0  # also tanh(scale * difference / std) (0: off)
    # also exp(-(difference / (width * std))^2) per width: "near" inputs that read every far-apart
    # pair alike, so a relation seen only between near and very far objects does not hold halfway
    pair_locality: tuple[float, ...] = (0.3, 0.1)
    pose_features: bool = True  # feed the other argument's position in an oriented argument's frame
    # a predicate over two or more positioned arguments reads positions only relative to each other
    # (pair differences, pose inputs), not where the scene stands: its truth moves with the objects
    relative_positions: bool = True
    # a predicate with a single positioned argument reads that argument's absolute x, y (False: no
    # position at all; the invention loop tries that first, see InventionConfig.positions_when_needed)
    lone_position: bool = True

    def encoder(self, type_name: str) -> EncoderConfig:
        return self.encoders.get(type_name, EncoderConfig())



def _seed_of(*parts: Any) -> int:
    return int.from_bytes(hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).digest()[:4], "little")


def _restart_salt(config: TrainConfig) -> tuple[int, ...]:
    """What a restart adds to the seeds of the initial weights and the minibatch order (nothing for
    restart 0, so the default draws stay those of the seed)."""
    return (config.restart,) if config.restart else ()


# -- the network --------------------------------------------------------------------------------------

Pair = tuple[int, int, tuple[int, ...], tuple[int, ...]]
"""Argument positions (i, j) and the positions of their shared feature names in each one's features."""

Pose = tuple[int, int, tuple[int, int], tuple[int, ...], tuple[int, int]]
"""Argument i (oriented), argument j, then feature columns: i's (x, y), i's orientation —
(cos_theta, sin_theta) or (theta,) — and j's (x, y)."""

POSE_DIMS = 5  # forward, lateral, distance, bearing, |bearing|
POSE_FINE = (0, 1, 3, 4)  # the ones with a sharp "zero" (ahead / on the heading line); distance has none


def orientation_columns(names: Sequence[str]) -> tuple[int, ...] | None:
    """The feature columns that orient an object of a type with these feature names (the convention
    of docs/dataset.md): (cos_theta, sin_theta) if both are named, else (theta,), else None."""
    if "cos_theta" in names and "sin_theta" in names:
        return (list(names).index("cos_theta"), list(names).index("sin_theta"))
    if "theta" in names:
        return (list(names).index("theta"),)
    return None


def position_columns(names: Sequence[str]) -> tuple[int, int] | None:
    return (list(names).index("x"), list(names).index("y")) if "x" in names and "y" in names else None


def pose_inputs(fi: torch.Tensor, fj: torch.Tensor, pose: Pose) -> torch.Tensor:
    """[M, 5]: j's position relative to i in i's frame — forward, lateral (left positive), distance —
    the bearing atan2(lateral, forward) in (-π, π] and its size |bearing|, from raw feature rows of
    i and j. |bearing| (and its fine copy) makes "within ±ε of the heading" one threshold instead of
    two (Satellites' exclusive sees, 100/200/500 demonstrations, 3-4 seeds each: 7 of 10 runs below the
    0.005 acceptance threshold with it, 5 of 10 without)."""
    _, _, (xi, yi), ori, (xj, yj) = pose
    if len(ori) == 2:
        c, s = fi[:, ori[0]], fi[:, ori[1]]
    else:
        c, s = torch.cos(fi[:, ori[0]]), torch.sin(fi[:, ori[0]])
    dx, dy = fj[:, xj] - fi[:, xi], fj[:, yj] - fi[:, yi]
    fwd, lat = dx * c + dy * s, dy * c - dx * s
    b = torch.atan2(lat, fwd)
    return torch.stack([fwd, lat, torch.sqrt(dx * dx + dy * dy + 1e-12), b, b.abs()], dim=-1)


class PredicateNet(nn.Module):
    """Embeds each argument with its type's extractor, concatenates, MLP head → one logit.

    With ``pairs``, the head also reads, for every pair of arguments, the differences of their
    same-named raw features (standardised) — a generic relational input (e.g. relative positions)
    that an MLP on concatenated standardised features finds hard to form from few data. With
    ``poses``, it reads ``pose_inputs`` of each (standardised). With ``fine_scale`` > 0 both also
    come as a fine copy tanh(scale · value / std) (not the distance: it has no sharp zero). With
    ``pair_locality``, every pair difference also comes as exp(-(value / (w · std))²) per width
    ``w``: near inputs, equal for every far-apart pair.
    """

    def __init__(self, arg_types: Sequence[str], extractors: Mapping[str, FeatureExtractor],
                 hidden: Sequence[int], pairs: Sequence[Pair] = (),
                 pair_mean: np.ndarray | None = None, pair_std: np.ndarray | None = None,
                 fine_scale: float = 0.0, poses: Sequence[Pose] = (),
                 pose_mean: np.ndarray | None = None, pose_std: np.ndarray | None = None,
                 absolute_hidden: Mapping[str, Sequence[int]] | None = None,
                 pair_locality: Sequence[float] = ()) -> None:
        super().__init__()
        if not arg_types:
            raise ValueError("nullary predicates are not supported by PredicateNet")
        self.arg_types = tuple(arg_types)
        self.type_names = tuple(sorted(set(arg_types)))
        # per type, the feature columns (absolute positions) its extractor does not see; the pair
        # and pose inputs still read them, as differences
        self.absolute_hidden = {t: tuple(int(c) for c in cols) for t, cols in (absolute_hidden or {}).items()
                                if cols and t in self.type_names}
        self._hidden_cols = {t: list(cols) for t, cols in self.absolute_hidden.items()}
        self.slot = {t: f"t{i}" for i, t in enumerate(self.type_names)}
        self.extractors = nn.ModuleDict({self.slot[t]: extractors[t] for t in self.type_names})
        self.pairs = tuple((int(i), int(j), tuple(a), tuple(b)) for i, j, a, b in pairs)
        n_pair = sum(len(a) for _, _, a, _ in self.pairs)
        if self.pairs:
            mean = np.zeros(n_pair, np.float32) if pair_mean is None else pair_mean
            std = np.ones(n_pair, np.float32) if pair_std is None else pair_std
            self.pair_norm: _Standardise | None = _Standardise(mean, std)
            self._pair_idx = [(i, j, torch.as_tensor(a), torch.as_tensor(b)) for i, j, a, b in self.pairs]
        else:
            self.pair_norm = None
        self.fine = float(fine_scale)
        self.locality = tuple(float(w) for w in pair_locality) if self.pairs else ()
        n_in = n_pair * (1 + int(self.fine > 0) + len(self.locality)) if self.pairs else 0
        self.poses: tuple[Pose, ...] = tuple((int(i), int(j), (int(a[0]), int(a[1])), tuple(int(x) for x in o),
                                              (int(b[0]), int(b[1]))) for i, j, a, o, b in poses)
        if self.poses:
            n_pose = POSE_DIMS * len(self.poses)
            mean = np.zeros(n_pose, np.float32) if pose_mean is None else pose_mean
            std = np.ones(n_pose, np.float32) if pose_std is None else pose_std
            self.pose_norm: _Standardise | None = _Standardise(mean, std)
            fine_cols = [POSE_DIMS * k + d for k in range(len(self.poses)) for d in POSE_FINE]
            self._pose_fine_cols = torch.as_tensor(fine_cols, dtype=torch.int64)
            n_in += n_pose + (len(fine_cols) if self.fine > 0 else 0)
        else:
            self.pose_norm = None
        dims = [sum(extractors[t].out_dim for t in arg_types) + n_in, *hidden]
        layers: list[nn.Module] = []
        for a, b in itertools.pairwise(dims):
            layers += [nn.Linear(a, b), nn.ReLU()]
        layers.append(nn.Linear(dims[-1], 1))
        self.head = nn.Sequential(*layers)

    @property
    def named_inputs_only(self) -> bool:
        """Whether every input of the head is a named feature or a pair or pose input built from
        named features (no embedding dimension of a point set or image)."""
        return all(cast(FeatureExtractor, e).named_only for e in self.extractors.values())

    def _without_absolute(self, t: str, inputs: Mapping[str, torch.Tensor]) -> Mapping[str, torch.Tensor]:
        """The extractor's inputs of type ``t``: its hidden columns set to their standardisation mean,
        so they reach the head as a constant 0."""
        cols = self._hidden_cols.get(t)
        if cols is None:
            return inputs
        f = inputs["features"]
        mask = torch.zeros(f.shape[-1], dtype=torch.bool)
        mask[cols] = True
        extractor = self.extractors[self.slot[t]]
        norm = getattr(extractor, "norm", None)
        norm = norm if isinstance(norm, _Standardise) else getattr(extractor, "fnorm", None)
        fill = norm.mean if isinstance(norm, _Standardise) else torch.zeros(f.shape[-1])
        return {**inputs, "features": torch.where(mask, fill, f)}  # out of place: vmap stacks the buffers

    def pair_features(self, inputs: Mapping[str, Mapping[str, torch.Tensor]],
                      index: Sequence[torch.Tensor]) -> torch.Tensor:
        """Raw same-name feature differences [M, n_pair] (before standardisation)."""
        parts = []
        for i, j, a, b in self._pair_idx:
            fi = inputs[self.arg_types[i]]["features"][index[i]]
            fj = inputs[self.arg_types[j]]["features"][index[j]]
            parts.append(fi[:, a] - fj[:, b])
        return torch.cat(parts, dim=-1)

    def pose_features(self, inputs: Mapping[str, Mapping[str, torch.Tensor]],
                      index: Sequence[torch.Tensor]) -> torch.Tensor:
        """Raw ``pose_inputs`` of every pose [M, 4 * n_pose] (before standardisation)."""
        return torch.cat([pose_inputs(inputs[self.arg_types[p[0]]]["features"][index[p[0]]],
                                      inputs[self.arg_types[p[1]]]["features"][index[p[1]]], p)
                          for p in self.poses], dim=-1)

    @property
    def fixed_inputs(self) -> bool:
        """Whether the head's inputs are a fixed function of the observations: no extractor has
        parameters (standardised named features, frozen image features), so every atom row's inputs
        can be computed once and only the head trains."""
        return not any(True for _ in self.extractors.parameters())

    def head_linears(self) -> list[nn.Linear]:
        return [m for m in self.head if isinstance(m, nn.Linear)]

    def forward(self, inputs: Mapping[str, Mapping[str, torch.Tensor]],
                index: Sequence[torch.Tensor]) -> torch.Tensor:
        return self.head(self.head_inputs(inputs, index)).squeeze(-1)

    def head_inputs(self, inputs: Mapping[str, Mapping[str, torch.Tensor]],
                    index: Sequence[torch.Tensor]) -> torch.Tensor:
        """[M, head input width]: the argument embeddings, then the pair and pose inputs, of the M
        groundings whose per-argument rows into ``inputs`` are ``index``."""
        emb = {t: self.extractors[self.slot[t]](self._without_absolute(t, inputs[t])) for t in self.type_names}
        cols = [emb[t][i] for t, i in zip(self.arg_types, index, strict=True)]
        if self.pair_norm is not None:
            d = self.pair_features(inputs, index)
            cols.append(self.pair_norm(d))
            if self.fine > 0:
                # a fine-resolution copy around zero difference: "same place" relations are sharp
                cols.append(torch.tanh(d * (self.fine / self.pair_norm.std)))
            for w in self.locality:
                cols.append(torch.exp(-torch.square(d / (w * self.pair_norm.std))))
        if self.pose_norm is not None:
            q = self.pose_features(inputs, index)
            cols.append(self.pose_norm(q))
            if self.fine > 0:
                fc = self._pose_fine_cols
                cols.append(torch.tanh(q[:, fc] * (self.fine / self.pose_norm.std[fc])))
        return torch.cat(cols, dim=-1)


# -- prepared data per signature ----------------------------------------------------------------------

@dataclass
class _Prepared:
    types: tuple[str, ...]
    groundings: SignatureGroundings
    inputs: dict[str, dict[str, torch.Tensor]]  # per concrete type, whole table
    raw: dict[str, dict[str, np.ndarray]]
    num_points: dict[str, int]
    feature_dims: dict[str, int]
    pairs: tuple[Pair, ...] = ()
    pair_mean: np.ndarray | None = None
    pair_std: np.ndarray | None = None
    poses: tuple[Pose, ...] = ()
    pose_mean: np.ndarray | None = None
    pose_std: np.ndarray | None = None
    # the head inputs of every atom row before and after its transition, per input layout (see
    # ``Trainer.fixed_head_inputs``)
    head_inputs: dict[tuple[Any, ...], tuple[torch.Tensor, torch.Tensor]] = field(default_factory=dict)


class Trainer:
    """Holds a dataset index and the per-signature input tensors (built once, reused)."""

    def __init__(self, index: DatasetIndex, config: TrainConfig = TrainConfig()) -> None:
        self.index = index
        self.config = config
        self._prepared: dict[tuple[str, ...], _Prepared] = {}
        self._raw: dict[str, dict[str, np.ndarray]] = {}
        self.train_ids, self.val_ids = index.split(config.val_fraction, config.seed)
        self.trainings = 0

    def _type_raw(self, t: str) -> dict[str, np.ndarray]:
        if t not in self._raw:
            tab = self.index.tables[t]
            self._raw[t] = raw_inputs(self.config.encoder(t), tab.features, tab.points, tab.crops, t)
        return self._raw[t]

    def prepared(self, types: Sequence[str]) -> _Prepared:
        key = tuple(types)
        if key not in self._prepared:
            g = self.index.groundings(key)
            raw = {t: self._type_raw(t) for t in set(g.arg_types)}
            inputs = {t: to_tensors(r) for t, r in raw.items()}
            nump = {t: int(r["points"].shape[1]) for t, r in raw.items() if "points" in r}
            fdims = {t: int(r["features"].shape[1]) for t, r in raw.items()}
            prep = _Prepared(key, g, inputs, raw, nump, fdims)
            if self.config.pair_differences:
                self._fit_pairs(prep)
            if self.config.pose_features:
                self._fit_poses(prep)
            self._prepared[key] = prep
        return self._prepared[key]

    def _named(self, g: SignatureGroundings, pairs: Iterable[tuple[int, int]]
               ) -> Iterator[tuple[int, int, tuple[str, ...], tuple[str, ...]]]:
        """Argument pairs with their types' feature names, skipping arguments whose "features" do not
        start with the named ones (``dino``: embeddings first; ``builtin`` without features)."""
        for i, j in pairs:
            ti, tj = g.arg_types[i], g.arg_types[j]
            if not (self._named_first(ti) and self._named_first(tj)):
                continue
            yield i, j, tuple(self.index.tables[ti].feature_names), tuple(self.index.tables[tj].feature_names)

    def _named_first(self, t: str) -> bool:
        enc = self.config.encoder(t)
        return enc.kind != "dino" and (enc.kind != "builtin" or enc.with_features)

    def _fit_pairs(self, prep: _Prepared) -> None:
        g = prep.groundings
        pairs: list[Pair] = []
        for i, j, ni, nj in self._named(g, itertools.combinations(range(len(g.arg_types)), 2)):
            common = [n for n in ni if n in nj]
            if common:
                pairs.append((i, j, tuple(ni.index(n) for n in common), tuple(nj.index(n) for n in common)))
        if not pairs:
            return
        rows = np.arange(g.rows) if g.rows <= 50_000 else np.linspace(0, g.rows - 1, 50_000).astype(np.int64)
        diffs = np.concatenate([prep.raw[g.arg_types[i]]["features"][g.before[rows, i]][:, list(a)]
                                - prep.raw[g.arg_types[j]]["features"][g.before[rows, j]][:, list(b)]
                                for i, j, a, b in pairs], axis=1)
        prep.pairs = tuple(pairs)
        prep.pair_mean, prep.pair_std = feature_stats(diffs)

    def _fit_poses(self, prep: _Prepared) -> None:
        g = prep.groundings
        poses: list[Pose] = []
        for i, j, ni, nj in self._named(g, itertools.permutations(range(len(g.arg_types)), 2)):
            pi, oi, pj = position_columns(ni), orientation_columns(ni), position_columns(nj)
            if pi is not None and oi is not None and pj is not None:
                poses.append((i, j, pi, oi, pj))
        if not poses:
            return
        rows = np.arange(g.rows) if g.rows <= 50_000 else np.linspace(0, g.rows - 1, 50_000).astype(np.int64)
        feats = [torch.as_tensor(prep.raw[t]["features"][g.before[rows, k]]) for k, t in enumerate(g.arg_types)]
        q = torch.cat([pose_inputs(feats[p[0]], feats[p[1]], p) for p in poses], dim=-1).numpy()
        prep.poses = tuple(poses)
        prep.pose_mean, prep.pose_std = feature_stats(q)

    def variant(self, **changes: Any) -> Trainer:
        """A trainer with other training options (``TrainConfig`` fields) on the same data: it shares
        the prepared inputs and the train / validation split, so neither the seed, the split nor the
        encoders may change."""
        if {"seed", "val_fraction", "encoders", "pair_differences", "pose_features"} & set(changes):
            raise ValueError(f"a trainer variant shares data and split; it cannot change {sorted(changes)}")
        other = copy.copy(self)
        other.config = replace(self.config, **changes)
        return other

    def absolute_columns(self, arg_types: Sequence[str]) -> dict[str, tuple[int, ...]]:
        """Per argument type, the absolute position columns (``x`` and/or ``y``) a classifier over
        ``arg_types`` does not read directly: those of every type, when ``relative_positions`` is on,
        at least two arguments are positioned and the pair or pose inputs carry their relations; with
        ``lone_position`` off, also those of a single positioned argument. Arguments embedded from
        ``dino`` features keep theirs (no named features)."""
        if not self.config.relative_positions or not (self.config.pair_differences or self.config.pose_features):
            return {}
        cols = {t: tuple(i for i, n in enumerate(self.index.tables[t].feature_names) if n in ("x", "y"))
                for t in set(arg_types) if self.config.encoder(t).kind != "dino"}
        positioned = sum(bool(cols.get(t)) for t in arg_types)
        if positioned == 0 or (positioned == 1 and self.config.lone_position):
            return {}
        return {t: c for t, c in sorted(cols.items()) if c}

    def new_net(self, prep: _Prepared, h: EffectHypothesis) -> PredicateNet:
        torch.manual_seed(_seed_of(self.config.seed, h.key, *_restart_salt(self.config)))
        ex = {t: build_extractor(self.config.encoder(t), prep.raw[t], len(self.index.tables[t].feature_names))
              for t in set(prep.groundings.arg_types)}
        return PredicateNet(prep.groundings.arg_types, ex, self.config.hidden, prep.pairs, prep.pair_mean,
                            prep.pair_std, self.config.pair_fine_scale, prep.poses, prep.pose_mean, prep.pose_std,
                            self.absolute_columns(prep.groundings.arg_types), self.config.pair_locality)

    def fixed_head_inputs(self, prep: _Prepared, net: PredicateNet, chunk: int = 65_536
                          ) -> tuple[torch.Tensor, torch.Tensor]:
        """The head inputs [rows, width] of every atom row of ``prep`` before and after its
        transition, for a net with ``fixed_inputs``; computed once per input layout (which
        absolute columns are hidden, the fine scale, the near widths) and shared by every training
        on these data. Every net of a signature gets the same standardisations from ``prep``, so one
        net's inputs are all of theirs."""
        key = (net.fine, net.locality, tuple(sorted(net.absolute_hidden.items())))
        if key not in prep.head_inputs:
            g = prep.groundings
            parts: tuple[list[torch.Tensor], list[torch.Tensor]] = ([], [])
            with torch.no_grad():
                for s in range(0, g.rows, chunk):
                    for side, rows in zip(parts, (g.before[s:s + chunk], g.after[s:s + chunk]), strict=True):
                        index = [torch.as_tensor(rows[:, j]) for j in range(rows.shape[1])]
                        side.append(net.head_inputs(prep.inputs, index))
            empty = torch.zeros((0, net.head_linears()[0].in_features))
            prep.head_inputs[key] = (torch.cat(parts[0]) if parts[0] else empty,
                                     torch.cat(parts[1]) if parts[1] else empty)
        return prep.head_inputs[key]

    # -- minibatches ----------------------------------------------------------------------------
    @staticmethod
    def batch_rows(prep: _Prepared, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The atom rows of transitions ``trans`` and each row's position in ``trans``."""
        g = prep.groundings
        starts, ends = g.ptr[trans], g.ptr[trans + 1]
        counts = ends - starts
        total = int(counts.sum())
        seg = np.repeat(np.arange(trans.shape[0]), counts)
        offs = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        return np.repeat(starts, counts) + offs, seg

    def batch(self, prep: _Prepared, trans: np.ndarray) -> tuple[dict, list[torch.Tensor], np.ndarray, np.ndarray]:
        """Inputs (only the table rows this batch needs), per-argument indices into them for the
        before rows then the after rows, the atom rows and their local transition ids."""
        g = prep.groundings
        rows, seg = self.batch_rows(prep, trans)
        total = rows.shape[0]
        k = len(g.arg_types)
        need: dict[str, list[np.ndarray]] = {}
        for j in range(k):
            need.setdefault(g.arg_types[j], []).extend([g.before[rows, j], g.after[rows, j]])
        sub: dict[str, dict[str, torch.Tensor]] = {}
        inv_of: dict[str, np.ndarray] = {}
        for t, parts in need.items():
            allrows = np.concatenate(parts)
            uniq, inv = np.unique(allrows, return_inverse=True)
            ut = torch.as_tensor(uniq)
            sub[t] = {name: x[ut] for name, x in prep.inputs[t].items()}
            inv_of[t] = inv
        index: list[torch.Tensor] = []
        pos: dict[str, int] = {t: 0 for t in need}
        for j in range(k):
            t = g.arg_types[j]
            inv = inv_of[t]
            b = inv[pos[t]:pos[t] + total]
            a = inv[pos[t] + total:pos[t] + 2 * total]
            pos[t] += 2 * total
            index.append(torch.as_tensor(np.concatenate([b, a])))
        return sub, index, rows, seg

    def weights(self, hyps: Sequence[EffectHypothesis], ids: np.ndarray) -> torch.Tensor:
        inc = np.zeros(self.index.num_transitions, bool)
        inc[ids] = True
        return torch.as_tensor(np.stack([transition_weights(self.index.ctrl, inc & self.index.scope_mask(h))
                                         for h in hyps]), dtype=torch.float32)


@dataclass
class TrainResult:
    """One trained hypothesis."""

    hypothesis: EffectHypothesis
    classifier: LearnedClassifier
    train_loss: float
    val_loss: float
    seconds: float  # wall time of its group, divided evenly


Logits = Callable[[np.ndarray], "tuple[torch.Tensor, np.ndarray, np.ndarray] | None"]
"""(transitions) -> (logits [hypotheses, 2 · rows] of the atom rows before then after, the rows,
each row's position in the transitions), or None when the transitions have no atom rows."""


def _transition_losses(logits: Logits, t_all: torch.Tensor, tr: np.ndarray, config: LossConfig
                       ) -> torch.Tensor | None:
    """L_n [hypotheses, len(tr)] of transitions ``tr`` (None when they have no atom rows)."""
    got = logits(tr)
    if got is None:
        return None
    z, rows, seg = got
    r = rows.shape[0]
    return per_transition_loss(z[:, :r], z[:, r:], t_all[:, rows], torch.as_tensor(seg), tr.shape[0], config)


def _losses(logits: Logits, trainer: Trainer, t_all: torch.Tensor, w: torch.Tensor,
            ids: np.ndarray, chunk: int) -> torch.Tensor:
    """Σ_n w_n L_n over ``ids`` per hypothesis (no gradients)."""
    total = torch.zeros(t_all.shape[0], dtype=torch.float64)
    with torch.no_grad():
        for s in range(0, ids.shape[0], chunk):
            tr = ids[s:s + chunk]
            lt = _transition_losses(logits, t_all, tr, trainer.config.loss)
            if lt is not None:
                total += (lt * w[:, tr]).sum(1).double()
    return total


def _stacked_head(params: Mapping[str, torch.Tensor], layers: Sequence[str], x: torch.Tensor) -> torch.Tensor:
    """The stacked heads' logits [hypotheses, M] on shared inputs ``x`` [M, width]: the same
    Linear/ReLU stack as ``PredicateNet.head``, with each layer's weights stacked over hypotheses
    (``layers`` names the Linear layers' parameter prefixes, in order)."""
    # a batch of one matrix product runs another kernel than a batch of several, with other float
    # rounding: one hypothesis runs beside a detached copy of itself, so that it trains to the same
    # weights alone and in a group
    single = params[layers[0] + ".weight"].shape[0] == 1
    h: torch.Tensor = x
    for k, name in enumerate(layers):
        w, b = params[name + ".weight"], params[name + ".bias"]
        if single:
            w, b = torch.cat([w, w.detach()]), torch.cat([b, b.detach()])
        h = torch.matmul(h, w.transpose(1, 2)) + b.unsqueeze(1)  # [H, M, out]; x broadcasts at the first
        if k + 1 < len(layers):
            h = torch.relu(h)
    return h.squeeze(-1)[:1] if single else h.squeeze(-1)


@contextlib.contextmanager
def _no_cyclic_gc() -> Iterator[None]:
    """Python's cycle collector paused (it was, re-enabled after)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _adam(params: list[torch.Tensor], cfg: TrainConfig) -> torch.optim.Adam:
    """Adam as one fused kernel over all parameters: the per-tensor loop of the default CPU
    implementation costs more than a small stacked model's forward and backward."""
    return torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)


def _column_norms(weight: torch.Tensor) -> torch.Tensor:
    """Sum over input columns (last axis) of the L2 norm of each column's weights (smoothed at 0)."""
    return torch.sqrt(torch.square(weight).sum(dim=-2) + 1e-12).sum()


def _train_group(trainer: Trainer, hyps: Sequence[EffectHypothesis], stacked: bool) -> list[TrainResult]:
    cfg = trainer.config
    torch.set_num_threads(cfg.threads)
    t0 = time.perf_counter()
    prep = trainer.prepared(hyps[0].types)
    nets = [trainer.new_net(prep, h) for h in hyps]
    t_all = torch.as_tensor(trainer.index.effect_vectors(hyps).astype(np.int64))
    w_tr = trainer.weights(hyps, trainer.train_ids)
    val_ids = trainer.val_ids if trainer.val_ids.size else trainer.train_ids
    w_va = trainer.weights(hyps, val_ids)
    logits: Logits
    if stacked and nets[0].fixed_inputs:
        # only the heads train: every atom row's inputs are computed once, and the stacked heads
        # run as plain batched matrix products (no per-step feature computation, no vmap)
        params, buffers = stack_module_state(nets)
        xb, xa = trainer.fixed_head_inputs(prep, nets[0])
        names = {id(p): n for n, p in nets[0].named_parameters()}
        layers = [names[id(m.weight)].rsplit(".", 1)[0] for m in nets[0].head_linears()]

        def logits(tr: np.ndarray) -> tuple[torch.Tensor, np.ndarray, np.ndarray] | None:
            rows, seg = trainer.batch_rows(prep, tr)
            if rows.size == 0:
                return None
            rt = torch.as_tensor(rows)
            return _stacked_head(params, layers, torch.cat([xb[rt], xa[rt]])), rows, seg

        opts = [_adam(list(params.values()), cfg)]
    elif stacked:
        params, buffers = stack_module_state(nets)
        base = copy.deepcopy(nets[0]).to("meta")

        def one(p: dict, b: dict, x: Any, i: Any) -> torch.Tensor:
            return functional_call(base, (p, b), (x, i))

        vf = vmap(one, in_dims=(0, 0, None, None))

        def logits(tr: np.ndarray) -> tuple[torch.Tensor, np.ndarray, np.ndarray] | None:
            sub, index, rows, seg = trainer.batch(prep, tr)
            return None if rows.size == 0 else (vf(params, buffers, sub, index), rows, seg)

        opts = [_adam(list(params.values()), cfg)]
    else:
        if len(nets) != 1:
            raise ValueError("sequential training takes one hypothesis at a time")

        def logits(tr: np.ndarray) -> tuple[torch.Tensor, np.ndarray, np.ndarray] | None:
            sub, index, rows, seg = trainer.batch(prep, tr)
            return None if rows.size == 0 else (nets[0](sub, index).unsqueeze(0), rows, seg)

        opts = [_adam(list(nets[0].parameters()), cfg)]
    # the head's first layer, [hypotheses, hidden, inputs] (stacked) or [hidden, inputs]; the group
    # lasso weighs it only when every input is a named quantity (a penalty on the named inputs alone
    # would push the classifier onto the embedding of its point set or image)
    first_layer = cast(torch.Tensor, params["head.0.weight"] if stacked else nets[0].head[0].weight)
    lasso = cfg.input_sparsity if nets[0].named_inputs_only else 0.0
    rng = np.random.default_rng(_seed_of(cfg.seed, list(hyps[0].types), "order", *_restart_salt(cfg)))
    train_ids = trainer.train_ids
    n_train = train_ids.shape[0]
    bsz = max(1, cfg.batch_transitions)
    with _no_cyclic_gc():  # the loop allocates many short-lived objects and no cycles
        for _ in range(cfg.epochs):
            perm = rng.permutation(train_ids)
            for s in range(0, n_train, bsz):
                tr = perm[s:s + bsz]
                lt = _transition_losses(logits, t_all, tr, cfg.loss)
                if lt is None:
                    continue
                loss = (lt * w_tr[:, tr]).sum() * (n_train / tr.shape[0])
                if lasso > 0:
                    loss = loss + lasso * n_train * _column_norms(first_layer)
                for o in opts:
                    o.zero_grad()
                loss.backward()
                for o in opts:
                    o.step()
    train_l = _losses(logits, trainer, t_all, w_tr, train_ids, cfg.eval_batch_transitions)
    val_l = _losses(logits, trainer, t_all, w_va, val_ids, cfg.eval_batch_transitions)
    trainer.trainings += len(hyps)
    secs = (time.perf_counter() - t0) / len(hyps)
    out = []
    for h_i, h in enumerate(hyps):
        if stacked:
            net = trainer.new_net(prep, h)
            net.load_state_dict({k: v[h_i].detach().clone() for k, v in {**params, **buffers}.items()})
        else:
            net = nets[0]
        clf = LearnedClassifier(h.types, prep.groundings.arg_types, net,
                                {t: cfg.encoder(t) for t in prep.groundings.arg_types},
                                prep.num_points, prep.feature_dims, cfg.hidden,
                                named_dims={t: len(trainer.index.tables[t].feature_names)
                                            for t in set(prep.groundings.arg_types)})
        tl, vl = float(train_l[h_i]), float(val_l[h_i])
        out.append(TrainResult(h, clf, tl if math.isfinite(tl) else float("inf"),
                               vl if math.isfinite(vl) else float("inf"), secs))
    return out


def train_hypotheses(trainer: Trainer, hypotheses: Sequence[EffectHypothesis]) -> list[TrainResult]:
    """Train every hypothesis; those sharing a signature as stacked groups (≤ ``max_group``).
    Results come back in the order of ``hypotheses``."""
    groups: dict[tuple[str, ...], list[int]] = {}
    for i, h in enumerate(hypotheses):
        groups.setdefault(h.types, []).append(i)
    out: list[TrainResult | None] = [None] * len(hypotheses)
    for idx in groups.values():
        for s in range(0, len(idx), trainer.config.max_group):
            part = idx[s:s + trainer.config.max_group]
            for i, r in zip(part, _train_group(trainer, [hypotheses[i] for i in part], stacked=True), strict=True):
                out[i] = r
    return [r for r in out if r is not None]


def train_sequential(trainer: Trainer, hypotheses: Sequence[EffectHypothesis]) -> list[TrainResult]:
    """The reference: one plain network per hypothesis, trained one after another."""
    return [_train_group(trainer, [h], stacked=False)[0] for h in hypotheses]


# -- the trained classifier ---------------------------------------------------------------------------

class LearnedClassifier:
    """A trained classifier for one predicate signature, usable on any state.

    ``probabilities(state)`` gives every grounding (ordered tuples of distinct objects whose type is
    the parameter's) with P(atom true); ``holds(state, objects)`` / calling the object thresholds at
    0.5, matching the env ``Classifier`` signature ``(state, objects) -> bool``.
    """

    def __init__(self, types: Sequence[str], arg_types: Sequence[str], net: PredicateNet,
                 encoders: Mapping[str, EncoderConfig], num_points: Mapping[str, int],
                 feature_dims: Mapping[str, int], hidden: Sequence[int], threshold: float = 0.5,
                 named_dims: Mapping[str, int] | None = None) -> None:
        self.types = tuple(types)
        self.arg_types = tuple(arg_types)
        self.net = net.eval()
        self.encoders = dict(encoders)
        self.num_points = dict(num_points)
        self.feature_dims = dict(feature_dims)
        # how many of a type's inputs are its named features (the rest: a frozen image embedding)
        self.named_dims = dict(named_dims or {})
        self.hidden = tuple(hidden)
        self.threshold = threshold
        self.predicate: Predicate | None = None  # set when the classifier joins a predicate pool

    # -- inference --------------------------------------------------------------------------
    def _objects(self, state: State, t: str) -> list[Object]:
        return [o for o in state.objects if o.type == t]

    def groundings(self, state: State) -> list[tuple[Object, ...]]:
        pools = [self._objects(state, t) for t in self.arg_types]
        return [c for c in itertools.product(*pools) if len(set(c)) == len(c)]

    def _state_inputs(self, states: Sequence[State]) -> tuple[dict, list[dict[str, int]]]:
        inputs: dict[str, dict[str, torch.Tensor]] = {}
        offsets: list[dict[str, int]] = [{} for _ in states]
        for t in set(self.arg_types):
            feats, pts, crops = [], [], []
            row = 0
            for si, s in enumerate(states):
                objs = self._objects(s, t)
                for o in objs:
                    offsets[si][o.name] = row
                    row += 1
                    feats.append(s.features[o.name])
                    if t in self.num_points:
                        p = s.points.get(o.name)
                        if p is None:
                            raise ValueError(f"classifier needs a point set for {o.name}")
                        pts.append(_resample_points(p, self.num_points[t]))
                    if self.encoders[t].kind in ("cnn", *FROZEN):
                        c = s.crops.get(o.name)
                        if c is None:
                            raise ValueError(f"classifier needs a crop for {o.name}")
                        crops.append(c)
            k = len(states[0].feature_names.get(t, ())) if states else 0
            if self.encoders[t].kind == "vector" and k != self.feature_dims.get(t, k):
                raise ValueError(f"classifier over {self.types}: objects of type {t} have {k} features "
                                 f"{tuple(states[0].feature_names[t])}, it was trained on {self.feature_dims[t]}")
            f = np.stack(feats).astype(np.float32) if feats else np.zeros((0, k), np.float32)
            p_arr = np.stack(pts) if pts else None
            c_arr = np.stack(crops) if crops else None
            raw = raw_inputs(self.encoders[t], f, p_arr, c_arr, t)
            got = int(raw["features"].shape[1])
            if self.encoders[t].kind in FROZEN and got != self.feature_dims.get(t, got):
                raise ValueError(f"classifier over {self.types}: type {t} was embedded with "
                                 f"{self.feature_dims[t]} inputs at training, the '{self.encoders[t].kind}' encoder "
                                 f"now gives {got}; its weights changed since (relearn, or pass the weights it was "
                                 "trained with, e.g. --image-encoder builtin:FILE)")
            inputs[t] = to_tensors(raw)
        return inputs, offsets

    def probabilities_batch(self, states: Sequence[State]) -> list[tuple[list[tuple[Object, ...]], np.ndarray]]:
        """For each state: its groundings and their probabilities (one forward pass for all)."""
        if not states:
            return []
        per = [self.groundings(s) for s in states]
        n = sum(len(g) for g in per)
        if n == 0:  # e.g. no object of an argument type in any of the states: nothing to embed
            return [(g, np.zeros(0, np.float32)) for g in per]
        inputs, offsets = self._state_inputs(states)
        idx = [[offsets[si][c[j].name] for si, gs in enumerate(per) for c in gs] for j in range(len(self.arg_types))]
        with torch.no_grad():
            z = self.net(inputs, [torch.as_tensor(np.asarray(i, np.int64)) for i in idx])
        p = torch.sigmoid(z).numpy().astype(np.float32)
        out, s = [], 0
        for g in per:
            out.append((g, p[s:s + len(g)]))
            s += len(g)
        return out

    def probabilities(self, state: State) -> tuple[list[tuple[Object, ...]], np.ndarray]:
        return self.probabilities_batch([state])[0]

    def true_groundings(self, state: State) -> list[tuple[Object, ...]]:
        g, p = self.probabilities(state)
        return [c for c, x in zip(g, p, strict=True) if x >= self.threshold]

    def holds(self, state: State, objects: Sequence[Object]) -> bool:
        names = tuple(o.name for o in objects)
        g, p = self.probabilities(state)
        for c, x in zip(g, p, strict=True):
            if tuple(o.name for o in c) == names:
                return bool(x >= self.threshold)
        return False

    __call__ = holds

    def ground_states(self, states: Sequence[State]) -> list[frozenset[GroundAtom]]:
        """The true atoms of ``self.predicate`` in each state (batched; a ``StateGrounder``)."""
        if self.predicate is None:
            raise ValueError("ground_states needs the classifier's predicate (set .predicate)")
        pred = self.predicate
        out = []
        for s in range(0, len(states), 256):
            for g, p in self.probabilities_batch(states[s:s + 256]):
                out.append(frozenset(GroundAtom(pred, c) for c, x in zip(g, p, strict=True) if x >= self.threshold))
        return out

    # -- save / load ------------------------------------------------------------------------
    def meta(self) -> dict[str, Any]:
        return {"types": list(self.types), "arg_types": list(self.arg_types),
                "encoders": {t: e.to_json() for t, e in sorted(self.encoders.items())},
                "num_points": dict(sorted(self.num_points.items())),
                "feature_dims": dict(sorted(self.feature_dims.items())), "hidden": list(self.hidden),
                "named_dims": dict(sorted(self.named_dims.items())),
                "threshold": self.threshold, "pairs": [[i, j, list(a), list(b)] for i, j, a, b in self.net.pairs],
                "fine_scale": self.net.fine, "pair_locality": list(self.net.locality),
                "poses": [[i, j, list(a), list(o), list(b)] for i, j, a, o, b in self.net.poses],
                "absolute_hidden": {t: list(c) for t, c in sorted(self.net.absolute_hidden.items())},
                "predicate": None if self.predicate is None else self.predicate.name}

    def save(self, path: Path | str) -> None:
        """``path`` (a ``.pt`` state dict) and ``path.json`` (what is needed to rebuild the net)."""
        path = Path(path)
        torch.save(self.net.state_dict(), path)
        path.with_suffix(".json").write_text(json.dumps(self.meta(), indent=1, sort_keys=True) + "\n")

    @staticmethod
    def load(path: Path | str) -> LearnedClassifier:
        path = Path(path)
        m = json.loads(path.with_suffix(".json").read_text())
        encs = {t: EncoderConfig.from_json(e) for t, e in m["encoders"].items()}
        named = m.get("named_dims") or {}
        ex = {t: empty_extractor(encs[t], int(m["feature_dims"][t]), named.get(t)) for t in set(m["arg_types"])}
        net = PredicateNet(m["arg_types"], ex, m["hidden"], [tuple(p) for p in m.get("pairs", [])],
                           fine_scale=float(m.get("fine_scale", 0.0)),
                           poses=[tuple(p) for p in m.get("poses", [])],
                           absolute_hidden=m.get("absolute_hidden") or {},
                           pair_locality=[float(w) for w in m.get("pair_locality", [])])
        net.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
        clf = LearnedClassifier(m["types"], m["arg_types"], net, encs, m["num_points"], m["feature_dims"],
                                m["hidden"], float(m.get("threshold", 0.5)), named)
        if m.get("predicate"):
            params = tuple(Variable(n, (t,)) for n, t in zip(parameter_names(m["types"]), m["types"], strict=True))
            clf.predicate = Predicate(m["predicate"], params, PredicateKind.BASIC)
        return clf
