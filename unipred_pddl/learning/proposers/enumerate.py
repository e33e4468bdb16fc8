"""``enumerate``: bottom-up tree expansion over effect vectors guided by the loss (the IVNTR baseline).

For every predicate signature (parameter types, up to ``max_arity``), each controller has options:
no effect, or add / delete under each injective mapping of the predicate's parameters to its
type-compatible arguments, and (``exclusive=True``) each add made exclusive in one parameter
(``effects``: it also deletes the atoms that differ from the added one only there). Data prune: an
effect is impossible when none of the mapped objects ever changes its observation under that
controller (a classifier reads only its arguments, so their atom cannot change either); an
exclusive add in parameter j also needs the objects at the other parameters to change (they are
all the deleted atoms share; of a one-parameter predicate, objects that are not arguments);
controllers left with the single option "no effect" are *fixed*.

The remaining (*branching*) controllers are assigned one per tree level. A node with the first i
branching controllers assigned is the partial hypothesis whose scope is the fixed controllers plus
those i; its loss is computed on their transitions only. Any classifier consistent with a complete
effect vector is consistent with each of its prefixes, so a prefix whose validation loss exceeds
``expand_threshold`` is pruned with its whole subtree; nodes with no effect yet are satisfied by a
constant classifier and expand without training. Leaves (every controller assigned) are complete
hypotheses — the invention loop accepts those below its threshold. Among the nodes ready to train,
the proposer returns those whose parent had the lowest loss first (best-first), from one signature
per call so they train as one stacked model.

The proposer keeps no state: the tree is re-derived from the history on every call, so a resumed
run continues exactly where it stopped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..effects import ControllerEffect, EffectHypothesis, EffectKind, arg_maps
from .base import ControllerStats, History, HistoryEntry, ProposerContext, type_signatures

Choice = tuple[EffectKind, tuple[int, ...], int | None] | None  # kind, arg_map, exclusive


@dataclass(frozen=True)
class EnumerateConfig:
    max_arity: int = 2  # largest predicate arity enumerated
    expand_threshold: float = 0.02  # prune partial hypotheses whose validation loss is above this
    batch_size: int = 64  # hypotheses per proposal (trained as one stacked model)
    min_change_fraction: float = 0.0  # prune an effect when its objects change in no more than this
    dedupe_negations: bool = False  # keep only one of ψ / ¬ψ (the one whose first effect is an add)
    signatures: tuple[tuple[str, ...], ...] | None = None  # restrict to these (default: all)
    exclusive: bool = True  # also offer exclusive adds (the functional-predicate pattern)


@dataclass(frozen=True)
class _Signature:
    types: tuple[str, ...]
    fixed: tuple[str, ...]
    branching: tuple[str, ...]
    options: tuple[tuple[Choice, ...], ...]  # per branching controller; options[i][0] is None


class EnumerateProposer:
    name = "enumerate"

    def __init__(self, config: EnumerateConfig = EnumerateConfig()) -> None:
        self.config = config

    # -- the search space -----------------------------------------------------------------------
    def signatures(self, context: ProposerContext) -> list[_Signature]:
        hier = context.hierarchy
        if self.config.signatures is not None:
            cands = [tuple(s) for s in self.config.signatures]
        else:
            cands = type_signatures(context, self.config.max_arity)
        out = []
        for types in cands:
            fixed, branching, options = [], [], []
            for c in context.controllers:
                st = context.stats.controllers.get(c.name)
                opts: list[Choice] = [None]
                for m in arg_maps(types, c, hier):
                    if st is None or not st.changes(m, self.config.min_change_fraction):
                        continue
                    opts += [(EffectKind.ADD, m, None), (EffectKind.DELETE, m, None)]
                    if self.config.exclusive:
                        opts += [(EffectKind.ADD, m, j) for j in range(len(types))
                                 if self._exclusive_possible(st, types, m, j)]
                if len(opts) == 1:
                    fixed.append(c.name)
                else:
                    branching.append(c.name)
                    options.append(tuple(opts))
            if branching:
                out.append(_Signature(types, tuple(fixed), tuple(branching), tuple(options)))
        return out

    def _exclusive_possible(self, st: ControllerStats, types: Sequence[str], m: Sequence[int], j: int) -> bool:
        """Can the atoms an exclusive add in parameter j deletes change at all? They share the
        objects at the other parameters, which must change; of a one-parameter predicate they are
        other objects of its type, which must change while not being arguments."""
        rest = [m[i] for i in range(len(m)) if i != j]
        if rest:
            return st.changes(rest, self.config.min_change_fraction)
        return st.others_change_fraction.get(types[j], 0.0) > self.config.min_change_fraction

    @staticmethod
    def hypothesis(sig: _Signature, prefix: Sequence[Choice]) -> EffectHypothesis:
        effects = tuple(ControllerEffect(c, ch[0], ch[1], ch[2])
                        for c, ch in zip(sig.branching, prefix, strict=False) if ch is not None)
        complete = len(prefix) == len(sig.branching)
        scope = None if complete else (*sig.fixed, *sig.branching[:len(prefix)])
        return EffectHypothesis(sig.types, effects, scope, origin="enumerate")

    def tree_size(self, context: ProposerContext) -> int:
        """Number of complete effect vectors without loss pruning (for reports)."""
        return sum(math.prod(len(o) for o in s.options) - 1 for s in self.signatures(context))

    # -- proposing ----------------------------------------------------------------------------
    def propose(self, context: ProposerContext, history: History) -> list[EffectHypothesis]:
        canon: dict[str, HistoryEntry] = {}
        for e in history:
            canon.setdefault(e.hypothesis.canonical().key, e)
        ready: list[tuple[float, int, int, EffectHypothesis]] = []  # (parent loss, sig, order, hyp)
        seen: set[str] = set()
        order = 0
        for si, sig in enumerate(self.signatures(context)):
            stack: list[tuple[tuple[Choice, ...], float]] = [((), 0.0)]
            while stack:
                prefix, loss = stack.pop()
                if len(prefix) == len(sig.branching):
                    continue
                for ch in sig.options[len(prefix)]:
                    child = (*prefix, ch)
                    if (self.config.dedupe_negations and ch is not None and ch[0] is EffectKind.DELETE
                            and all(c is None for c in prefix)):
                        continue
                    h = self.hypothesis(sig, child)
                    if h.is_trivial:
                        stack.append((child, 0.0))
                        continue
                    key = h.canonical().key
                    got = canon.get(key)
                    if got is not None:
                        if got.val_loss <= self.config.expand_threshold:
                            stack.append((child, got.val_loss))
                        continue
                    if key in seen:
                        continue
                    seen.add(key)
                    ready.append((loss, si, order, h))
                    order += 1
        if not ready:
            return []
        ready.sort(key=lambda r: (r[0], r[1], r[2]))
        best_sig = ready[0][1]
        return [r[3] for r in ready if r[1] == best_sig][: self.config.batch_size]
