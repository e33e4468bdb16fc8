"""Behaviour-cloning baselines: object-centric policies trained on the same oracle demonstrations.

A state is a set of object tokens. Each token holds the object's type (one-hot), its feature vector
(standardised, zero-padded to the longest type), an embedding of its perception where its type has
one, and, for every argument position of every goal predicate, whether the object stands there in
a goal atom. The perception is chosen per type from the demonstrations, as the learning methods'
``auto_encoders`` does (the same reading for a fair comparison):

* ``pointnet`` where every object of the type carries a point set in every state: the set is
  resampled to a fixed size, taken relative to its own centroid (its position reaches the policy
  through the features) and embedded by a small PointNet branch (shared point MLP, max pool)
  trained with the policy;
* ``builtin`` where every object carries an RGB crop: the frozen built-in image encoder's features
  of the crop (``unipred_pddl.learning.image_encoder``), standardised over the demonstrations and
  never trained here; they are computed once per dataset and cached by crop bytes;
* ``vector`` otherwise (features only).

The image and point blocks are shared by all types that use them and are zero for the others. An
encoder turns the tokens into object embeddings:

* ``gnn-bc``: message passing over the complete object graph (each round: every object receives
  the mean of its neighbours' messages and updates its embedding residually);
* ``transformer-bc``: a transformer encoder (self-attention over the tokens, no positions).

Per controller, a head scores each ground controller (the embeddings of its objects in argument
order, plus the mean embedding) and another regresses its continuous parameters (in the unit box,
mapped to the controller's box). Training: cross-entropy over the state's ground controllers of
the demonstrated action, plus the squared error of its parameters. Solving: the best-scored ground
controller with its regressed parameters, in closed loop, until the goal, ``max_steps`` actions or
the budget; when an action leaves the state unchanged the next one is drawn from the scores'
softmax instead. Options (``[method_learn.gnn-bc]`` etc.): ``epochs`` (40), ``hidden`` (64),
``layers`` (2), ``lr`` (1e-3).

Saved in the cell folder: ``policy.pt`` (the network's state dict), ``policy.json`` (``inputs``:
what the network reads — token layout, per-type encoders, image encoder weights, options — and the
featurizer's statistics) and ``metrics.json``. A resumed training reuses a saved policy only when
its ``inputs`` equal those a new training would have; otherwise it trains again from scratch.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from unipred_pddl.outputs import write_text

from .methods import Cell, Method, TaskResult, register_method

if TYPE_CHECKING:
    import torch

    from envs2d.base import Env, EnvTask
    from unipred_pddl.data import Dataset, State
    from unipred_pddl.learning.image_encoder import ImageFeatureAdapter

log = logging.getLogger(__name__)

GroundAction = tuple[int, tuple[int, ...]]  # controller index, object indices

# the layout of the tokens; a policy saved under another layout is trained again, not misread
INPUTS_VERSION = 2
POINT_DIM = 32  # embedding size of the PointNet branch (the learning side's pointnet default)
POINT_HIDDEN = 32  # hidden width of its point MLP
ENCODER_KINDS = ("vector", "pointnet", "builtin")
_EMBED_CHUNK = 1024  # crops embedded per call while fitting (bounds the memory of one stacked batch)


@dataclass(frozen=True, eq=False)
class Tokens:
    """The policy's input for one state: ``x`` float32 [n, width - point_dim], every token but its
    point block; ``point_rows`` int64 [m], the objects with point sets; ``points`` float32 [m, P, 2],
    their sets, resampled, centred and standardised (the network embeds them into the point block)."""

    x: np.ndarray
    point_rows: np.ndarray
    points: np.ndarray


def _image_adapter() -> ImageFeatureAdapter:
    from unipred_pddl.learning.image_encoder import image_adapter

    return image_adapter()


def _image_weights_sha() -> str:
    """The identity of the shipped image encoder's weights (recorded next to them)."""
    from unipred_pddl.learning.image_encoder import builtin_weights_path

    meta = json.loads(builtin_weights_path().with_suffix(".json").read_text())
    return str(meta.get("weights_sha256", ""))


