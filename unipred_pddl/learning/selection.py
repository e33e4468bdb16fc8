"""Derived-aware predicate selection (paper, Algorithm 1): hill climbing on J over basic + derived.

The search starts from the empty dynamic set with the basic pool as candidates and J* = ∞; each
round scores every candidate added to the current set, keeps the best one, and stops when the best
J is not below J* or is below ε (the paper's rule). Selecting a basic predicate adds its derived
forms (negation, ∀/∃ per argument with and without inner ¬) to the candidates.

``derived_aware=True`` (UniPred): derived candidates are axioms; operators are built from basic
predicates only (effects from their effect hypotheses), derived atoms come from the stratified
closure during search. ``derived_aware=False`` reproduces prior work for the ablation: a derived
candidate is treated like a basic one — grounded from its definition in the demonstrations, but in
the model a plain predicate that only operator effects change, with the effects the data supports
consistently (the STRIPS assumption); quantified concepts such as "no toy on the table" then have
no consistent effect and cannot be planned for.

Progress is logged under ``unipred.learning.selection`` (stage ``selection``): each scored candidate
as a debug tick ``progress=(scored, candidates of the round)``, each step with the predicate added,
its J and time, and why the search stopped.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from unipred_pddl.data import ControllerSpec
from unipred_pddl.logic import Predicate, PredicateKind, Type

from .derived_forms import DerivedForm, derived_forms, form_from_json
from .domain_builder import SymbolicModel, assemble
from .learned_predicate import LearnedPredicate
from .operators import AbstractDemos
from .score import ScoreConfig, ScoreResult, score_model

log = logging.getLogger("unipred.learning.selection")


@dataclass(frozen=True)
class SelectionConfig:
    derived_aware: bool = True  # derived candidates as axioms (False: the prior-work ablation)
    epsilon: float = 0.0  # stop once J_min < epsilon
    max_selected: int = 32  # stop after this many predicates
    # derived forms of the given goal predicates that are candidates from the start. Only "nothing
    # stands in this relation to x" (∀y ¬P): the clear/empty/free concepts ("clear" in Blocks is
    # "no block on it", over the given ``on``); the other forms of goal predicates ("every toy is
    # in the box") mostly restate the demonstrations' order and over-constrain the operators.
    given_forms: tuple[str, ...] = ("forall-not",)
    # ... and only of a given predicate the demonstrations both make true and make false somewhere
    # (``on`` in Blocks: stack and unstack). A goal predicate that only ever becomes true (a table
    # wiped clean, a reading taken) measures progress towards the goal; its forms as preconditions
    # would only restate the order in which the demonstrator reached the goal.
    given_forms_reversible_only: bool = True
    # an operator's precondition: lifted atoms true before at least this share of its demonstrated
    # steps (1.0 is the plain intersection rule; learned classifiers misground a state now and then)
    precondition_support: float = 0.98
    score: ScoreConfig = field(default_factory=ScoreConfig)  # the planning-based score J


@dataclass
class SelectionStep:
    step: int
    added: str
    J: float
    candidates: dict[str, float]
    seconds: float

    def to_json(self) -> dict[str, Any]:
        return {"step": self.step, "added": self.added, "J": self.J, "candidates": self.candidates,
                "seconds": self.seconds}


@dataclass
class SelectionResult:
    basic: list[str]
    derived: list[DerivedForm]
    J: float
    empty_J: float
    curve: list[SelectionStep]
    derived_aware: bool
    evaluations: int
    stopped_because: str
    last_round: dict[str, float] = field(default_factory=dict)  # scores of the round that stopped

    @property
    def selected(self) -> list[str]:
        return [*self.basic, *(d.name for d in self.derived)]

    def to_json(self) -> dict[str, Any]:
        return {"basic": self.basic, "derived": [d.to_json() for d in self.derived], "J": self.J,
                "empty_J": self.empty_J, "curve": [s.to_json() for s in self.curve],
                "derived_aware": self.derived_aware, "evaluations": self.evaluations,
                "stopped_because": self.stopped_because, "last_round": self.last_round}

    @staticmethod
    def from_json(d: Mapping[str, Any], bases: Sequence[Predicate]) -> SelectionResult:
        """What ``to_json`` wrote; ``bases`` are the predicates derived forms may be built on (the
        pool's and the given ones)."""
        return SelectionResult(list(d["basic"]), [form_from_json(f, bases) for f in d["derived"]], float(d["J"]),
                               float(d["empty_J"]),
                               [SelectionStep(int(c["step"]), str(c["added"]), float(c["J"]), dict(c["candidates"]),
                                              float(c["seconds"])) for c in d["curve"]],
                               bool(d["derived_aware"]), int(d["evaluations"]), str(d["stopped_because"]),
                               dict(d.get("last_round") or {}))


class Selector:
    """Algorithm 1 over a pool of basic candidates grounded in ``demos``."""

    def __init__(self, name: str, types: Sequence[Type], controllers: Sequence[ControllerSpec],
                 demos: AbstractDemos, given: Sequence[Predicate], pool: Sequence[LearnedPredicate],
                 config: SelectionConfig = SelectionConfig()) -> None:
        self.name = name
        self.types = tuple(types)
        self.controllers = tuple(controllers)
        self.demos = demos
        self.given = tuple(given)
        self.pool = {b.name: b for b in pool}
        self.config = config
        for n in [*self.pool, *(p.name for p in self.given)]:
            if not demos.has(n):
                raise KeyError(f"predicate {n} is not grounded in the demonstrations")
        self.evaluations = 0
        # Candidates are tried, and ties in J broken, in an order that depends on what a candidate
        # is (a basic predicate's signature and hypothesis digest; a derived form's base, form and
        # argument), not on its display name: renaming predicates never changes what is selected.
        self._base_key = {**{p.name: p.name for p in self.given},
                          **{b.name: b.hypothesis.default_name() for b in self.pool.values()}}
        self._keys: dict[str, str] = {n: self._base_key[n] for n in self.pool}

    def _add_form(self, f: DerivedForm, forms: dict[str, DerivedForm], candidates: list[str]) -> None:
        forms[f.name] = f
        candidates.append(f.name)
        base = self._base_key[f.base.name]
        if f.form == "not":
            self._keys[f.name] = f"{base}-not"
        else:
            quant, _, neg = f.form.partition("-")
            self._keys[f.name] = f"{base}-{quant}{f.argument}" + ("-not" if neg else "")

    def _order(self, name: str) -> str:
        return self._keys[name]

    def _reversible(self, name: str) -> bool:
        """Some demonstrated step makes an atom of ``name`` true and some step makes one false."""
        added = deleted = False
        for traj in self.demos.atoms[name]:
            for before, after in itertools.pairwise(traj):
                added = added or bool(after - before)
                deleted = deleted or bool(before - after)
                if added and deleted:
                    return True
        return False

    def _split(self, names: Sequence[str], forms: dict[str, DerivedForm]) -> tuple[list[LearnedPredicate],
                                                                                list[DerivedForm]]:
        return ([self.pool[n] for n in names if n in self.pool], [forms[n] for n in names if n in forms])

    def model(self, names: Sequence[str], forms: dict[str, DerivedForm]) -> SymbolicModel:
        basics, derived = self._split(names, forms)
        return assemble(self.name, self.types, self.controllers, self.demos, self.given, basics, derived,
                        self.config.derived_aware, self.config.precondition_support)

    def evaluate(self, names: Sequence[str], forms: dict[str, DerivedForm]) -> ScoreResult:
        self.evaluations += 1
        m = self.model(names, forms)
        return score_model(self.demos, m.domain, m.state_predicates, len(names), self.config.score)

    def run(self, progress: Callable[[int, str, float], None] | None = None) -> SelectionResult:
        cfg = self.config
        selected: list[str] = []
        forms: dict[str, DerivedForm] = {}
        candidates: list[str] = sorted(self.pool, key=self._order)
        if cfg.given_forms:
            for p in self.given:
                if p.kind is PredicateKind.STATIC:
                    continue
                if cfg.given_forms_reversible_only and not self._reversible(p.name):
                    log.info("no derived forms of %s: the demonstrations never make it false again", p.name,
                             extra={"stage": "selection"})
                    continue
                for f in derived_forms(p):
                    if f.form in cfg.given_forms and f.name not in self.pool and f.name not in forms:
                        self._add_form(f, forms, candidates)
            candidates.sort(key=self._order)
        best_j = math.inf
        empty_j = self.evaluate([], forms).J
        log.info("hill climbing over %d candidates (derived_aware=%s); J of the empty set %.4g", len(candidates),
                 cfg.derived_aware, empty_j, extra={"stage": "selection"})
        curve: list[SelectionStep] = []
        why = "no candidates left"
        last_round: dict[str, float] = {}
        step = 0
        while candidates and len(selected) < cfg.max_selected:
            t0 = time.perf_counter()
            scores: dict[str, float] = {}
            for i, c in enumerate(candidates):
                scores[c] = self.evaluate([*selected, c], forms).J
                log.debug("step %d: scored %s, J=%.4g", step + 1, c, scores[c],
                          extra={"stage": "selection", "progress": (i + 1, len(candidates))})
                if progress is not None:
                    progress(step, c, scores[c])
            # ties broken by the candidates' order (see __init__) for determinism
            psi_best = min(candidates, key=lambda c: (scores[c], self._order(c)))
            j_min = scores[psi_best]
            if j_min >= best_j:
                why = f"no candidate lowers J below {best_j:.4g}"
                last_round = scores
                break
            selected.append(psi_best)
            candidates.remove(psi_best)
            best_j = j_min
            step += 1
            curve.append(SelectionStep(step, psi_best, j_min, scores, time.perf_counter() - t0))
            log.info("step %d: added %s, J=%.4g (%d candidates scored, %.1f s)", step, psi_best, j_min, len(scores),
                     curve[-1].seconds, extra={"stage": "selection"})
            if psi_best in self.pool:
                for f in derived_forms(self.pool[psi_best].predicate):
                    if f.name not in forms and f.name not in self.pool:
                        self._add_form(f, forms, candidates)
                candidates.sort(key=self._order)
            if j_min < cfg.epsilon:
                why = f"J {j_min:.4g} below epsilon {cfg.epsilon:g}"
                break
        else:
            if len(selected) >= cfg.max_selected:
                why = f"reached max_selected={cfg.max_selected}"
        log.info("stopped: %s; selected %s (J=%.4g, %d evaluations)", why, ", ".join(selected) or "nothing", best_j,
                 self.evaluations, extra={"stage": "selection"})
        basics, derived = self._split(selected, forms)
        return SelectionResult([b.name for b in basics], derived, best_j, empty_j, curve,
                               cfg.derived_aware, self.evaluations, why, last_round)
