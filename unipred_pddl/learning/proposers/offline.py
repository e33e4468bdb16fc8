"""``offline``: the default top-down proposer when no LLM endpoint is configured.

It needs no network and no hand-written domain knowledge. It reads the partial domain's structure
(types and controller signatures), the demonstrations' ground controller sequences and which
objects' observations change at every step, and the loss feedback of the invention loop. In the
role the paper gives the LLM's PDDL completion, it derives effect hypotheses that are *consistent
with the demonstrations as symbol sequences*, ranks them by how well the data supports them, and
trains them best first, tier by tier, until the loss feedback says the remaining ones are not
worth training.

1. **Candidate effects.** An add or delete of ``ψ(args[map])`` under controller C is possible only
   if one of the mapped objects changes its observation in (almost) every transition of C (a
   classifier reads only its arguments' observations, so their atom cannot flip otherwise).
2. **Sequence consistency.** Along each demonstration every ground atom's adds and deletes must
   alternate (an add needs the atom false before, so two adds need a delete between them). A
   depth-first search assigns one option per controller and prunes a partial assignment as soon
   as two same-kind events of an atom have no unassigned controller touching that atom between
   them — exact, so no consistent hypothesis is lost.
   **Exclusive adds** (``effects``; the functional pattern ``at(robot, loc)``): where this check
   rejects a plain add of C — C adds an atom that is still true, typically ``sees(s, t1)`` again
   after ``sees(s, t2)`` with nothing in between touching ``sees(s, t1)`` — the search also tries
   that add made exclusive in one parameter j, whose other parameters' objects change under C:
   besides the add it *resets* (sets false, whatever the value before) every atom that differs from
   the added one only at j. Only then: an exclusive variant of an add the sequences accept would
   be one more training for a relation the plain add already explains. (The exactness above is
   for plain effects: resets of a later controller's exclusive add do not count as touches.)
3. **Interaction and equivalence.** A hypothesis whose effects split into two groups that never
   touch the same ground atom is the union of two independent predicates (both candidates
   themselves) and is dropped; ψ and ¬ψ are both kept by default (operators are built from
   basic predicates, so which form is basic matters to selection); argument
   orders are canonical. Of hypotheses whose events fall on atoms in exactly the same way, over
   nested types or types that differ in one (``held(b)`` / ``holding(r, b)`` when one robot does
   everything; ``on(t, tab)`` / ``on(r, t)``), one is kept (``_merge_equivalent``): fewest moving
   arguments, then fewest arguments a given static predicate pins, then more parameters — which
   objects a predicate is about decides which operators its derived forms can constrain.
4. **Screen.** Each hypothesis fixes the truth value of every atom it touches in every state of a
   demonstration (before its first event, between events, after the last). How far these labels
   are from a function of the atom's observations is measured without training anything: the
   smaller of the nearest-neighbour disagreement (over standardised features and, for objects with
   an RGB crop, an 8x8 grey thumbnail of it; the neighbour taken from another stretch of constant
   label) and the error of the best one-feature threshold — a statistic of how features and the
   hypothesised changes co-occur. Tiers are relative to the best candidate of the same signature.
5. **Feedback.** Each signature's candidates are ranked (screen tier, then the number of events
   they explain) and trained in chunks, all open signatures in the same round (the invention loop
   stacks each signature; chunks grow geometrically, since a stacked training costs little more
   for more hypotheses). A signature stays open while the lowest-ranked member of its
   last chunk was accepted; otherwise (``patience`` chunks) it is closed: the loss feedback says
   the ranking has passed the useful hypotheses. Candidates beyond the third screen tier
   (``max_tier``) are never trained.
   Exclusive-add candidates form a lane of their own per signature, ranked by fewest effects
   (then screen) and trained from ``exclusive_chunk`` (1) with the same feedback, whatever their
   screen: their atoms share objects and their truth is a relation between them (``sees(s, t)``:
   the satellite's heading points at the target), which the nearest-neighbour and one-feature
   statistics cannot see (measured on Satellites: the labels of ``move-to+!t`` agree with the
   true ``sees`` in every labelled state, and its screen is 0.39). The lane costs one training
   where the fewest-effect candidate is rejected, three where it is accepted.

The proposer is a pure function of (context, history), so a resumed run continues exactly.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..effects import ControllerEffect, EffectHypothesis, EffectKind, arg_maps
from .base import ControllerStats, DatasetStats, History, ProposerContext, _observation_changed, type_signatures

Option = tuple[EffectKind, tuple[int, ...], int | None]  # kind, arg_map, exclusive parameter
Event = tuple[int, int, tuple[str, ...], int]  # trajectory, step, atom, +1 add | -1 delete | 0 reset
RESET = 0  # an exclusive add's delete of another atom: false after, whatever it was before


@dataclass(frozen=True)
class OfflineConfig:
    max_arity: int = 2  # largest predicate arity proposed
    min_change_fraction: float = 0.95  # mapped objects must change in at least this share of C's steps
    first_tier: float = 0.01  # screen error of the first tier (relative to the best candidate)
    tier_width: float = 0.02  # candidates are ranked by tier, then by how many events they explain
    max_screen: float = 0.25  # never train candidates whose labels disagree more than this ...
    max_tier: int = 2  # ... or that lie beyond this tier (tier k > 0: within first_tier + k * tier_width of the best)
    chunk: int = 4  # candidates of one signature in its first round ...
    chunk_growth: int = 2  # ... growing by this factor per round (each round costs a stacked training)
    patience: int = 1  # chunks whose last member was rejected before a signature is closed
    max_batch: int = 256  # hypotheses trained in one stacked model at most
    screen_samples: int = 1000  # labelled states per screen (subsampled, seeded)
    require_interaction: bool = True  # mapped arguments must change together in some step
    merge_equivalent: bool = True  # of equivalent candidates over nested type multisets keep one ...
    merge_keep_larger: bool = True  # ... the one with more parameters (False: fewer)
    keep_negations: bool = True  # train psi and not psi: operators use basic predicates, so the form matters
    exclusive: bool = True  # try exclusive adds where the sequences reject the plain add
    exclusive_chunk: int = 1  # exclusive candidates of a signature in their first round (fewest effects first)
    max_nodes: int = 200_000  # depth-first search nodes per signature
    seed: int = 0  # the screen subsample (set from the run seed)

    def to_json(self) -> dict[str, Any]:
        from ..config_io import config_to_json

        out: dict[str, Any] = config_to_json(self)
        return out


@dataclass(frozen=True)
class Candidate:
    hypothesis: EffectHypothesis
    support: int  # effect events in the demonstrations
    screen: float  # nearest-neighbour label disagreement (0: labels are a function of features)
    labelled: int  # distinct labelled feature vectors behind the screen
    tier: int = 0
    partition: frozenset = frozenset()  # the events grouped by ground atom (see ``_partition``)
    pinned: int = 0  # arguments a given static predicate fixes from the others (see ``_pinned``)


class _Sequences:
    """Ground controller steps of the demonstrations with the objects that changed."""

    def __init__(self, context: ProposerContext) -> None:
        self.trajs = list(context.trajectories)
        self.hierarchy = context.hierarchy
        self._typed: dict[tuple[int, str], tuple[str, ...]] = {}
        self.steps: list[list[tuple[str, tuple[str, ...], frozenset[str]]]] = []
        for tr in self.trajs:
            seq = []
            for s0, a, s1 in tr.transitions():
                ch = frozenset(n for n in a.objects if _observation_changed(s0, s1, n, 1e-6))
                seq.append((a.controller, tuple(a.objects), ch))
            self.steps.append(seq)

    def objects_of(self, ti: int, type_name: str) -> tuple[str, ...]:
        key = (ti, type_name)
        got = self._typed.get(key)
        if got is None:
            got = tuple(o.name for o in self.trajs[ti].objects if self.hierarchy.is_subtype(o.type, type_name))
            self._typed[key] = got
        return got

    def siblings(self, ti: int, atom: tuple[str, ...], free: int, type_name: str) -> list[tuple[str, ...]]:
        """The atoms an exclusive add of ``atom`` in parameter ``free`` deletes (distinct objects)."""
        return [(*atom[:free], o, *atom[free + 1:]) for o in self.objects_of(ti, type_name) if o not in atom]


class OfflineProposer:
    name = "offline"

    def __init__(self, config: OfflineConfig = OfflineConfig()) -> None:
        self.config = config
        self._cache: tuple[int, list[Candidate]] | None = None
        self.stop_reason = ""

    # -- public ---------------------------------------------------------------------------------
    def candidates(self, context: ProposerContext) -> list[Candidate]:
        """Every ranked candidate (computed once per context)."""
        if self._cache is not None and self._cache[0] == id(context):
            return self._cache[1]
        if not context.trajectories:
            raise ValueError("the offline proposer reads the demonstrations: build the context with "
                             "build_context(dataset, ...)")
        seqs = _Sequences(context)
        rng = np.random.default_rng(self.config.seed)
        out: list[Candidate] = []
        for types in self._signatures(context):
            out += self._signature_candidates(context, seqs, types, rng)
        if self.config.merge_equivalent:
            out = _merge_equivalent(out, self.config.merge_keep_larger, context.stats)
        # tiers relative to the best candidate of the same signature: where a classifier has to read
        # images (Packing's regions) no candidate's labels are a clean function of the coarse
        # observation the screen sees, yet the best of them is still the one to train first
        best: dict[tuple[str, ...], float] = {}
        for c in out:
            best[c.hypothesis.types] = min(best.get(c.hypothesis.types, math.inf), c.screen)
        out = [Candidate(c.hypothesis, c.support, c.screen, c.labelled, self._tier(c.screen - best[c.hypothesis.types]),
                         c.partition, c.pinned) for c in out]
        out.sort(key=lambda c: (c.tier, -c.support, c.screen, c.hypothesis.key))
        self._cache = (id(context), out)
        return out

    def metrics(self) -> dict[str, Any]:
        n = len(self._cache[1]) if self._cache else 0
        return {"offline_candidates": n, "offline_stop_reason": self.stop_reason}

    def propose(self, context: ProposerContext, history: History) -> list[EffectHypothesis]:
        """Per signature, the next chunk of its ranked candidates while the signature stays open."""
        cands = self.candidates(context)
        accepted = {e.hypothesis.canonical().key for e in history.accepted}
        tried = {e.hypothesis.canonical().key for e in history}
        # one lane of ranked candidates per signature, and one for its exclusive-add candidates
        by_sig: dict[tuple[tuple[str, ...], bool], list[Candidate]] = {}
        for c in cands:
            if c.hypothesis.has_exclusive:
                by_sig.setdefault((c.hypothesis.types, True), []).append(c)
            elif c.screen <= self.config.max_screen and c.tier <= self.config.max_tier:
                by_sig.setdefault((c.hypothesis.types, False), []).append(c)
        for (_, excl), members in by_sig.items():
            if excl:
                members.sort(key=lambda c: (len(c.hypothesis.effects), c.screen, -c.support, c.hypothesis.key))
        out: list[EffectHypothesis] = []
        closed = 0
        for sig in sorted(by_sig, key=lambda t: (len(t[0]), t)):
            members = by_sig[sig]
            dry = 0
            start, size = 0, self.config.exclusive_chunk if sig[1] else self.config.chunk
            while start < len(members):
                chunk = members[start:start + size]
                start, size = start + size, size * self.config.chunk_growth
                todo = [c.hypothesis for c in chunk if c.hypothesis.key not in tried]
                if todo:
                    if dry < self.config.patience:
                        out += todo
                    else:
                        closed += 1
                    break
                # the ranking is best first: when even the chunk's lowest-ranked member was accepted
                # the next chunk may hold more; otherwise the ranking has passed the useful ones
                dry = 0 if chunk[-1].hypothesis.key in accepted else dry + 1
        if not out:
            self.stop_reason = (f"{closed} signature(s) closed by loss feedback, the others exhausted" if closed
                                else "every candidate was tried")
        return out[: self.config.max_batch]

    # -- construction ---------------------------------------------------------------------------
    def _tier(self, rel: float) -> int:
        if rel <= self.config.first_tier:
            return 0
        return 1 + math.floor((rel - self.config.first_tier) / self.config.tier_width)

    def _signatures(self, context: ProposerContext) -> list[tuple[str, ...]]:
        return type_signatures(context, self.config.max_arity)

    def _options(self, context: ProposerContext, types: tuple[str, ...]) -> dict[str, list[Option]]:
        out: dict[str, list[Option]] = {}
        for c in context.controllers:
            st = context.stats.controllers.get(c.name)
            if st is None or st.transitions == 0:
                continue
            opts: list[Option] = []
            excl: list[Option] = []
            for m in arg_maps(types, c, context.hierarchy):
                if st.change_fraction.get(tuple(sorted(set(m))), 0.0) >= self.config.min_change_fraction:
                    opts += [(EffectKind.ADD, m, None), (EffectKind.DELETE, m, None)]
                    if self.config.exclusive:
                        excl += [(EffectKind.ADD, m, j) for j in range(len(types))
                                 if self._exclusive_possible(st, types, m, j)]
            if opts:
                out[c.name] = opts + excl  # plain options first: an exclusive one is tried after its plain add
        return out

    def _exclusive_possible(self, st: Any, types: Sequence[str], m: Sequence[int], j: int) -> bool:
        """The atoms an exclusive add in parameter j resets share the objects at the other
        parameters: they must change under C (of a one-parameter predicate: objects of its type that
        are not arguments)."""
        rest = tuple(sorted({m[i] for i in range(len(m)) if i != j}))
        if rest:
            return st.change_fraction.get(rest, 0.0) >= self.config.min_change_fraction
        return st.others_change_fraction.get(types[j], 0.0) >= self.config.min_change_fraction

    def _signature_candidates(self, context: ProposerContext, seqs: _Sequences, types: tuple[str, ...],
                              rng: np.random.Generator) -> list[Candidate]:
        options = self._options(context, types)
        if not options:
            return []
        count = {c: sum(1 for s in seqs.steps for x in s if x[0] == c) for c in options}
        ctrls = sorted(options, key=lambda c: (-count[c], c))
        # events[c][o] = [(traj, step, atom, kind)] for option o of controller c (atoms whose objects
        # changed); main[c][o]: how many of them are the option's add / delete (not resets)
        events: dict[str, list[list[Event]]] = {}
        main: dict[str, list[int]] = {}
        touch: dict[str, dict[tuple[int, tuple[str, ...]], list[int]]] = {}
        for c in ctrls:
            per_opt = []
            n_main = []
            t_c: dict[tuple[int, tuple[str, ...]], list[int]] = {}
            for kind, m, excl in options[c]:
                ev: list[Event] = []
                n = 0
                for ti, seq in enumerate(seqs.steps):
                    for k, (name, args, ch) in enumerate(seq):
                        if name != c:
                            continue
                        atom = tuple(args[i] for i in m)
                        if ch.intersection(atom):
                            ev.append((ti, k, atom, int(kind)))
                            n += 1
                        if kind is EffectKind.ADD and excl is None:
                            t_c.setdefault((ti, atom), []).append(k)
                        if excl is not None and ch.intersection(atom[:excl] + atom[excl + 1:]):
                            # resets are not "touches" of a later controller: an exclusive add is
                            # a fallback, and counting its resets would let most plain conflicts pass
                            ev += [(ti, k, sib, RESET) for sib in seqs.siblings(ti, atom, excl, types[excl])]
                per_opt.append(ev)
                n_main.append(n)
            events[c] = per_opt
            main[c] = n_main
            touch[c] = t_c
        steps_of = count
        found: list[dict[str, Option]] = []
        nodes = 0

        def blocked(state: dict[tuple[int, tuple[str, ...]], list[tuple[int, int]]],
                    keys: set[tuple[int, tuple[str, ...]]], rest: Sequence[str]) -> bool:
            for key in keys:
                evs = state[key]
                for (i, a), (j, b) in itertools.pairwise(evs):
                    # b needs the value that a leaves the other way round: an add after an add, a
                    # delete after a delete or a reset (a reset itself needs nothing)
                    if b != RESET and (a > 0) == (b > 0) and \
                            not any(any(i < s < j for s in touch[r].get(key, ())) for r in rest):
                        return True
            return False

        def dfs(level: int, chosen: dict[str, Option],
                state: dict[tuple[int, tuple[str, ...]], list[tuple[int, int]]]) -> None:
            nonlocal nodes
            nodes += 1
            if nodes > self.config.max_nodes:
                return
            if level == len(ctrls):
                if chosen:
                    found.append(dict(chosen))
                return
            c = ctrls[level]
            rest = ctrls[level + 1:]
            dfs(level + 1, chosen, state)  # no effect under c
            rejected: set[tuple[EffectKind, tuple[int, ...]]] = set()  # plain adds the sequences reject here
            for oi, opt in enumerate(options[c]):
                if opt[2] is not None and (opt[0], opt[1]) not in rejected:
                    continue
                ev = events[c][oi]
                if main[c][oi] < steps_of[c] * self.config.min_change_fraction:
                    continue
                new = {k: list(v) for k, v in state.items()}
                keys: set[tuple[int, tuple[str, ...]]] = set()
                for ti, k, atom, kind in ev:
                    key = (ti, atom)
                    new.setdefault(key, []).append((k, kind))
                    keys.add(key)
                for key in keys:
                    new[key].sort()
                if blocked(new, keys, rest):
                    if opt[2] is None:
                        rejected.add((opt[0], opt[1]))
                    continue
                chosen[c] = opt
                dfs(level + 1, chosen, new)
                del chosen[c]

        dfs(0, {}, {})
        out: list[Candidate] = []
        seen: set[str] = set()
        for eff in found:
            h = EffectHypothesis(types, tuple(ControllerEffect(c, k, m, x) for c, (k, m, x) in eff.items()),
                                 origin="offline")
            if not self.config.keep_negations and not h.has_exclusive and _prefer_negation(h):
                h = h.negated()
            key = h.canonical().key
            if key in seen:
                continue
            seen.add(key)
            per_atom = _atom_events(h, seqs)
            if self.config.require_interaction and not _interacting(h, per_atom):
                continue
            support = _support(per_atom)
            err, n = self._screen(per_atom, seqs, rng)
            out.append(Candidate(h.canonical(), support, err, n, 0, _partition(per_atom),
                                 _pinned(per_atom, context.static_atoms)))
        return out

    def _screen(self, per_atom: Mapping[tuple[int, tuple[str, ...]], list[tuple[int, int, str]]], seqs: _Sequences,
                rng: np.random.Generator) -> tuple[float, int]:
        rows: list[np.ndarray] = []
        labels: list[int] = []
        group: list[int] = []
        segment = 0
        for (ti, atom), evs in per_atom.items():
            tr = seqs.trajs[ti]
            # before the first event: false before an add, true before a delete, unknown before a reset
            value: int | None = 0 if evs[0][1] > 0 else (1 if evs[0][1] < 0 else None)
            j = 0
            segment += 1
            for t, s in enumerate(tr.states):
                while j < len(evs) and evs[j][0] < t:  # event at step k sets the value of state k+1
                    value = 1 if evs[j][1] > 0 else 0
                    j += 1
                    segment += 1
                if value is None:
                    continue
                rows.append(np.concatenate([_observation_row(s, o) for o in atom]))
                labels.append(value)
                group.append(segment)
        if not rows:
            return 1.0, 0
        x = np.round(np.stack(rows), 6)
        y = np.asarray(labels)
        g = np.asarray(group)
        _, idx = np.unique(np.column_stack([x, g]), axis=0, return_index=True)
        x, y, g = x[idx], y[idx], g[idx]
        if len(y) > self.config.screen_samples:
            sel = np.sort(rng.choice(len(y), self.config.screen_samples, replace=False))
            x, y, g = x[sel], y[sel], g[sel]
        if len(np.unique(g)) < 2 or y.min() == y.max():
            return (0.0 if len(y) >= 2 else 1.0), len(y)
        sd = x.std(0)
        sd[sd < 1e-9] = 1.0
        z = (x - x.mean(0)) / sd
        sq = (z * z).sum(1)
        d = sq[:, None] + sq[None, :] - 2.0 * (z @ z.T)
        # the nearest neighbour from another segment (a stretch of one atom's history between two of
        # its events, where the label is constant by construction): labels must agree across
        # segments, within a demonstration and across demonstrations
        d[g[:, None] == g[None, :]] = np.inf
        np.fill_diagonal(d, np.inf)
        nn = d.argmin(1)
        return min(float((y[nn] != y).mean()), _stump_error(x, y)), len(y)


CROP_CELLS = 8  # a crop enters the screen as an 8x8 grey-level thumbnail


def _observation_row(state: Any, name: str) -> np.ndarray:
    """What a classifier could read of one object, for the screen: its features, and where the
    object has an RGB crop (image domains, where region widths or contents are not features) a
    coarse grey-level thumbnail of it."""
    feats = np.asarray(state.features[name], np.float64).ravel()
    crop = state.crops.get(name) if getattr(state, "crops", None) else None
    if crop is None:
        return feats
    grey = np.asarray(crop, np.float64).mean(axis=-1) / 255.0
    h, w = grey.shape[0] // CROP_CELLS * CROP_CELLS, grey.shape[1] // CROP_CELLS * CROP_CELLS
    thumb = grey[:h, :w].reshape(CROP_CELLS, h // CROP_CELLS, CROP_CELLS, w // CROP_CELLS).mean(axis=(1, 3))
    return np.concatenate([feats, thumb.ravel()])


def _stump_error(x: np.ndarray, y: np.ndarray) -> float:
    """Training error of the best one-feature threshold rule (either polarity): labels that one
    observed quantity (a flag, a height) separates, which the neighbour statistic over all
    standardised features can miss when that quantity is one of many."""
    n = len(y)
    best = 1.0
    for j in range(x.shape[1]):
        order = np.argsort(x[:, j], kind="stable")
        v, lab = x[order, j], y[order]
        ones_left = np.concatenate([[0], np.cumsum(lab)])  # positives among the first i
        i = np.arange(n + 1)
        cut = np.concatenate([[True], v[1:] != v[:-1], [True]])  # thresholds between distinct values
        # rule "1 above the cut": errors = positives left + negatives right
        err_hi = ones_left + ((n - i) - (ones_left[-1] - ones_left))
        err = np.minimum(err_hi, n - err_hi)[cut]
        best = min(best, float(err.min()) / n)
    return best


def _prefer_negation(h: EffectHypothesis) -> bool:
    """Keep the form with more adds (ties: the first effect is an add)."""
    adds = sum(1 for e in h.effects if e.kind is EffectKind.ADD)
    dels = len(h.effects) - adds
    return dels > adds or (dels == adds and h.effects[0].kind is EffectKind.DELETE)


def _atom_events(h: EffectHypothesis,
                 seqs: _Sequences) -> dict[tuple[int, tuple[str, ...]], list[tuple[int, int, str]]]:
    """(trajectory, atom) -> [(step, +1 | -1 | RESET, controller)] of the hypothesis' effects, in order."""
    out: dict[tuple[int, tuple[str, ...]], list[tuple[int, int, str]]] = {}
    by_ctrl = {e.controller: e for e in h.effects}
    for ti, seq in enumerate(seqs.steps):
        for k, (name, args, _) in enumerate(seq):
            e = by_ctrl.get(name)
            if e is not None:
                atom = tuple(args[i] for i in e.arg_map)
                out.setdefault((ti, atom), []).append((k, int(e.kind), name))
                if e.exclusive is not None:
                    for sib in seqs.siblings(ti, atom, e.exclusive, h.types[e.exclusive]):
                        out.setdefault((ti, sib), []).append((k, RESET, name))
    return out