class Featurizer:
    """Object tokens of a state and its goal, and the ground controllers of the state.

    Token blocks, in order: type one-hot, standardised features, image embedding (``image_dim``),
    goal slots, point embedding (``point_dim``, filled by the network). ``choose`` picks each type's
    encoder from the demonstrations and ``fit`` their statistics; ``to_json`` / ``load_json`` keep
    both."""

    def __init__(self, env: Env) -> None:
        from unipred_pddl.logic import PredicateKind

        self.types = [t.name for t in env.types]
        self.fdim = max([len(t.feature_names) for t in env.types] + [1])
        self.slots = [(p.name, i) for p in env.given_predicates if p.kind is PredicateKind.GOAL
                      for i in range(p.arity)]
        self.controllers = list(env.controllers)
        self.mean = np.zeros(self.fdim, np.float32)
        self.std = np.ones(self.fdim, np.float32)
        self.encoders: dict[str, str] = {t: "vector" for t in self.types}  # by an object's own type
        self.image_dim = 0
        self.image_mean = np.zeros(0, np.float32)
        self.image_std = np.zeros(0, np.float32)
        self.num_points = 0
        self.point_mean = np.zeros(2, np.float32)
        self.point_std = np.ones(2, np.float32)

    @property
    def point_dim(self) -> int:
        return POINT_DIM if "pointnet" in self.encoders.values() else 0

    @property
    def width(self) -> int:
        """The width of a token as the network's first layer reads it (point block included)."""
        return len(self.types) + self.fdim + self.image_dim + len(self.slots) + self.point_dim

    def _of(self, kind: str) -> list[str]:
        return [t for t in self.types if self.encoders.get(t) == kind]

    def raw(self, state: State) -> np.ndarray:
        out = np.zeros((len(state.objects), self.fdim), np.float32)
        for i, o in enumerate(state.objects):
            v = state.vector(o)[: self.fdim]
            out[i, : len(v)] = v
        return out

    def choose(self, states: Sequence[State]) -> None:
        """Each type's encoder from what the demonstrations hold, as the learning side's
        ``auto_encoders``: ``pointnet`` where every object of the type has a point set in every
        state, ``builtin`` where every one has a crop, else ``vector`` (a modality some objects lack
        is not read)."""
        has: dict[str, list[bool]] = {}
        for s in states:
            for o in s.objects:
                flags = has.setdefault(o.type, [True, True])
                flags[0] = flags[0] and o.name in s.points
                flags[1] = flags[1] and o.name in s.crops
        self.encoders = {t: ("pointnet" if has[t][0] else "builtin" if has[t][1] else "vector") if t in has
                         else "vector" for t in self.types}
        pointnet = set(self._of("pointnet"))
        self.num_points = max([int(s.points[o.name].shape[0]) for s in states for o in s.objects
                               if o.type in pointnet] + [0])
        self.image_dim = _image_adapter().dim if self._of("builtin") else 0

    def fit(self, states: Sequence[State]) -> None:
        """``choose``, then the standardisation of features, image embeddings and centred points."""
        self.choose(states)
        x = np.concatenate([self.raw(s) for s in states]) if states else np.zeros((1, self.fdim), np.float32)
        self.mean = x.mean(0).astype(np.float32)
        self.std = np.maximum(x.std(0), 1e-3).astype(np.float32)
        image = set(self._of("builtin"))
        if image:
            # the one pass of the frozen encoder over the dataset; its cache serves the tokens after
            adapter = _image_adapter()
            crops = [s.crops[o.name] for s in states for o in s.objects if o.type in image]
            emb = np.concatenate([adapter.embed(np.stack(crops[i:i + _EMBED_CHUNK]))
                                  for i in range(0, len(crops), _EMBED_CHUNK)])
            from unipred_pddl.learning.encoders import feature_stats

            self.image_mean, self.image_std = feature_stats(emb)
        pointnet = set(self._of("pointnet"))
        if pointnet:
            sets = [self._centred(s.points[o.name]) for s in states for o in s.objects if o.type in pointnet]
            from unipred_pddl.learning.encoders import feature_stats

            self.point_mean, self.point_std = feature_stats(np.concatenate(sets))

    def _centred(self, p: np.ndarray) -> np.ndarray:
        from unipred_pddl.learning.grounding_index import _resample_points

        q = _resample_points(np.asarray(p, np.float32), self.num_points)
        return q - q.mean(0, keepdims=True)

    def tokens(self, state: State, goal: Sequence[Sequence[str]]) -> Tokens:
        n = len(state.objects)
        typ = np.zeros((n, len(self.types)), np.float32)
        slots = np.zeros((n, len(self.slots)), np.float32)
        index = {o.name: i for i, o in enumerate(state.objects)}
        for i, o in enumerate(state.objects):
            for t in o.types:
                if t in self.types:
                    typ[i, self.types.index(t)] = 1.0
        for atom in goal:
            for pos, name in enumerate(atom[1:]):
                if (atom[0], pos) in self.slots and name in index:
                    slots[index[name], self.slots.index((atom[0], pos))] = 1.0
        image = np.zeros((n, self.image_dim), np.float32)
        for t in self._of("builtin"):
            rows = [i for i, o in enumerate(state.objects) if o.type == t]
            for i in rows:
                if state.objects[i].name not in state.crops:
                    raise ValueError(f"object {state.objects[i].name} (type {t}) has no crop in this state: "
                                     f"the policy reads the RGB crop of every {t}, as its demonstrations had")
            if rows:
                emb = _image_adapter().embed(np.stack([state.crops[state.objects[i].name] for i in rows]))
                image[rows] = (emb - self.image_mean) / self.image_std
        pointnet = set(self._of("pointnet"))
        point_rows = [i for i, o in enumerate(state.objects) if o.type in pointnet]
        for i in point_rows:
            if state.objects[i].name not in state.points:
                raise ValueError(f"object {state.objects[i].name} (type {state.objects[i].type}) has no point set "
                                 f"in this state: the policy reads the point set of every {state.objects[i].type}, "
                                 "as its demonstrations had")
        points = np.zeros((len(point_rows), self.num_points, 2), np.float32)
        for r, i in enumerate(point_rows):
            points[r] = (self._centred(state.points[state.objects[i].name]) - self.point_mean) / self.point_std
        x = np.concatenate([typ, (self.raw(state) - self.mean) / self.std, image, slots], axis=1)
        return Tokens(x, np.asarray(point_rows, np.int64), points)

    def ground(self, state: State) -> list[GroundAction]:
        out: list[GroundAction] = []
        for c, spec in enumerate(self.controllers):
            pools = [[i for i, o in enumerate(state.objects) if t in o.types] for t in spec.arg_types]
            for combo in product(*pools):
                if len(set(combo)) == len(combo):
                    out.append((c, tuple(combo)))
        return out

    def inputs(self) -> dict[str, Any]:
        """What a network built on this featurizer reads (a saved policy is reused only under equal
        inputs); the image encoder is named by its current weights."""
        return {"version": INPUTS_VERSION, "types": self.types, "feature_dim": self.fdim,
                "slots": [list(s) for s in self.slots],
                "controllers": [[c.name, len(c.arg_types), c.params.dim] for c in self.controllers],
                "encoders": dict(sorted(self.encoders.items())),
                "image_encoder": ({"weights_sha256": _image_weights_sha(), "dim": self.image_dim}
                                  if self.image_dim else None),
                "num_points": self.num_points, "point_dim": self.point_dim, "width": self.width}

    def to_json(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "std": self.std.tolist(), "encoders": dict(self.encoders),
                "image_dim": self.image_dim, "image_mean": self.image_mean.tolist(),
                "image_std": self.image_std.tolist(), "num_points": self.num_points,
                "point_mean": self.point_mean.tolist(), "point_std": self.point_std.tolist()}

    def load_json(self, d: dict[str, Any]) -> None:
        self.mean = np.asarray(d["mean"], np.float32)
        self.std = np.asarray(d["std"], np.float32)
        unknown = sorted({str(k) for k in d["encoders"].values()} - set(ENCODER_KINDS))
        if unknown:
            raise ValueError(f"saved policy: unknown encoder kind {', '.join(unknown)}")
        self.encoders = {t: str(d["encoders"].get(t, "vector")) for t in self.types}
        self.image_dim = int(d["image_dim"])
        self.image_mean = np.asarray(d["image_mean"], np.float32)
        self.image_std = np.asarray(d["image_std"], np.float32)
        self.num_points = int(d["num_points"])
        self.point_mean = np.asarray(d["point_mean"], np.float32)
        self.point_std = np.asarray(d["point_std"], np.float32)


