"""Index arrays over a whole dataset, computed once: object tables, groundings, ground effect vectors.

Every (state, object) pair of the dataset becomes one row of its type's ``ObjectTable`` (features,
and point sets / crops where the dataset has them). For a predicate signature, every transition
``(x, C, x')`` contributes one *atom row* per grounding (ordered tuple of distinct objects of the
parameter types): the table rows of its arguments in ``x`` and in ``x'``. Atom rows are sorted by
transition (CSR layout: ``ptr[n]:ptr[n+1]`` are transition n's rows), so the per-transition loss is
a segment reduction. The ground effect vector t^{ψ,C} of a hypothesis is then one int8 entry per
atom row, computed with array comparisons for all transitions at once: +1 / -1 on the row of the
atom over the mapped controller arguments, and for an exclusive add ``FALSE_AFTER`` on every row
that agrees with that atom except at the free parameter.

Needs only numpy.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from unipred_pddl.data import Dataset
from unipred_pddl.logic import TypeHierarchy

from .effects import FALSE_AFTER, EffectHypothesis


@dataclass(frozen=True, eq=False)
class ObjectTable:
    """All (state, object) instances of one concrete type: ``features`` float32 [S, K]; optional
    ``points`` float32 [S, P, 2] (resampled to a common P) and ``crops`` uint8 [S, H, W, 3]."""

    type: str
    feature_names: tuple[str, ...]
    features: np.ndarray
    points: np.ndarray | None = None
    crops: np.ndarray | None = None
    state: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # state id per row

    def __len__(self) -> int:
        return int(self.features.shape[0])


@dataclass(frozen=True, eq=False)
class SignatureGroundings:
    """Atom rows of one signature over every transition (see the module docstring)."""

    types: tuple[str, ...]
    arg_types: tuple[str, ...]  # concrete table type of each argument position
    transition: np.ndarray  # int64 [R]
    objects: np.ndarray  # int64 [R, k] global object ids
    before: np.ndarray  # int64 [R, k] rows into tables[arg_types[j]]
    after: np.ndarray  # int64 [R, k]
    ptr: np.ndarray  # int64 [N + 1]

    @property
    def rows(self) -> int:
        return int(self.transition.shape[0])

    def counts(self) -> np.ndarray:
        return np.diff(self.ptr)


def _resample_points(p: np.ndarray, n: int) -> np.ndarray:
    """A fixed-size point set: evenly spaced indices (deterministic) over the original points."""
    if p.shape[0] == n:
        return p
    if p.shape[0] == 0:
        return np.zeros((n, 2), np.float32)
    idx = np.floor(np.linspace(0, p.shape[0], n, endpoint=False)).astype(np.int64)
    return p[idx]


class DatasetIndex:
    """Arrays over every state, object and transition of a dataset (built once, shared by all
    hypotheses and classifier trainings)."""

    def __init__(self, dataset: Dataset, num_points: int | None = None) -> None:
        self.dataset = dataset
        self.hierarchy = TypeHierarchy(dataset.types)
        self.controllers: tuple[str, ...] = tuple(c.name for c in dataset.controllers)
        cid = {n: i for i, n in enumerate(self.controllers)}
        feats: dict[str, list[np.ndarray]] = {}
        pts: dict[str, list[np.ndarray | None]] = {}
        crops: dict[str, list[np.ndarray | None]] = {}
        row_state: dict[str, list[int]] = {}
        obj_type: list[str] = []
        obj_traj: list[int] = []
        obj_name: list[str] = []
        # row_of[(state_id, gid)] computed as base[gid] + step * stride[gid]
        obj_base: list[int] = []
        obj_stride: list[int] = []
        ctrl: list[int] = []
        args: list[list[int]] = []
        traj_of: list[int] = []
        step_of: list[int] = []
        state_id = 0
        state_before: list[int] = []
        for ti, tr in enumerate(dataset.trajectories):
            gid0 = len(obj_type)
            local = {o.name: gid0 + i for i, o in enumerate(tr.objects)}
            by_type: dict[str, list[str]] = {}
            for o in tr.objects:
                by_type.setdefault(o.type, []).append(o.name)
            start: dict[str, int] = {t: len(feats.get(t, [])) for t in by_type}
            for o in tr.objects:
                names = by_type[o.type]
                obj_type.append(o.type)
                obj_traj.append(ti)
                obj_name.append(o.name)
                obj_base.append(start[o.type] + names.index(o.name))
                obj_stride.append(len(names))
            for s in tr.states:
                for t, names in by_type.items():
                    feats.setdefault(t, []).extend(s.features[n] for n in names)
                    pts.setdefault(t, []).extend(s.points.get(n) for n in names)
                    crops.setdefault(t, []).extend(s.crops.get(n) for n in names)
                    row_state.setdefault(t, []).extend([state_id] * len(names))
                state_id += 1
            first_state = state_id - len(tr.states)
            for k, a in enumerate(tr.actions):
                if a.controller not in cid:
                    raise ValueError(f"trajectory {ti} step {k}: controller {a.controller!r} is not among "
                                     f"the dataset's controllers")
                ctrl.append(cid[a.controller])
                args.append([local[n] for n in a.objects])
                traj_of.append(ti)
                step_of.append(k)
                state_before.append(first_state + k)
        fnames = dataset.feature_names
        self.tables: dict[str, ObjectTable] = {}
        for t, rows in feats.items():
            p_list, c_list = pts[t], crops[t]
            points = None
            point_sets = [p for p in p_list if p is not None]
            if p_list and len(point_sets) == len(p_list):
                n = num_points or max(int(p.shape[0]) for p in point_sets)
                points = np.stack([_resample_points(p, n) for p in point_sets]).astype(np.float32)
            crop_arr = None
            crop_list = [c for c in c_list if c is not None]
            if c_list and len(crop_list) == len(c_list) and len({c.shape for c in crop_list}) == 1:
                crop_arr = np.stack(crop_list).astype(np.uint8)
            self.tables[t] = ObjectTable(t, tuple(fnames[t]), np.stack(rows).astype(np.float32),
                                         points, crop_arr, np.asarray(row_state[t], np.int64))
        self.obj_type = np.asarray(obj_type, dtype=object)
        self.obj_traj = np.asarray(obj_traj, np.int64)
        self.obj_name = np.asarray(obj_name, dtype=object)
        self.obj_base = np.asarray(obj_base, np.int64)
        self.obj_stride = np.asarray(obj_stride, np.int64)
        n = len(ctrl)
        amax = max((len(a) for a in args), default=0)
        self.args = np.full((n, amax), -1, np.int64)
        for i, arg_ids in enumerate(args):
            self.args[i, :len(arg_ids)] = arg_ids
        self.ctrl = np.asarray(ctrl, np.int64)
        self.traj = np.asarray(traj_of, np.int64)
        self.step = np.asarray(step_of, np.int64)
        self.state_before = np.asarray(state_before, np.int64)
        order = np.argsort(self.obj_traj, kind="stable")
        bounds = np.searchsorted(self.obj_traj[order], np.arange(len(dataset.trajectories) + 1))
        self._traj_gids = [order[bounds[i]:bounds[i + 1]] for i in range(len(dataset.trajectories))]
        self._groundings: dict[tuple[str, ...], SignatureGroundings] = {}

    @property
    def num_transitions(self) -> int:
        return int(self.ctrl.shape[0])

    def row(self, gid: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Table row of object ``gid`` in its trajectory's state number ``step``."""
        return self.obj_base[gid] + step * self.obj_stride[gid]

    def controller_id(self, name: str) -> int:
        return self.controllers.index(name)

    def objects_of(self, traj: int, type_name: str) -> np.ndarray:
        gids = self._traj_gids[traj]
        ok = np.array([self.hierarchy.is_subtype(t, type_name) for t in self.obj_type[gids]], bool)
        return gids[ok] if gids.size else gids

    def groundings(self, types: Sequence[str]) -> SignatureGroundings:
        """Atom rows of a signature (cached)."""
        key = tuple(types)
        if key not in self._groundings:
            self._groundings[key] = self._build_groundings(key)
        return self._groundings[key]

    def _build_groundings(self, types: tuple[str, ...]) -> SignatureGroundings:
        k = len(types)
        per_traj: list[np.ndarray] = []
        concrete: list[set[str]] = [set() for _ in range(k)]
        for ti in range(len(self.dataset.trajectories)):
            pools = [self.objects_of(ti, t) for t in types]
            combos = [c for c in itertools.product(*pools) if len(set(c)) == k]
            arr = np.asarray(combos, np.int64).reshape(-1, k)
            per_traj.append(arr)
            for j in range(k):
                concrete[j].update(self.obj_type[arr[:, j]].tolist())
        arg_types: list[str] = []
        for j, ts in enumerate(concrete):
            if len(ts) > 1:
                raise ValueError(f"signature {types}: parameter {j} ({types[j]}) covers objects of several "
                                 f"types {sorted(ts)}; classifiers read one type's features per parameter, "
                                 "so use a concrete type")
            arg_types.append(sorted(ts)[0] if ts else types[j])
        trans_rows: list[np.ndarray] = []
        objs: list[np.ndarray] = []
        counts = np.zeros(self.num_transitions, np.int64)
        for n in range(self.num_transitions):
            g = per_traj[self.traj[n]]
            counts[n] = g.shape[0]
            objs.append(g)
            trans_rows.append(np.full(g.shape[0], n, np.int64))
        objects = np.concatenate(objs) if objs else np.zeros((0, k), np.int64)
        transition = np.concatenate(trans_rows) if trans_rows else np.zeros(0, np.int64)
        step = self.step[transition][:, None]
        before = self.row(objects, step) if k else np.zeros((transition.shape[0], 0), np.int64)
        after = self.row(objects, step + 1) if k else np.zeros((transition.shape[0], 0), np.int64)
        ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        return SignatureGroundings(types, tuple(arg_types), transition, objects.reshape(-1, k),
                                   before.reshape(-1, k), after.reshape(-1, k), ptr)

    # -- effect vectors ---------------------------------------------------------------------
    def effect_vectors(self, hypotheses: Sequence[EffectHypothesis]) -> np.ndarray:
        """Ground effect vectors t^{ψ,C} for every atom row of the hypotheses' (shared) signature:
        int8 [H, R] with +1 (added by this transition), -1 (deleted), ``FALSE_AFTER`` (deleted by an
        exclusive add: another object at its free parameter, the rest as the added atom) or 0."""
        if not hypotheses:
            return np.zeros((0, 0), np.int8)
        types = hypotheses[0].types
        if any(h.types != types for h in hypotheses):
            raise ValueError("effect_vectors: hypotheses must share one signature")
        g = self.groundings(types)
        out = np.zeros((len(hypotheses), g.rows), np.int8)
        rc = self.ctrl[g.transition]
        for hi, h in enumerate(hypotheses):
            for e in h.effects:
                c = self.controller_id(e.controller)
                sel = np.nonzero(rc == c)[0]
                if sel.size == 0:
                    continue
                want = self.args[g.transition[sel]][:, list(e.arg_map)]  # [r, k]
                same = g.objects[sel] == want  # [r, k]
                hit = np.all(same, axis=1)
                out[hi, sel[hit]] = int(e.kind)
                if e.exclusive is not None:
                    j = e.exclusive
                    rest = np.all(np.delete(same, j, axis=1), axis=1)
                    out[hi, sel[rest & ~same[:, j]]] = FALSE_AFTER
        return out

    def scope_mask(self, h: EffectHypothesis) -> np.ndarray:
        """bool [N]: the transitions whose controller the hypothesis constrains."""
        if h.scope is None:
            return np.ones(self.num_transitions, bool)
        ids = [self.controllers.index(c) for c in h.scope if c in self.controllers]
        return np.isin(self.ctrl, ids)

    def split(self, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Train / validation transition ids, holding out whole trajectories (by transitions when
        there is a single trajectory). Deterministic in ``seed``."""
        rng = np.random.default_rng(seed)
        nt = len(self.dataset.trajectories)
        if nt >= 2 and val_fraction > 0:
            n_val = min(nt - 1, max(1, round(nt * val_fraction)))
            val_traj = rng.permutation(nt)[:n_val]
            is_val = np.isin(self.traj, val_traj)
        else:
            is_val = np.zeros(self.num_transitions, bool)
            if val_fraction > 0 and self.num_transitions >= 2:
                n_val = max(1, round(self.num_transitions * val_fraction))
                is_val[rng.permutation(self.num_transitions)[:n_val]] = True
        return np.nonzero(~is_val)[0], np.nonzero(is_val)[0]


def ground_effect_vectors(index: DatasetIndex, hypothesis: EffectHypothesis) -> list[np.ndarray]:
    """t^{ψ,C} per transition (int8 [P_n] in the order of ``index.groundings(types)``)."""
    g = index.groundings(hypothesis.types)
    t = index.effect_vectors([hypothesis])[0]
    return [t[g.ptr[n]:g.ptr[n + 1]] for n in range(index.num_transitions)]