def _support(per_atom: Mapping[Any, list[tuple[int, int, str]]]) -> int:
    """Effect events that change a value: adds, deletes, and resets of an atom an add made true."""
    n = 0
    for evs in per_atom.values():
        true = False
        for _, kind, _ in evs:
            if kind != RESET or true:
                n += 1
            true = kind > 0
    return n


def _interacting(h: EffectHypothesis, per_atom: Mapping[Any, list[tuple[int, int, str]]]) -> bool:
    """Whether the effects' controllers are connected through atoms that get events from several."""
    ctrls = [e.controller for e in h.effects]
    parent = {c: c for c in ctrls}

    def find(c: str) -> str:
        while parent[c] != c:
            parent[c] = parent[parent[c]]
            c = parent[c]
        return c

    for evs in per_atom.values():
        names = sorted({n for _, _, n in evs})
        for n in names[1:]:
            parent[find(n)] = find(names[0])
    return len({find(c) for c in ctrls}) == 1


def _pinned(per_atom: Mapping[tuple[int, tuple[str, ...]], Any],
            static: Sequence[frozenset[tuple[str, ...]]]) -> int:
    """How many of the atoms' argument positions a given static predicate pins: in every event's
    atom, the object there is the only one a static atom relates to another argument of the atom
    (``calibrated(s, t)`` where ``t`` is always ``s``'s calibration target)."""
    if not static or not per_atom:
        return 0
    arity = len(next(iter(per_atom))[1])
    count = 0
    for k in range(arity):
        ok = True
        for ti, atom in per_atom:
            others = set(atom[:k] + atom[k + 1:])
            found = False
            for st in static[ti]:
                name, objs = st[0], st[1:]
                if atom[k] not in objs or not others.intersection(objs):
                    continue
                pos = objs.index(atom[k])
                rivals = [x for x in static[ti] if x[0] == name and len(x) == len(st)
                          and all(x[1 + i] == objs[i] for i in range(len(objs)) if i != pos)]
                if len(rivals) == 1:
                    found = True
                    break
            if not found:
                ok = False
                break
        count += ok
    return count