def _policy(kind: str, width: int, point_dim: int, arities: Sequence[int], dims: Sequence[int], hidden: int,
            layers: int) -> Any:
    """The policy network (a ``torch.nn.Module`` with ``encode`` and ``heads``; the class is made here
    so torch is imported only when a policy is built)."""
    import torch
    from torch import nn

    class Policy(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            if point_dim:
                # PointNet: a shared MLP on every (centred) point, max-pooled over the set
                self.point_mlp = nn.Sequential(nn.Linear(2, POINT_HIDDEN), nn.ReLU(),
                                               nn.Linear(POINT_HIDDEN, point_dim), nn.ReLU())
                self.point_post = nn.Linear(point_dim, point_dim)
            self.embed = nn.Sequential(nn.Linear(width, hidden), nn.ReLU(), nn.Linear(hidden, hidden))
            if kind == "transformer":
                layer = nn.TransformerEncoderLayer(hidden, 4, 2 * hidden, dropout=0.0, batch_first=True)
                self.encoder: nn.Module = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
            else:
                self.message = nn.ModuleList(nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU())
                                             for _ in range(layers))
                self.update = nn.ModuleList(nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU(),
                                                          nn.Linear(hidden, hidden)) for _ in range(layers))
            self.score = nn.ModuleList(nn.Sequential(nn.Linear((k + 1) * hidden, hidden), nn.ReLU(),
                                                     nn.Linear(hidden, 1)) for k in arities)
            self.param = nn.ModuleList(nn.Sequential(nn.Linear((k + 1) * hidden, hidden), nn.ReLU(),
                                                     nn.Linear(hidden, max(1, d)), nn.Sigmoid())
                                       for k, d in zip(arities, dims, strict=True))

        def encode(self, x: torch.Tensor, point_rows: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
            if point_dim:
                block = x.new_zeros(x.shape[0], point_dim)
                if point_rows.numel():
                    emb = self.point_post(self.point_mlp(points).max(dim=1).values)
                    block = block.index_copy(0, point_rows, emb)
                x = torch.cat([x, block], dim=1)
            h: torch.Tensor = self.embed(x)
            if kind == "transformer":
                out: torch.Tensor = self.encoder(h.unsqueeze(0)).squeeze(0)
                return out
            n = h.shape[0]
            for msg, upd in zip(self.message, self.update, strict=True):
                m = msg(h)
                agg = (m.sum(0, keepdim=True) - m) / max(1, n - 1)  # the mean over the other objects
                h = h + upd(torch.cat([h, agg], dim=1))
            return h

        def heads(self, h: torch.Tensor, ground: Sequence[GroundAction]) -> tuple[torch.Tensor, list[torch.Tensor]]:
            """Scores of the ground controllers (in order) and their parameters in the unit box."""
            g = h.mean(0, keepdim=True)
            scores: list[torch.Tensor] = [torch.zeros(0)] * len(ground)
            params: list[torch.Tensor] = [torch.zeros(0)] * len(ground)
            by_c: dict[int, list[int]] = {}
            for j, (c, _) in enumerate(ground):
                by_c.setdefault(c, []).append(j)
            for c, js in by_c.items():
                idx = torch.tensor([ground[j][1] for j in js], dtype=torch.long)
                feats = torch.cat([h[idx].reshape(len(js), -1), g.expand(len(js), -1)], dim=1)
                s = self.score[c](feats).squeeze(1)
                p = self.param[c](feats)
                for row, j in enumerate(js):
                    scores[j] = s[row]
                    params[j] = p[row]
            return torch.stack(scores), params

    return Policy()


def _tensors(tok: Tokens) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    import torch

    return torch.as_tensor(tok.x), torch.as_tensor(tok.point_rows), torch.as_tensor(tok.points)


def policy_scores(feat: Featurizer, net: Any, obs: State, goal: Sequence[Sequence[str]]
                  ) -> tuple[list[GroundAction], torch.Tensor, list[torch.Tensor]]:
    """The ground controllers of ``obs``, their scores and unit-box parameters under ``net``."""
    ground = feat.ground(obs)
    scores, params = net.heads(net.encode(*_tensors(feat.tokens(obs, goal))), ground)
    return ground, scores, params


POLICY_FILES = ("policy.pt", "policy.json", "metrics.json")


class BehaviourCloning(Method):
    """An object-centric behaviour-cloning policy (see the module docstring)."""

    kind: ClassVar[str] = "gnn"
    defaults: ClassVar[dict[str, Any]] = {"epochs": 40, "hidden": 64, "layers": 2, "lr": 1e-3}

    def options(self, cell: Cell) -> dict[str, Any]:
        unknown = sorted(set(cell.method_learn) - set(self.defaults))
        if unknown:
            raise ValueError(f"{self.name}: unknown option {', '.join(unknown)} (known: {', '.join(self.defaults)})")
        return {**self.defaults, **cell.method_learn}

    def _inputs(self, feat: Featurizer, opts: dict[str, Any]) -> Any:
        """The inputs record as ``policy.json`` holds it (through JSON, so the two compare equal)."""
        return json.loads(json.dumps({"kind": self.kind, "options": opts, **feat.inputs()}))

    def _net(self, feat: Featurizer, opts: dict[str, Any]) -> Any:
        return _policy(self.kind, feat.width, feat.point_dim, [len(c.arg_types) for c in feat.controllers],
                       [c.params.dim for c in feat.controllers], int(opts["hidden"]), int(opts["layers"]))

    def _dataset(self, cell: Cell, env: Env) -> Dataset:
        """The oracle demonstrations of the cell (the learning methods' ``(seed, k)`` tasks), kept in
        ``data/`` so a resumed training does not collect them again."""
        from envs2d.oracle import collect_demos
        from unipred_pddl.data import load_dataset

        folder = cell.folder / "data"
        if (folder / "manifest.json").is_file():
            return load_dataset(folder)
        ds, _ = collect_demos(env, "train", cell.demos, cell.seed)
        ds.save(folder)
        return ds

    def _saved_inputs(self, folder: Path) -> Any:
        try:
            doc = json.loads((folder / "policy.json").read_text())
        except (OSError, ValueError):
            return None
        return doc.get("inputs") if isinstance(doc, dict) else None

    def train(self, cell: Cell) -> dict[str, Any]:
        env = cell.env()
        metrics_path = cell.folder / "metrics.json"
        if all((cell.folder / f).is_file() for f in POLICY_FILES):
            ds = self._dataset(cell, env)
            feat = Featurizer(env)
            feat.choose([s for tr in ds.trajectories for s in tr.states])
            if self._saved_inputs(cell.folder) == self._inputs(feat, self.options(cell)):
                done: dict[str, Any] = json.loads(metrics_path.read_text())
                return done
            # trained on other inputs (an older token layout, other options or image weights): its
            # evaluations go with it, and the policy is trained again on the kept demonstrations
            log.warning("%s: the saved policy in %s reads other inputs; training again", self.name, cell.folder)
            for p in [*(cell.folder / f for f in POLICY_FILES), *cell.folder.glob("eval_*.json")]:
                p.unlink(missing_ok=True)
        ds = self._dataset(cell, env)
        feat, net, metrics = self.fit(cell, env, ds)
        self.save(cell, feat, net)
        write_text(metrics_path, json.dumps(metrics, indent=1) + "\n")
        return metrics

    def fit(self, cell: Cell, env: Env, ds: Dataset) -> tuple[Featurizer, Any, dict[str, Any]]:
        """Train a policy on ``ds`` (deterministic in ``cell.seed``): featurizer, network, metrics."""
        import torch

        opts = self.options(cell)
        t0 = time.perf_counter()
        torch.manual_seed(cell.seed)
        rng = np.random.default_rng([cell.seed, 7])
        feat = Featurizer(env)
        feat.fit([s for tr in ds.trajectories for s in tr.states])
        net = self._net(feat, opts)
        samples = []
        for tr in ds.trajectories:
            for s, a in zip(tr.states, tr.actions, strict=False):
                ground = feat.ground(s)
                names = [o.name for o in s.objects]
                c = [spec.name for spec in feat.controllers].index(a.controller)
                target = ground.index((c, tuple(names.index(n) for n in a.objects)))
                spec = feat.controllers[c]
                lo, hi = np.asarray(spec.params.low), np.asarray(spec.params.high)
                unit = (np.asarray(a.params) - lo) / np.maximum(hi - lo, 1e-9) if spec.params.dim else np.zeros(0)
                samples.append((_tensors(feat.tokens(s, tr.goal)), ground, target,
                                torch.tensor(np.clip(unit, 0, 1), dtype=torch.float32)))
        opt = torch.optim.Adam(net.parameters(), lr=float(opts["lr"]))
        losses = []
        for _ in range(int(opts["epochs"])):
            total = 0.0
            for i in rng.permutation(len(samples)):
                x, ground, target, unit = samples[int(i)]
                scores, params = net.heads(net.encode(*x), ground)
                loss = torch.nn.functional.cross_entropy(scores.unsqueeze(0), torch.tensor([target]))
                if unit.numel():
                    loss = loss + ((params[target][: unit.numel()] - unit) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += float(loss.detach())
            losses.append(total / max(1, len(samples)))
        net.eval()
        tau = time.perf_counter() - t0
        metrics = {"tau_total_s": tau, "tau_skill_s": tau, "transitions": len(samples), "loss_per_epoch": losses,
                   "encoders": dict(sorted(feat.encoders.items())), "token_width": feat.width}
        return feat, net, metrics

    def save(self, cell: Cell, feat: Featurizer, net: Any) -> None:
        import torch

        torch.save(net.state_dict(), cell.folder / "policy.pt")
        opts = self.options(cell)
        write_text(cell.folder / "policy.json", json.dumps({"kind": self.kind, "options": opts,
                                                            "inputs": self._inputs(feat, opts),
                                                            "featurizer": feat.to_json()}) + "\n")

    def load(self, cell: Cell, env: Env) -> tuple[Featurizer, Any]:
        """The saved policy of the cell, in eval mode; refused when it reads other inputs than this
        environment and these options give."""
        import torch

        doc = json.loads((cell.folder / "policy.json").read_text())
        feat = Featurizer(env)
        feat.load_json(doc["featurizer"])
        opts = self.options(cell)
        if doc.get("inputs") != self._inputs(feat, opts):
            raise ValueError(f"{self.name}: the policy saved in {cell.folder} was trained on other inputs "
                             f"(token layout, options or image encoder weights); train it again")
        net = self._net(feat, opts)
        net.load_state_dict(torch.load(cell.folder / "policy.pt", weights_only=True))
        net.eval()
        return feat, net

    def evaluate(self, cell: Cell, split: str, tasks: int, seed: int, budget: float) -> dict[str, Any]:
        self._loaded = self.load(cell, cell.env())
        return super().evaluate(cell, split, tasks, seed, budget)

    def solve(self, cell: Cell, env: Env, task: EnvTask, rng: np.random.Generator, budget: float) -> TaskResult:
        import torch

        from unipred_pddl.data import Action

        feat, net = self._loaded
        t0 = time.perf_counter()
        state = task.init
        stuck = False
        with torch.no_grad():
            for step in range(cell.max_steps):
                if env.goal_reached(state, task.goal):
                    return TaskResult(True, time.perf_counter() - t0, time.perf_counter() - t0, step)
                if time.perf_counter() - t0 > budget:
                    return TaskResult(False, time.perf_counter() - t0, time.perf_counter() - t0, step,
                                      f"time budget of {budget:g} s")
                obs = env.observe(state)
                ground, scores, params = policy_scores(feat, net, obs, task.goal)
                if stuck:
                    p = torch.softmax(scores, 0).numpy().astype(np.float64)
                    j = int(rng.choice(len(ground), p=p / p.sum()))
                else:
                    j = int(torch.argmax(scores))
                c, objs = ground[j]
                spec = feat.controllers[c]
                lo, hi = np.asarray(spec.params.low), np.asarray(spec.params.high)
                omega = lo + params[j].numpy()[: spec.params.dim] * (hi - lo) if spec.params.dim else np.zeros(0)
                nxt = env.step(state, Action.make(spec.name, [obs.objects[i] for i in objs], spec.params.clip(omega)))
                stuck = env.observe(nxt).allclose(obs)
                state = nxt
        solved = env.goal_reached(state, task.goal)
        secs = time.perf_counter() - t0
        return TaskResult(solved, secs, secs, cell.max_steps, "" if solved else f"executed {cell.max_steps} actions")


@register_method
class GNNBC(BehaviourCloning):
    name = "gnn-bc"
    description = "behaviour cloning: message passing over object tokens, ground controller + parameters"
    kind = "gnn"


@register_method
class TransformerBC(BehaviourCloning):
    name = "transformer-bc"
    description = "behaviour cloning: transformer over object tokens, ground controller + parameters"
    kind = "transformer"
