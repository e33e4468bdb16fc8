"""Behaviour-cloning baselines: object-centric policies trained on the same oracle demonstrations.

A state is a set of object tokens: the object's type (one-hot), its feature vector (standardised,
zero-padded to the longest type; point sets and image crops are not read) and, for every argument
position of every goal predicate, whether the object stands there in a goal atom. An encoder turns
the tokens into object embeddings:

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
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from itertools import product
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from unipred_pddl.outputs import write_text

from .methods import Cell, Method, TaskResult, register_method

if TYPE_CHECKING:
    import torch

    from envs2d.base import Env, EnvTask
    from unipred_pddl.data import Dataset, State

GroundAction = tuple[int, tuple[int, ...]]  # controller index, object indices


class Featurizer:
    """Object tokens of a state and its goal, and the ground controllers of the state."""

    def __init__(self, env: Env) -> None:
        from unipred_pddl.logic import PredicateKind

        self.types = [t.name for t in env.types]
        self.fdim = max([len(t.feature_names) for t in env.types] + [1])
        self.slots = [(p.name, i) for p in env.given_predicates if p.kind is PredicateKind.GOAL
                      for i in range(p.arity)]
        self.controllers = list(env.controllers)
        self.mean = np.zeros(self.fdim, np.float32)
        self.std = np.ones(self.fdim, np.float32)

    @property
    def width(self) -> int:
        return len(self.types) + self.fdim + len(self.slots)

    def raw(self, state: State) -> np.ndarray:
        out = np.zeros((len(state.objects), self.fdim), np.float32)
        for i, o in enumerate(state.objects):
            v = state.vector(o)[: self.fdim]
            out[i, : len(v)] = v
        return out

    def fit(self, states: Sequence[State]) -> None:
        x = np.concatenate([self.raw(s) for s in states]) if states else np.zeros((1, self.fdim), np.float32)
        self.mean = x.mean(0).astype(np.float32)
        self.std = np.maximum(x.std(0), 1e-3).astype(np.float32)

    def tokens(self, state: State, goal: Sequence[Sequence[str]]) -> np.ndarray:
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
        return np.concatenate([typ, (self.raw(state) - self.mean) / self.std, slots], axis=1)

    def ground(self, state: State) -> list[GroundAction]:
        out: list[GroundAction] = []
        for c, spec in enumerate(self.controllers):
            pools = [[i for i, o in enumerate(state.objects) if t in o.types] for t in spec.arg_types]
            for combo in product(*pools):
                if len(set(combo)) == len(combo):
                    out.append((c, tuple(combo)))
        return out

    def to_json(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}

    def load_json(self, d: dict[str, Any]) -> None:
        self.mean = np.asarray(d["mean"], np.float32)
        self.std = np.asarray(d["std"], np.float32)


def _policy(kind: str, width: int, arities: Sequence[int], dims: Sequence[int], hidden: int, layers: int
            ) -> Any:
    """The policy network (a ``torch.nn.Module`` with ``encode`` and ``heads``; the class is made here
    so torch is imported only when a policy is built)."""
    import torch
    from torch import nn

    class Policy(nn.Module):
        def __init__(self) -> None:
            super().__init__()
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

        def encode(self, x: torch.Tensor) -> torch.Tensor:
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


class BehaviourCloning(Method):
    """An object-centric behaviour-cloning policy (see the module docstring)."""

    kind: ClassVar[str] = "gnn"
    defaults: ClassVar[dict[str, Any]] = {"epochs": 40, "hidden": 64, "layers": 2, "lr": 1e-3}

    def options(self, cell: Cell) -> dict[str, Any]:
        unknown = sorted(set(cell.method_learn) - set(self.defaults))
        if unknown:
            raise ValueError(f"{self.name}: unknown option {', '.join(unknown)} (known: {', '.join(self.defaults)})")
        return {**self.defaults, **cell.method_learn}

    def _build(self, cell: Cell, env: Env) -> tuple[Featurizer, Any]:
        opts = self.options(cell)
        feat = Featurizer(env)
        net = _policy(self.kind, feat.width, [len(c.arg_types) for c in feat.controllers],
                      [c.params.dim for c in feat.controllers], int(opts["hidden"]), int(opts["layers"]))
        return feat, net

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

    def train(self, cell: Cell) -> dict[str, Any]:
        import torch

        metrics_path = cell.folder / "metrics.json"
        if (cell.folder / "policy.pt").is_file() and metrics_path.is_file():
            done: dict[str, Any] = json.loads(metrics_path.read_text())
            return done
        env = cell.env()
        ds = self._dataset(cell, env)
        opts = self.options(cell)
        t0 = time.perf_counter()
        torch.manual_seed(cell.seed)
        rng = np.random.default_rng([cell.seed, 7])
        feat, net = self._build(cell, env)
        feat.fit([s for tr in ds.trajectories for s in tr.states])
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
                samples.append((torch.tensor(feat.tokens(s, tr.goal)), ground, target,
                                torch.tensor(np.clip(unit, 0, 1), dtype=torch.float32)))
        opt = torch.optim.Adam(net.parameters(), lr=float(opts["lr"]))
        losses = []
        for _ in range(int(opts["epochs"])):
            total = 0.0
            for i in rng.permutation(len(samples)):
                x, ground, target, unit = samples[int(i)]
                scores, params = net.heads(net.encode(x), ground)
                loss = torch.nn.functional.cross_entropy(scores.unsqueeze(0), torch.tensor([target]))
                if unit.numel():
                    loss = loss + ((params[target][: unit.numel()] - unit) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += float(loss.detach())
            losses.append(total / max(1, len(samples)))
        tau = time.perf_counter() - t0
        torch.save(net.state_dict(), cell.folder / "policy.pt")
        write_text(cell.folder / "policy.json", json.dumps({"kind": self.kind, "options": opts,
                                                            "featurizer": feat.to_json()}) + "\n")
        metrics = {"tau_total_s": tau, "tau_skill_s": tau, "transitions": len(samples), "loss_per_epoch": losses}
        write_text(metrics_path, json.dumps(metrics, indent=1) + "\n")
        return metrics

    def evaluate(self, cell: Cell, split: str, tasks: int, seed: int, budget: float) -> dict[str, Any]:
        import torch

        env = cell.env()
        feat, net = self._build(cell, env)
        feat.load_json(json.loads((cell.folder / "policy.json").read_text())["featurizer"])
        net.load_state_dict(torch.load(cell.folder / "policy.pt"))
        net.eval()
        self._loaded = (feat, net)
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
                ground = feat.ground(obs)
                scores, params = net.heads(net.encode(torch.tensor(feat.tokens(obs, task.goal))), ground)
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