def _partition(per_atom: Mapping[tuple[int, tuple[str, ...]], list[tuple[int, int, str]]]) -> frozenset:
    """The hypothesis' events as a set of per-atom event sets (atom names left out)."""
    return frozenset((ti, frozenset((k, kind) for k, kind, _ in evs)) for (ti, _), evs in per_atom.items())


def _merge_equivalent(cands: Sequence[Candidate], keep_larger: bool = True,
                      stats: DatasetStats | None = None) -> list[Candidate]:
    """Of candidates whose events fall on atoms in exactly the same way (``held(b)`` and
    ``holding(r, b)`` when one robot does everything; ``on(t, tab)`` and ``on(r, t)`` from
    ``pick-toy-from-table(r, t, tab)``), over types where one is a sub-multiset of the other or
    the two differ in one type, keep the best: the extra parameters carry no information in the
    demonstrations, but which objects a predicate is about decides where its derived forms can
    become preconditions (the intersection rule lifts only atoms over an operator's arguments).

    With ``stats``: fewest *moving* arguments first (summed over its effects, how often the
    controller acts on each mapped argument: its features or point set change, not only its
    crop), then more parameters; a candidate none of whose arguments is acted on never replaces
    another (only its crop shows the change: "something was put into this box" does not replace
    "this item is in that box"). A relation to an object the
    controller leaves alone is kept (``on(t, tab)``: "no toy on ``?tab``" is then about the table,
    not a nullary fact every operator the demonstrations ran with an empty table would require),
    while the acting object is left out (``held(b)``, not ``holding(r, b)``: a robot argument adds
    nothing the robot's own predicates do not say, only noise for the classifier). Without
    ``stats``: more parameters first (``keep_larger``) or fewer. Before the size, fewer *pinned*
    arguments (ones a given static predicate fixes from the others, ``calibrated(s, t)`` with ``t``
    the calibration target of ``s``): the static predicate already says which object it is, and the
    classifier would have to re-learn that relation from features."""
    by_part: dict[frozenset, list[Candidate]] = {}
    for c in cands:
        by_part.setdefault(c.partition, []).append(c)

    def diff(a: tuple[str, ...], b: tuple[str, ...]) -> tuple[int, int]:
        rest = list(b)
        extra = 0
        for t in a:
            if t in rest:
                rest.remove(t)
            else:
                extra += 1
        return extra, len(rest)

    def comparable(a: Candidate, b: Candidate) -> bool:
        x, y = diff(a.hypothesis.types, b.hypothesis.types)
        return min(x, y) == 0 or (x, y) == (1, 1)

    def moving(c: Candidate) -> float:
        if stats is None:
            return 0.0
        return round(sum(_acted(stats.controllers[e.controller], i)
                         for e in c.hypothesis.effects if e.controller in stats.controllers for i in e.arg_map), 9)

    def rank(c: Candidate) -> tuple[float, int, int]:
        return moving(c), c.pinned, (-c.hypothesis.arity if keep_larger else c.hypothesis.arity)

    # a candidate none of whose arguments the controllers act on (only their crops change: a box
    # an item was put into) is kept beside the others but never replaces them: its classifier can
    # read the change only from the image, theirs from the acting object's own state
    return [c for c in cands if not any(p is not c and comparable(p, c) and rank(p) < rank(c) and moving(p) > 0
                                        for p in by_part[c.partition])]


def _acted(st: ControllerStats, position: int) -> float:
    """How often the controller acts on its argument at ``position`` (its features or point set
    change; see ``ControllerStats.acted_fraction``)."""
    if st.acted_fraction:
        return st.acted_fraction.get((position,), 0.0)
    return st.change_fraction.get((position,), 0.0)


def make_proposer(options: Mapping[str, Any] | None = None) -> OfflineProposer:
    """``invention.make_proposer('offline', options)``: options are ``OfflineConfig`` fields."""
    return OfflineProposer(OfflineConfig(**dict(options or {})))
