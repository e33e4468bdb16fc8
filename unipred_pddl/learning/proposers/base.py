"""The proposer interface: what a proposer is given, what it returns, and the history it reads.

``Proposer.propose(context, history) -> list[EffectHypothesis]``. The context holds only what the
method is given — types with feature names, controllers with typed signatures, the given goal and
static predicates — plus statistics computed from the demonstrations. It never holds oracle
predicates. The history holds every hypothesis tried so far with its validation loss and score, in
the order they were trained. A proposer should be a pure function of (context, history) where it
can, so that a resumed run (history loaded from a checkpoint) continues exactly where it stopped;
an empty list means "nothing more to propose".

Importing this module needs only numpy.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from unipred_pddl.data import ControllerSpec, Dataset, Trajectory
from unipred_pddl.logic import Predicate, PredicateKind, Type, TypeHierarchy

from ..effects import EffectHypothesis


@dataclass(frozen=True)
class ControllerStats:
    """How the demonstrations use one controller.

    ``change_fraction[positions]`` is the fraction of this controller's transitions in which at least
    one of the objects at argument ``positions`` (a sorted tuple) changed its observation (features,
    point set or crop); every non-empty subset of argument positions has an entry.
    ``others_change_fraction[type]`` is the fraction of transitions in which some object of that type
    that is *not* an argument changed.
    ``acted_fraction[positions]`` is the same fraction counting only the objects' own state, their
    features or point sets, not their crops: a crop is a view of the object's surroundings and
    changes whenever something enters it (an item put into a box changes the box's crop; the box is
    not acted on). Without crops the two are equal.
    """

    name: str
    transitions: int
    change_fraction: Mapping[tuple[int, ...], float]
    others_change_fraction: Mapping[str, float] = field(default_factory=dict)
    acted_fraction: Mapping[tuple[int, ...], float] = field(default_factory=dict)

    def changes(self, positions: Sequence[int], min_fraction: float = 0.0) -> bool:
        """Whether the objects at ``positions`` change in more than ``min_fraction`` of transitions."""
        key = tuple(sorted(set(positions)))
        return self.change_fraction.get(key, 0.0) > min_fraction


@dataclass(frozen=True)
class DatasetStats:
    """Data statistics a proposer may use (computed from demonstrations only)."""

    trajectories: int
    transitions: int
    controllers: Mapping[str, ControllerStats]
    objects_per_type: Mapping[str, float]  # mean count per trajectory
    # the most objects of a type one trajectory has (a type absent from some tasks is still there)
    max_objects_per_type: Mapping[str, int] = field(default_factory=dict)

    def at_most(self, type_name: str) -> int:
        return int(self.max_objects_per_type.get(type_name, math.ceil(self.objects_per_type.get(type_name, 0))))

    def to_json(self) -> dict[str, Any]:
        return {"trajectories": self.trajectories, "transitions": self.transitions,
                "objects_per_type": dict(self.objects_per_type),
                "controllers": {n: {"transitions": c.transitions,
                                    "change_fraction": {",".join(map(str, k)): v
                                                        for k, v in c.change_fraction.items()},
                                    "others_change_fraction": dict(c.others_change_fraction)}
                                for n, c in self.controllers.items()}}


@dataclass(frozen=True)
class ProposerContext:
    """Everything a proposer may look at."""

    types: tuple[Type, ...]
    controllers: tuple[ControllerSpec, ...]
    given_predicates: tuple[Predicate, ...]
    stats: DatasetStats
    domain: str = ""
    # the demonstrations themselves (given to the method): top-down proposers show a few in prompts
    # and read co-occurrence statistics off the ground controller sequences
    trajectories: tuple[Trajectory, ...] = field(default=(), compare=False, repr=False)
    # per trajectory, the given static predicates' true atoms ``(name, *objects)`` (static predicates
    # come with classifiers; empty when none were given)
    static_atoms: tuple[frozenset[tuple[str, ...]], ...] = field(default=(), compare=False, repr=False)

    @property
    def hierarchy(self) -> TypeHierarchy:
        return TypeHierarchy(self.types)

    @property
    def controller_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.controllers)

    def controller(self, name: str) -> ControllerSpec:
        for c in self.controllers:
            if c.name == name:
                return c
        raise KeyError(f"no controller {name}")


def _observation_changed(s0: Any, s1: Any, name: str, atol: float,
                         kinds: tuple[str, ...] = ("points", "crops")) -> bool:
    if not np.allclose(s0.features[name], s1.features[name], atol=atol):
        return True
    for kind in kinds:
        a, b = getattr(s0, kind).get(name), getattr(s1, kind).get(name)
        if (a is None) != (b is None):
            return True
        if a is not None and (a.shape != b.shape or not np.allclose(a, b, atol=atol)):
            return True
    return False


def dataset_stats(dataset: Dataset, atol: float = 1e-6) -> DatasetStats:
    """Per controller: how often which of its arguments (and which other objects) change."""
    per: dict[str, list[np.ndarray]] = {c.name: [] for c in dataset.controllers}
    acted: dict[str, list[np.ndarray]] = {c.name: [] for c in dataset.controllers}
    others: dict[str, dict[str, int]] = {c.name: {} for c in dataset.controllers}
    counts: dict[str, list[int]] = {}
    for tr in dataset.trajectories:
        for t in {o.type for o in tr.objects}:
            counts.setdefault(t, [])
        by_type: dict[str, int] = {}
        for o in tr.objects:
            by_type[o.type] = by_type.get(o.type, 0) + 1
        for t in counts:
            counts[t].append(by_type.get(t, 0))
        for s0, a, s1 in tr.transitions():
            per.setdefault(a.controller, [])
            acted.setdefault(a.controller, [])
            others.setdefault(a.controller, {})
            per[a.controller].append(np.array([_observation_changed(s0, s1, n, atol) for n in a.objects]))
            acted[a.controller].append(np.array([_observation_changed(s0, s1, n, atol, ("points",))
                                                 for n in a.objects]))
            seen: set[str] = set()
            for o in tr.objects:
                if o.name not in a.objects and o.type not in seen and _observation_changed(s0, s1, o.name, atol):
                    seen.add(o.type)
            for t in seen:
                others[a.controller][t] = others[a.controller].get(t, 0) + 1
    ctrl: dict[str, ControllerStats] = {}
    for name, rows in per.items():
        n = len(rows)
        k = len(rows[0]) if rows else len(dataset.controller(name).arg_types)
        mat = np.stack(rows) if rows else np.zeros((0, k), bool)
        own = np.stack(acted[name]) if rows else np.zeros((0, k), bool)
        frac: dict[tuple[int, ...], float] = {}
        own_frac: dict[tuple[int, ...], float] = {}
        for r in range(1, k + 1):
            for sub in itertools.combinations(range(k), r):
                frac[sub] = float(mat[:, list(sub)].any(axis=1).mean()) if n else 0.0
                own_frac[sub] = float(own[:, list(sub)].any(axis=1).mean()) if n else 0.0
        ctrl[name] = ControllerStats(name, n, frac, {t: c / n for t, c in sorted(others[name].items())}
                                     if n else {}, own_frac)
    return DatasetStats(len(dataset.trajectories), dataset.num_transitions, ctrl,
                        {t: float(np.mean(v)) for t, v in sorted(counts.items())},
                        {t: int(max(v)) for t, v in sorted(counts.items())})


def type_signatures(context: ProposerContext, max_arity: int) -> list[tuple[str, ...]]:
    """Every multiset of up to ``max_arity`` types that some controller acts on and that some
    demonstration has enough objects of (sorted type names, shortest first)."""
    hier = context.hierarchy
    present = [t for t, n in context.stats.objects_per_type.items() if n > 0]
    acted = sorted({t for t in present
                    if any(hier.is_subtype(t, a) for c in context.controllers for a in c.arg_types)})
    out = []
    for k in range(1, max_arity + 1):
        for combo in itertools.combinations_with_replacement(acted, k):
            if all(context.stats.at_most(t) >= combo.count(t) for t in set(combo)):
                out.append(combo)
    return out


def build_context(dataset: Dataset, given_predicates: Sequence[Predicate] = (),
                  given_classifiers: Mapping[str, Any] | None = None) -> ProposerContext:
    """The proposer context of a dataset (types, controllers, statistics) and the given predicates;
    with ``given_classifiers`` (name -> ``holds(state, objects)``) also the static atoms of every
    demonstration (grounded in its first state)."""
    static: tuple[frozenset[tuple[str, ...]], ...] = ()
    preds = [p for p in given_predicates if p.kind is PredicateKind.STATIC and p.name in (given_classifiers or {})]
    if preds:
        from ..operators import classifier_grounder

        firsts = [tr.states[0] for tr in dataset.trajectories]
        per: list[list[frozenset[tuple[str, ...]]]] = [[frozenset() for _ in firsts]]
        classifiers = given_classifiers or {}
        for p in preds:
            atoms = classifier_grounder(p, classifiers[p.name])(firsts)
            per.append([frozenset((p.name, *(o.name for o in a.objects)) for a in s) for s in atoms])
        static = tuple(frozenset().union(*(col[i] for col in per)) for i in range(len(firsts)))
    return ProposerContext(tuple(dataset.types), tuple(dataset.controllers), tuple(given_predicates),
                           dataset_stats(dataset), dataset.domain, tuple(dataset.trajectories), static)


# -- history --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class HistoryEntry:
    """One trained hypothesis: its validation loss, score in [0, 100], whether it was accepted."""

    hypothesis: EffectHypothesis
    val_loss: float
    score: float
    accepted: bool = False
    train_loss: float = float("nan")
    iteration: int = 0
    name: str = ""  # the predicate name when accepted

    def to_json(self) -> dict[str, Any]:
        return {"hypothesis": self.hypothesis.to_json(), "origin": self.hypothesis.origin,
                "val_loss": self.val_loss, "score": self.score, "accepted": self.accepted,
                "train_loss": self.train_loss, "iteration": self.iteration, "name": self.name}

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> HistoryEntry:
        return HistoryEntry(EffectHypothesis.from_json(d["hypothesis"], d.get("origin", "")),
                            float(d["val_loss"]), float(d["score"]), bool(d.get("accepted", False)),
                            float(d.get("train_loss", float("nan"))), int(d.get("iteration", 0)),
                            str(d.get("name", "")))


class History:
    """Every tried hypothesis in training order, indexed by its key for look-ups."""

    def __init__(self, entries: Sequence[HistoryEntry] = ()) -> None:
        self._entries: list[HistoryEntry] = []
        self._by_key: dict[str, HistoryEntry] = {}
        for e in entries:
            self.add(e)

    def add(self, entry: HistoryEntry) -> None:
        self._entries.append(entry)
        self._by_key[entry.hypothesis.key] = entry

    def __len__(self) -> int:
        return len(self._entries)

    def __iter__(self) -> Iterator[HistoryEntry]:
        return iter(self._entries)

    def __contains__(self, h: EffectHypothesis) -> bool:
        return h.key in self._by_key

    def get(self, h: EffectHypothesis) -> HistoryEntry | None:
        return self._by_key.get(h.key)

    @property
    def entries(self) -> tuple[HistoryEntry, ...]:
        return tuple(self._entries)

    @property
    def accepted(self) -> tuple[HistoryEntry, ...]:
        return tuple(e for e in self._entries if e.accepted)

    def to_json(self) -> list[dict[str, Any]]:
        return [e.to_json() for e in self._entries]

    @staticmethod
    def from_json(rows: Sequence[Mapping[str, Any]]) -> History:
        return History([HistoryEntry.from_json(r) for r in rows])


@runtime_checkable
class Proposer(Protocol):
    """Proposes effect hypotheses to train next (an empty list: nothing more to try)."""

    name: str

    def propose(self, context: ProposerContext, history: History) -> list[EffectHypothesis]: ...
