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

Given goal predicates may be *defined* by derived forms (``SelectionConfig.define_given``): a goal
that quantifies over the world, such as a 0-ary "every lamp is lit", has no operator effect the data
supports consistently (only the last switch makes it true), so no model of basic predicates alone
reaches it. When the given classifier of such a predicate G agrees with a derived form D of a basic
predicate in the evaluated set on the demonstration states (balanced agreement, the mean of the
agreement on G's true and on G's false atoms, at least ``define_given_agreement``; G true and
false somewhere; D's parameters, after its quantified argument is removed, of G's types by
position), the model of that set defines G := D as a ``:derived`` predicate, so the planners reach
G through D's basic atoms. It is part of the model every candidate set is scored with, so the basic
predicate that explains the goal lowers J and is selected. A given predicate whose demonstrated
changes are all explained by consistent operator effects (Table Clean's ``clean``, Blocks' ``on``)
keeps those effects and is never defined.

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

from .derived_forms import DerivedForm, derived_forms, form_from_json, form_name
from .domain_builder import SymbolicModel, assemble
from .learned_predicate import LearnedPredicate
from .operators import AbstractDemos, learn_operators
from .score import ScoreConfig, ScoreResult, score_model

log = logging.getLogger("unipred.learning.selection")


@dataclass(frozen=True)
class SelectionConfig:
    derived_aware: bool = True  # derived candidates as axioms (False: the prior-work ablation)
    epsilon: float = 0.0  # stop once J_min < epsilon
    # stop once the best candidate lowers J by less than this: a predicate that barely changes the
    # score only restates the demonstrations (Satellites: "pointed at it since the last move, until
    # calibrated", gain 0.04, true of every demonstration but not of a calibrated satellite flown
    # back to its calibration target, which no demonstration does; held-out tasks 28 -> 49 of 50)
    min_gain: float = 0.05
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
    # with probes in the dataset (``Dataset.probes``, ``DataConfig.probes``): the final operators
    # drop a precondition that at least this many tries which had the operator's effects show
    # unneeded (``operators.learn_operators``); 0 ignores the probes. Selection itself never
    # reads the probes: with them, the operators built while scoring candidates changed which
    # predicates were selected (Satellites seed 1: a set without "chemical X applied", 20 % test)
    probe_evidence: int = 2
    # ... and that was false before at least this share of those tries (a learned classifier
    # misreads the states tries reach more often than the demonstrated ones; chosen on validation
    # seed 7: misreads of a needed one reached 23 %, an unneeded one 60 %)
    probe_share: float = 0.5
    # define a given goal predicate by an agreeing derived form of the selected basics (module
    # docstring): without it a goal that quantifies over the world is never reached. Derived-aware
    # only (a definition is an axiom); False keeps every given predicate a plain one.
    define_given: bool = True
    # the balanced agreement (mean of the rates on the given predicate's true and false atoms) a
    # form needs on the demonstration states to define it; below 1 because the classifiers of
    # learned predicates misground a state now and then
    define_given_agreement: float = 0.99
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
    # given predicates defined by derived forms of the selected basics (``DerivedForm.defines``)
    definitions: list[DerivedForm] = field(default_factory=list)

    @property
    def selected(self) -> list[str]:
        return [*self.basic, *(d.name for d in self.derived)]

    def to_json(self) -> dict[str, Any]:
        return {"basic": self.basic, "derived": [d.to_json() for d in self.derived], "J": self.J,
                "empty_J": self.empty_J, "curve": [s.to_json() for s in self.curve],
                "derived_aware": self.derived_aware, "evaluations": self.evaluations,
                "stopped_because": self.stopped_because, "last_round": self.last_round,
                "definitions": [d.to_json() for d in self.definitions]}

    @staticmethod
    def from_json(d: Mapping[str, Any], bases: Sequence[Predicate]) -> SelectionResult:
        """What ``to_json`` wrote; ``bases`` are the predicates derived forms may be built on (the
        pool's and the given ones)."""
        return SelectionResult(list(d["basic"]), [form_from_json(f, bases) for f in d["derived"]], float(d["J"]),
                               float(d["empty_J"]),
                               [SelectionStep(int(c["step"]), str(c["added"]), float(c["J"]), dict(c["candidates"]),
                                              float(c["seconds"])) for c in d["curve"]],
                               bool(d["derived_aware"]), int(d["evaluations"]), str(d["stopped_because"]),
                               dict(d.get("last_round") or {}),
                               [form_from_json(f, bases) for f in d.get("definitions") or ()])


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
        self._definable: list[Predicate] | None = None  # given predicates a form may define
        self._direct: dict[str, list[str]] = {}  # ... and the operators with plain effects on them
        self._agree: dict[tuple[str, str, str, int | None], float] = {}  # balanced agreement per form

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

    def _n_tuples(self, pred: Predicate, traj: int) -> int:
        """How many atoms ``pred`` has in a state of trajectory ``traj``: typed tuples of distinct
        objects, as the given classifiers are grounded (``operators.classifier_grounder``)."""
        objs = self.demos.tasks[traj].objects
        pools = [[o for o in objs if any(t in o.types for t in v.types)] for v in pred.parameters]
        return sum(len(set(c)) == len(c) for c in itertools.product(*pools))

    def _true_and_false(self, pred: Predicate) -> bool:
        """Some demonstration state has a true atom of ``pred`` and some state a false one."""
        true = false = False
        for i, traj in enumerate(self.demos.atoms[pred.name]):
            n = self._n_tuples(pred, i)
            true = true or any(traj)
            false = false or any(len(s) < n for s in traj)
        return true and false

    def _unexplained(self, pred: Predicate) -> tuple[bool, list[str]]:
        """Whether some demonstrated change of ``pred`` is not what the consistent plain effects
        (the intersection rule over the data) predict, and the operators that have such effects."""
        ops = {o.name: o for o in learn_operators(self.controllers, self.demos, [pred.name], {}, [pred.name])}
        direct = sorted(n for n, o in ops.items() if o.effects)
        for i, task in enumerate(self.demos.tasks):
            traj = self.demos.atoms[pred.name][i]
            for t, (cname, objs) in enumerate(task.steps):
                before, after = {a.key for a in traj[t]}, {a.key for a in traj[t + 1]}
                add: set[tuple[str, ...]] = set()
                delete: set[tuple[str, ...]] = set()
                op = ops.get(cname)
                if op is not None:
                    binding = {v.name: o for v, o in zip(op.parameters, objs, strict=True)}
                    for e in op.effects:
                        if e.variables:
                            continue
                        add |= {(a.predicate.name, *(binding[x.name] for x in a.terms)) for a in e.add}
                        delete |= {(a.predicate.name, *(binding[x.name] for x in a.terms)) for a in e.delete}
                if after != (before - delete) | add:
                    return True, direct
        return False, direct

    def _definable_given(self) -> list[Predicate]:
        """The given predicates a derived form may define: dynamic, true and false somewhere in the
        demonstrations, and with a demonstrated change that no consistent plain effect explains (a
        predicate a controller changes directly keeps its effects)."""
        if self._definable is not None:
            return self._definable
        out: list[Predicate] = []
        if self.config.derived_aware and self.config.define_given:
            for p in self.given:
                if p.kind is PredicateKind.STATIC:
                    continue
                if not self._true_and_false(p):
                    log.info("%s is not defined by a derived form: it is never both true and false in the "
                             "demonstrations", p.name, extra={"stage": "selection"})
                    continue
                unexplained, direct = self._unexplained(p)
                if not unexplained:
                    log.info("%s keeps its plain effects (%s): they explain every demonstrated change", p.name,
                             ", ".join(direct) or "none", extra={"stage": "selection"})
                    continue
                self._direct[p.name] = direct
                out.append(p)
        self._definable = out
        return out

    def _agreement(self, given: Predicate, form: DerivedForm) -> float:
        """Balanced agreement of ``given``'s classifier atoms and the definition ``form`` of it over
        every demonstration state: the mean of the share of ``given``'s true atoms the form makes
        true and the share of its false atoms the form leaves false (0 when one kind is absent)."""
        pos = pos_ok = neg = neg_ok = 0
        for i, traj in enumerate(self.demos.atoms[given.name]):
            n = self._n_tuples(given, i)
            universe = self.demos.universes[i]
            base = self.demos.atoms[form.base.name][i]
            for t, atoms in enumerate(traj):
                truth = {a.key for a in atoms}
                got = {a.key for a in form.atoms(base[t], universe) if len(set(a.objects)) == len(a.objects)}
                pos += len(truth)
                pos_ok += len(truth & got)
                neg += n - len(truth)
                neg_ok += n - len(truth | got)
        return 0.0 if not pos or not neg else (pos_ok / pos + neg_ok / neg) / 2

    def definitions(self, names: Sequence[str]) -> list[DerivedForm]:
        """The definitions of given predicates that the basic predicates among ``names`` support:
        per definable given predicate, the form with the highest balanced agreement at or above
        ``define_given_agreement`` (ties by the candidates' order)."""
        if not (self.config.derived_aware and self.config.define_given):
            return []
        basics = sorted((n for n in names if n in self.pool), key=self._order)
        out: list[DerivedForm] = []
        for g in self._definable_given():
            best: tuple[float, DerivedForm] | None = None
            for b in basics:
                for f in derived_forms(self.pool[b].predicate):
                    if tuple(v.types for v in f.predicate.parameters) != g.types:
                        continue
                    key = (g.name, b, f.form, f.argument)
                    d = f.defining(g)
                    if key not in self._agree:
                        self._agree[key] = self._agreement(g, d)
                    if self._agree[key] >= self.config.define_given_agreement and (
                            best is None or self._agree[key] > best[0]):
                        best = (self._agree[key], d)
            if best is not None:
                out.append(best[1])
        return out

    def _split(self, names: Sequence[str], forms: dict[str, DerivedForm]) -> tuple[list[LearnedPredicate],
                                                                                list[DerivedForm]]:
        return ([self.pool[n] for n in names if n in self.pool], [forms[n] for n in names if n in forms])

    def model(self, names: Sequence[str], forms: dict[str, DerivedForm]) -> SymbolicModel:
        basics, derived = self._split(names, forms)
        return assemble(self.name, self.types, self.controllers, self.demos, self.given, basics, derived,
                        self.config.derived_aware, self.config.precondition_support, self.definitions(names))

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
            if j_min >= best_j - cfg.min_gain:
                why = (f"no candidate lowers J below {best_j:.4g}" if j_min >= best_j else
                       f"no candidate lowers J by {cfg.min_gain:g} (best {j_min:.4g} from {best_j:.4g})")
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
        defs = self.definitions(selected)
        for d in defs:
            dropped = self._direct.get(d.name) or []
            log.info("%s defined as %s (balanced agreement %.4f on the demonstrations)%s", d.name,
                     form_name(d.base, d.form, d.argument), self._agree[(d.name, d.base.name, d.form, d.argument)],
                     f"; its plain effects in {', '.join(dropped)} are dropped (a derived predicate is in no "
                     "effect)" if dropped else "", extra={"stage": "selection"})
        return SelectionResult([b.name for b in basics], derived, best_j, empty_j, curve,
                               cfg.derived_aware, self.evaluations, why, last_round, defs)
