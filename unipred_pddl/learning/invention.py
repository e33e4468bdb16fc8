"""Predicate invention: propose → train (stacked) → validation loss → score → feedback, repeated.

``invent_predicates`` runs the loop until ``target`` complete hypotheses are accepted (validation
loss below ``accept_threshold``), the proposer has nothing more, or an iteration / training cap is
hit. It returns the basic predicate pool: per accepted hypothesis a core ``Predicate(kind=BASIC)``,
its trained ``LearnedClassifier``, the hypothesis and its losses — plus the full history and the
metrics ``classifier_trainings`` and ``tau_predinv_s``.

With a checkpoint folder the loop saves after every iteration (JSON history + one state dict per
accepted classifier, written atomically) and a restarted call resumes from it: the proposer gets
the stored history, so nothing trained before is trained again.

Learning reads only the dataset, the types, the controllers and the given predicates.

Progress is logged under ``unipred.learning.invention`` (stage ``invention``): before each training
the hypotheses being trained, after it the trainings done and accepted, as ticks
``progress=(trainings done, planned)``. ``planned`` is ``max_trainings`` when set, else what the
proposer's optional ``planned_trainings()`` says it will propose in all, else unknown (None).
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from itertools import permutations
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from unipred_pddl.data import Dataset, GivenClassifier, State
from unipred_pddl.logic import Predicate

from .classifiers import LearnedClassifier, TrainConfig, Trainer, TrainResult, train_hypotheses
from .config_io import config_to_json
from .effects import EffectHypothesis
from .encoders import IMAGE_KINDS, EncoderConfig, auto_encoders, image_encoder_config
from .grounding_index import DatasetIndex
from .learned_predicate import LearnedPredicate, PredicateFolderError, load_predicates, save_predicates
from .loss import score_from_loss
from .naming import learned_predicate_names
from .proposers.base import History, HistoryEntry, Proposer, ProposerContext, build_context

if TYPE_CHECKING:
    from unipred_pddl.data import GivenDomain

    from .config import LearnConfig

log = logging.getLogger("unipred.learning.invention")
CHECKPOINT = "invention.json"
POOL_FOLDER = "classifiers"


@dataclass(frozen=True)
class InventionConfig:
    accept_threshold: float = 0.005  # the paper's threshold on the validation loss
    target: int | None = None  # stop once this many are accepted (None: until the proposer is done)
    max_iterations: int = 10_000  # propose/train rounds at most
    max_trainings: int | None = None  # classifier trainings at most (None: no cap)
    train: TrainConfig = field(default_factory=TrainConfig)  # classifier training
    score_best: float = 5e-4  # validation loss that scores 100
    score_worst: float = 1.0  # validation loss that scores 0
    # skip an accepted hypothesis whose classifier gives the same truth values as a pool member of the
    # same signature on the dataset's states (and, with dedupe_negations, the opposite ones)
    dedupe_equivalent: bool = True
    dedupe_negations: bool = False
    dedupe_agreement: float = 0.995
    dedupe_states: int = 400
    # skip an accepted hypothesis whose truth values on the dataset's states are those of a given
    # (goal/static) predicate or its negation on some of its arguments (e.g. "not clean(?tab)" with an
    # irrelevant robot argument): it adds nothing the given predicate does not, and selection would
    # otherwise happily re-learn a given concept with data-fitted (over-specific) effects.
    # ``given_agreement`` is the balanced agreement (mean of the rates on the given's true and false
    # atoms) so sparse predicates cannot match by both being mostly false.
    dedupe_given: bool = True
    given_agreement: float = 0.99
    # per-type encoders chosen from the data (pointnet for a type whose objects carry point sets, the
    # image encoder for one with crops, vector otherwise) unless train.encoders names the type
    auto_encoders: bool = True
    # the encoder of types with crops under auto_encoders: builtin (the shipped frozen encoder),
    # builtin:PATH (weights of `unipred pretrain-encoder`), cnn (trained per classifier) or dino:PATH
    image_encoder: str = "builtin"
    # a predicate with a single positioned argument is trained first without that argument's
    # absolute x, y, and again with them only when it is rejected so: where an object stands is
    # read only where the data needs it (a height above a fixed table), never where a flag or a
    # shape already explains the effects — such a classifier keeps its truth when the scene moves
    positions_when_needed: bool = True
    # in a relation, a type whose crops the image encoder embeds is first read from its named
    # features alone (pose, flags), and with the image features only for hypotheses rejected so: a
    # relation the poses already decide (an item left of its box's divider) is not learned from 600
    # image features and ~50 demonstrations, which it would fit and not generalise (Packing, 50
    # demonstrations: validation loss 0.76 with the crops' features, 2e-4 without). A predicate
    # over one such object reads its crop from the start (``_rungs_for``)
    features_first: bool = True
    # a rejected hypothesis that fits its training transitions (train loss below accept_threshold)
    # but misses the held-out ones by less than retry_band x accept_threshold is trained once more,
    # from the same initial weights, with Adam weight decay retry_weight_decay (0: no retry). A
    # near miss of that kind is overfitting — a decision boundary drawn tight around the training
    # positives (Satellites' exclusive sees, 500 demonstrations, seeds 0-2: validation losses
    # 0.0027 / 0.014 / 0.022 without weight decay, 0.00045 / 0.0022 / 0.0032 with 3e-4)
    retry_weight_decay: float = 3e-4
    retry_band: float = 10.0
    # a near miss of that kind still rejected after the weight-decay retry, whose classifier read the
    # near inputs of its pair differences (TrainConfig.pair_locality), is trained once more without
    # them: they let a head draw a boundary tighter around the training positives than the data
    # asks for (Satellites' exclusive sees, 500 demonstrations, seed 2: validation 0.0050 with them
    # and weight decay, 0.0032 without)
    retry_without_near_inputs: bool = True
    # a near miss of that kind still rejected after the weight-decay retry is trained up to this many
    # times more, each from other initial weights and another minibatch order (same split, same
    # inputs, same options as its best result so far); the lowest validation loss counts. With few
    # demonstrated changes the boundary a head draws depends on its start: Packing's "widen-right
    # adds (right region wide)", 50 demonstrations, seed 1, read from image features: validation
    # 0.0093 from the seed's own start, 0.0023-0.011 from four others (0: no restarts). A near
    # miss that only adds effects to an accepted hypothesis over the same types (the accepted one
    # already explains what they share) gets no restarts: drawing starts until its extra effect
    # passes would accept a variant the data does not ask for (Satellites, 500 demonstrations,
    # seed 0: 7 of 35 trainings were restarts of "move-to adds sees, a reading deletes it" variants
    # beside the accepted "move-to adds sees"; without them the pool is the same)
    retry_restarts: int = 3

    def __post_init__(self) -> None:
        image_encoder_config(self.image_encoder)  # raises on a bad choice

    def score(self, loss: float) -> float:
        return score_from_loss(loss, self.score_best, self.score_worst)


@dataclass
class PredicatePool:
    entries: list[LearnedPredicate]
    history: History
    metrics: dict[str, Any]

    def __len__(self) -> int:
        return len(self.entries)

    @property
    def predicates(self) -> tuple[Predicate, ...]:
        return tuple(e.predicate for e in self.entries)

    def entry(self, name: str) -> LearnedPredicate:
        for e in self.entries:
            if e.name == name:
                return e
        raise KeyError(f"no predicate {name} in the pool")

    # -- disk -----------------------------------------------------------------------------
    def save(self, folder: Path | str, config: InventionConfig | None = None) -> Path:
        """The accepted predicates in ``folder/classifiers`` (``save_predicates``) and the history,
        metrics and config in ``folder/invention.json`` (written last, atomically: a checkpoint is
        complete once that file exists)."""
        folder = Path(folder)
        save_predicates(self.entries, folder / POOL_FOLDER)
        doc = {"format": "unipred-invention", "version": 2, "pool": [e.name for e in self.entries],
               "history": self.history.to_json(), "metrics": self.metrics,
               "config": None if config is None else config_to_json(config)}
        tmp = folder / (CHECKPOINT + ".tmp")
        tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
        os.replace(tmp, folder / CHECKPOINT)
        return folder

    @staticmethod
    def load(folder: Path | str) -> PredicatePool:
        folder = Path(folder)
        path = folder / CHECKPOINT
        try:
            doc = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise PredicateFolderError(f"{path}: cannot read the invention checkpoint ({e})") from None
        if doc.get("version") != 2:
            raise PredicateFolderError(f"{path}: an invention checkpoint of another version "
                                       f"({doc.get('version')}); delete {folder} to restart invention")
        by_name = {e.name: e for e in load_predicates(folder / POOL_FOLDER)}
        missing = [n for n in doc["pool"] if n not in by_name]
        if missing:
            raise PredicateFolderError(f"{path}: predicates {missing} are missing from {folder / POOL_FOLDER}")
        return PredicatePool([by_name[n] for n in doc["pool"]], History.from_json(doc["history"]),
                             dict(doc.get("metrics") or {}))

    @staticmethod
    def exists(folder: Path | str) -> bool:
        return (Path(folder) / CHECKPOINT).is_file()


def invent_predicates(
    dataset: Dataset,
    proposer: Proposer,
    given_predicates: Sequence[Predicate] = (),
    config: InventionConfig = InventionConfig(),
    checkpoint: Path | str | None = None,
    progress: Callable[[str], None] | None = None,
    context: ProposerContext | None = None,
    index: DatasetIndex | None = None,
    given_classifiers: Mapping[str, GivenClassifier] | None = None,
) -> PredicatePool:
    """Run the invention loop (resuming from ``checkpoint`` when it holds a saved run).

    ``given_classifiers`` (name → ``holds(state, objects)``) enable the redundancy filter against
    the given predicates (``InventionConfig.dedupe_given``); given predicates without one are skipped."""
    def say(msg: str, level: int = logging.INFO, tick: bool = False) -> None:
        """Log ``msg`` (a progress tick when ``tick``) and pass it to the caller's ``progress``."""
        extra: dict[str, Any] = {"stage": "invention"}
        if tick:
            extra["progress"] = (int(m["classifier_trainings"]), planned())
        log.log(level, msg, extra=extra)
        if progress is not None:
            progress(msg)

    def planned() -> int | None:
        if config.max_trainings is not None:
            return config.max_trainings
        plan = getattr(proposer, "planned_trainings", None)
        n = plan() if callable(plan) else None
        return n if isinstance(n, int) else None

    t_start = time.perf_counter()
    ctx = context or build_context(dataset, given_predicates, given_classifiers)
    index = index or DatasetIndex(dataset)
    tcfg = config.train
    if config.auto_encoders:
        tcfg = replace(tcfg, encoders={**auto_encoders(index.tables, config.image_encoder), **dict(tcfg.encoders)})
    ladder = _trainer_ladder(index, tcfg, config)
    if checkpoint is not None and PredicatePool.exists(checkpoint):
        pool = PredicatePool.load(checkpoint)
        say(f"resumed: {len(pool.history)} hypotheses tried, {len(pool)} accepted")
    else:
        pool = PredicatePool([], History(), {"classifier_trainings": 0, "tau_predinv_s": 0.0, "iterations": 0})
    m = pool.metrics
    log.info("proposer %s; accepting validation loss < %g%s%s", type(proposer).__name__, config.accept_threshold,
             f", target {config.target}" if config.target is not None else "",
             f", at most {config.max_trainings} trainings" if config.max_trainings is not None else "",
             extra={"stage": "invention"})
    m.setdefault("classifier_trainings", 0)
    m.setdefault("tau_predinv_s", 0.0)
    m.setdefault("iterations", 0)
    m.setdefault("accepted_per_iteration", [])
    m.setdefault("redundant_given", 0)
    base_tau = float(m["tau_predinv_s"])
    m["resumed_seconds"] = base_tau
    names = {e.name for e in pool.entries}
    accepted_canon = {e.hypothesis.canonical().key for e in pool.entries}
    given_names = {p.name for p in given_predicates}
    probe = _probe_states(dataset, config.dedupe_states)
    truth: dict[str, np.ndarray] = {}
    given_truth = (given_truth_tables(probe, given_predicates, given_classifiers or {})
                   if config.dedupe_given else [])

    def equivalent_to(clf: LearnedClassifier, types: tuple[str, ...]) -> str | None:
        if not (config.dedupe_equivalent or config.dedupe_negations):
            return None
        mine = _truth_values(clf, probe)
        for e in pool.entries:
            if e.hypothesis.types != types:
                continue
            if e.name not in truth:
                truth[e.name] = _truth_values(e.classifier, probe)
            agree = float(np.mean(truth[e.name] == mine)) if mine.size else 1.0
            if config.dedupe_equivalent and agree >= config.dedupe_agreement:
                return e.name
            if config.dedupe_negations and 1.0 - agree >= config.dedupe_agreement:
                return "not " + e.name
        return None
    named_by_proposer = getattr(proposer, "predicate_name", None)

    def proposed_name(h: EffectHypothesis) -> str | None:
        name = named_by_proposer(h) if callable(named_by_proposer) else None
        return name if isinstance(name, str) else None

    stop = "proposer exhausted"
    while True:
        if config.target is not None and len(pool) >= config.target:
            stop = "target reached"
            break
        if m["iterations"] >= config.max_iterations:
            stop = "iteration cap"
            break
        if config.max_trainings is not None and m["classifier_trainings"] >= config.max_trainings:
            stop = "training cap"
            break
        proposals = proposer.propose(ctx, pool.history)
        fresh: list[EffectHypothesis] = []
        keys: set[str] = set()
        for h in proposals:
            if h.is_trivial or h in pool.history or h.key in keys:
                continue
            keys.add(h.key)
            fresh.append(h)
        if config.max_trainings is not None:
            fresh = fresh[: max(0, config.max_trainings - int(m["classifier_trainings"]))]
        if not fresh:
            break
        sigs = sorted({", ".join(h.types) for h in fresh})
        log.debug("iteration %d: training %d hypotheses (%s)", int(m["iterations"]) + 1, len(fresh), "; ".join(sigs),
                  extra={"stage": "invention", "progress": (int(m["classifier_trainings"]), planned())})
        t_iter = time.perf_counter()
        room = (None if config.max_trainings is None
                else config.max_trainings - int(m["classifier_trainings"]) - len(fresh))
        results, retrained = _train_with_retries(ladder, fresh, config, room,
                                                 accepted=[e.hypothesis for e in pool.entries])
        m["iterations"] = int(m["iterations"]) + 1
        m["classifier_trainings"] = int(m["classifier_trainings"]) + len(results) + sum(retrained.values())
        for k, n in retrained.items():
            m[k] = int(m.get(k, 0)) + n
        new_acc = 0
        for r in results:
            score = config.score(r.val_loss)
            ok = (r.hypothesis.is_complete and r.val_loss < config.accept_threshold
                  and r.hypothesis.canonical().key not in accepted_canon)
            name = ""
            same = equivalent_to(r.classifier, r.hypothesis.types) if ok else None
            if same is not None:
                ok = False
                name = f"={same}"
            elif ok and given_truth:
                same = redundant_with_given(r.classifier, probe, given_truth, config.given_agreement)
                if same is not None:
                    ok = False
                    name = f"=given {same}"
                    m["redundant_given"] = int(m["redundant_given"]) + 1
                    say(f"rejected {r.hypothesis.default_name()} {r.hypothesis.types}: its truth values on the "
                        f"dataset are those of the given {same}", logging.DEBUG)
            if ok:
                name = r.hypothesis.default_name()  # unique while inventing; readable names at the end
                while name in names or name in given_names:
                    name += "x"
                given_name = proposed_name(r.hypothesis)
                if given_name:
                    m["proposed_names"] = {**m.get("proposed_names", {}), r.hypothesis.key: given_name}
                pred = r.hypothesis.predicate(name)
                r.classifier.predicate = pred
                pool.entries.append(LearnedPredicate(pred, r.hypothesis, r.classifier, r.val_loss, r.train_loss, score))
                names.add(name)
                accepted_canon.add(r.hypothesis.canonical().key)
                new_acc += 1
            pool.history.add(HistoryEntry(r.hypothesis, r.val_loss, score, ok, r.train_loss, int(m["iterations"]),
                                          name))
        m["accepted_per_iteration"] = [*m["accepted_per_iteration"], new_acc]
        m["tau_predinv_s"] = base_tau + time.perf_counter() - t_start
        m["accepted"] = len(pool)
        say(f"iteration {m['iterations']}: trained {len(results)} ({results[0].hypothesis.types}), "
            f"accepted {new_acc}, pool {len(pool)}, trainings {m['classifier_trainings']} "
            f"({time.perf_counter() - t_iter:.1f} s)", tick=True)
        if checkpoint is not None:
            pool.save(checkpoint, config)
    m["tau_predinv_s"] = base_tau + time.perf_counter() - t_start
    m["accepted"] = len(pool)
    m["stop"] = stop
    log.info("%d accepted of %d trainings in %d iterations, %.1f s (%s)", len(pool), m["classifier_trainings"],
             m["iterations"], m["tau_predinv_s"], stop, extra={"stage": "invention"})
    pool.entries[:] = [e.renamed(n) for e, n in zip(pool.entries, learned_predicate_names(
        [e.hypothesis for e in pool.entries], given_names, m.get("proposed_names")), strict=True)]
    # which encoder each accepted predicate reads its arguments' types with
    m["encoders"] = {e.name: {t: enc.kind for t, enc in sorted(getattr(e.classifier, "encoders", {}).items())}
                     for e in pool.entries}
    extra = getattr(proposer, "metrics", None)  # e.g. LLM calls and tokens of the llm proposer
    if callable(extra):
        m.update(extra())
    if checkpoint is not None:
        pool.save(checkpoint, config)
    return pool


def _trainer_ladder(index: DatasetIndex, tcfg: TrainConfig, config: InventionConfig) -> list[Trainer]:
    """The trainers a hypothesis goes through until one is accepted, invariant inputs first: without
    a lone argument's absolute position (``positions_when_needed``) before with it, and at each,
    without the image features of types whose crops the image encoder embeds (``features_first``)
    before with them. A classifier that reads an image but not where the object stands keeps its
    truth when the scene moves; one that reads the position to stand in for what only the image
    shows (which of the training scenes' boxes was narrow) does not. Trainers that would read the
    same inputs are dropped by ``_train_with_retries``."""
    full = Trainer(index, tcfg)
    tiers = [full]
    if config.features_first:
        plain = {t: EncoderConfig("vector") for t, e in tcfg.encoders.items() if e.kind in IMAGE_KINDS}
        if plain:
            tiers = [Trainer(index, replace(tcfg, encoders={**dict(tcfg.encoders), **plain})), full]
    if not (config.positions_when_needed and tcfg.lone_position):
        return tiers
    return [t.variant(lone_position=False) for t in tiers] + tiers


def _rungs_for(ladder: Sequence[Trainer], types: Sequence[str]) -> list[Trainer]:
    """The rungs of ``ladder`` a hypothesis over ``types`` climbs: all of them for a relation; for a
    predicate over one object of a type whose crops the image encoder embeds, only those that read
    the crop. A crop is a view of that one object, so it is the evidence for the object's own
    properties (how wide a box's region is), where a pose or size feature may separate the few
    demonstrated changes by accident (Packing, seed 2: "left region wide" read off the divider's
    offset alone fits every widen-left and misses two of the 75 boxes items were put into, which
    drops it from place-left's preconditions); a relation between objects is decided by their
    poses, which no single object's crop shows."""
    if len(types) != 1 or not any(t.config.encoder(types[0]).kind in IMAGE_KINDS for t in ladder):
        return list(ladder)
    return [t for t in ladder if t.config.encoder(types[0]).kind in IMAGE_KINDS]


def _always(trainer: Trainer) -> Callable[[int], Trainer]:
    return lambda _: trainer


def _reads_differently(a: Trainer, b: Trainer, types: Sequence[str]) -> bool:
    """Whether classifiers over ``types`` trained by ``a`` and ``b`` read different inputs."""
    return (a.absolute_columns(types) != b.absolute_columns(types)
            or any(a.config.encoder(t) != b.config.encoder(t) for t in set(types)))


def _variant_of_best(made_by: list[Trainer], **changes: Any) -> Callable[[int], Trainer]:
    """Per hypothesis i: the trainer of its best result so far with ``changes`` (one variant per
    trainer, so hypotheses that share a trainer are trained again in one stacked group)."""
    made: dict[int, Trainer] = {}

    def pick(i: int) -> Trainer:
        base = made_by[i]
        if id(base) not in made:
            made[id(base)] = base.variant(**changes)
        return made[id(base)]
    return pick


def _train_grouped(hypotheses: Sequence[EffectHypothesis], todo: Iterable[int],
                   trainer_of: Callable[[int], Trainer]) -> Iterator[tuple[int, TrainResult, Trainer]]:
    """Train the hypotheses numbered ``todo``, those with the same trainer in one call (one stacked
    training); yields (number, result, trainer). Every trainer is chosen before the first training."""
    groups: dict[int, list[int]] = {}
    trainers: dict[int, Trainer] = {}
    for i in todo:
        t = trainer_of(i)
        trainers.setdefault(id(t), t)
        groups.setdefault(id(t), []).append(i)
    for key, idx in groups.items():
        for i, r in zip(idx, train_hypotheses(trainers[key], [hypotheses[i] for i in idx]), strict=True):
            yield i, r, trainers[key]


def _train_with_retries(ladder: Sequence[Trainer], hypotheses: Sequence[EffectHypothesis],
                        config: InventionConfig, room: int | None = None,
                        accepted: Sequence[EffectHypothesis] = ()
                        ) -> tuple[list[TrainResult], dict[str, int]]:
    """Train ``hypotheses`` with the first trainer of ``ladder``; then, for the complete ones its
    inputs do not explain (training or validation loss not below the threshold: a classifier that
    passes on the held-out transitions but does not fit its own training ones is a lucky split, not
    an explanation), with each next trainer that reads more of them (image features, absolute
    positions; ``_trainer_ladder``), keeping a result that explains the data over one that does
    not, else the lower validation loss; then, where a result is a near miss that fits its training
    transitions, with weight decay, then without the near inputs of its pair differences
    (``retry_without_near_inputs``), and last from other initial weights (``retry_restarts``) unless
    it extends a hypothesis already ``accepted`` or accepted in this batch (``_extends``). Per
    hypothesis the first accepted result counts, else the lowest validation loss. At most ``room``
    retrainings in all (None: no cap). Also returns how many retrainings of each kind ran
    (``retrained_with_images``, ``retrained_with_positions`` — those that read absolute positions —,
    ``retrained_with_weight_decay``, ``retrained_without_near_inputs``, ``retrained_with_restarts``)."""
    rungs = [_rungs_for(ladder, h.types) for h in hypotheses]
    firsts = [r[0] for r in rungs]
    first_results = {i: r for i, r, _ in _train_grouped(hypotheses, range(len(hypotheses)), firsts.__getitem__)}
    results = [first_results[i] for i in range(len(hypotheses))]
    made_by = list(firsts)
    counts = {"retrained_with_images": 0, "retrained_with_positions": 0, "retrained_with_weight_decay": 0,
              "retrained_without_near_inputs": 0, "retrained_with_restarts": 0}

    def rejected(r: TrainResult) -> bool:
        return r.hypothesis.is_complete and not r.val_loss < config.accept_threshold

    def unexplained(r: TrainResult) -> bool:
        return r.hypothesis.is_complete and not (r.val_loss < config.accept_threshold
                                                 and r.train_loss < config.accept_threshold)

    def rank(r: TrainResult) -> tuple[bool, float]:
        return unexplained(r), r.val_loss

    def near_miss(r: TrainResult) -> bool:
        """Rejected, though it fits its training transitions and misses the held-out ones narrowly."""
        return (rejected(r) and r.train_loss < config.accept_threshold
                and r.val_loss < config.retry_band * config.accept_threshold)

    def retry(todo: list[int], with_trainer: Callable[[int], Trainer], kind: Callable[[int], str]) -> None:
        if room is not None:
            todo = todo[: max(0, room - sum(counts.values()))]
        for i, r, t in _train_grouped(hypotheses, todo, with_trainer):
            counts[kind(i)] += 1
            if rank(r) < rank(results[i]):
                results[i], made_by[i] = r, t

    tried = [[f] for f in firsts]
    for nxt in ladder[1:]:
        todo = [i for i, r in enumerate(results) if unexplained(r) and any(nxt is t for t in rungs[i])
                and all(_reads_differently(t, nxt, r.hypothesis.types) for t in tried[i])]

        kinds = {i: "retrained_with_positions" if nxt.absolute_columns(hypotheses[i].types)
                 != firsts[i].absolute_columns(hypotheses[i].types) else "retrained_with_images" for i in todo}
        retry(todo, _always(nxt), kinds.__getitem__)
        for i in todo:
            tried[i].append(nxt)
    if config.retry_weight_decay > 0:
        retry([i for i, r in enumerate(results) if near_miss(r)
               and made_by[i].config.weight_decay != config.retry_weight_decay],
              _variant_of_best(made_by, weight_decay=config.retry_weight_decay),
              lambda i: "retrained_with_weight_decay")
    explained = [*accepted, *(r.hypothesis for r in results if r.hypothesis.is_complete and not rejected(r))]
    extensions = {i for i, r in enumerate(results) if near_miss(r) and _extends(r.hypothesis, explained)}
    if config.retry_without_near_inputs:
        retry([i for i, r in enumerate(results) if near_miss(r) and made_by[i].config.pair_locality],
              _variant_of_best(made_by, pair_locality=()), lambda i: "retrained_without_near_inputs")
    for k in range(1, config.retry_restarts + 1):
        retry([i for i, r in enumerate(results) if near_miss(r) and i not in extensions],
              _variant_of_best(made_by, restart=k), lambda i: "retrained_with_restarts")
    return results, counts


def _extends(h: EffectHypothesis, others: Iterable[EffectHypothesis]) -> bool:
    """Whether ``h`` has every effect of one of ``others`` over the same types, and more, in some
    order of its parameters."""
    orders = [h.permuted(perm) for perm in permutations(range(h.arity))]
    return any(o.types == p.types and set(o.effects) < set(p.effects) for o in others for p in orders)


@dataclass(frozen=True)
class GivenTruth:
    """A given predicate on the probe states: per state, the object-name tuples it holds for."""

    predicate: Predicate
    true: tuple[frozenset[tuple[str, ...]], ...]


def given_truth_tables(states: Sequence[State], given: Sequence[Predicate],
                       classifiers: Mapping[str, GivenClassifier]) -> list[GivenTruth]:
    """Ground every given predicate that has a classifier in ``states`` (once per run)."""
    from .operators import classifier_grounder

    out = []
    for p in given:
        if p.name not in classifiers:
            continue
        atoms = classifier_grounder(p, classifiers[p.name])(states)
        out.append(GivenTruth(p, tuple(frozenset(tuple(o.name for o in a.objects) for a in s) for s in atoms)))
    return out


def redundant_with_given(clf: LearnedClassifier, states: Sequence[State], given: Sequence[GivenTruth],
                         agreement: float) -> str | None:
    """The given atom (``"clean(x1)"`` or ``"not clean(x1)"``, ``x<i>`` naming the classifier's
    arguments) whose truth values on ``states`` the classifier reproduces — for some injective,
    type-compatible choice of the classifier's arguments (the others are irrelevant) — with balanced
    agreement ≥ ``agreement``; None when there is none. A given predicate constant on the states
    matches nothing (there is nothing to agree on)."""
    rows: list[tuple[int, tuple[str, ...]]] = []
    vals: list[np.ndarray] = []
    kinds: dict[str, frozenset[str]] = {}
    for si, (g, p) in enumerate(clf.probabilities_batch(states)):
        for c in g:
            rows.append((si, tuple(o.name for o in c)))
            for o in c:
                kinds.setdefault(o.type, frozenset(o.types) | {o.type})
        vals.append(p >= clf.threshold)
    if not rows:
        return None
    mine = np.concatenate(vals)
    n = len(clf.arg_types)
    for gt in given:
        params = gt.predicate.parameters
        for choice in permutations(range(n), len(params)):
            if not all(kinds.get(clf.arg_types[j], frozenset()) & set(v.types) for j, v in zip(choice, params,
                                                                                              strict=True)):
                continue
            theirs = np.fromiter((tuple(names[j] for j in choice) in gt.true[si] for si, names in rows),
                                 bool, len(rows))
            if theirs.all() or not theirs.any():
                continue
            args = " ".join(f"x{j}" for j in choice)
            for negated in (False, True):
                target = ~theirs if negated else theirs
                bal = 0.5 * (float(np.mean(mine[target])) + float(np.mean(~mine[~target])))
                if bal >= agreement:
                    return f"{'not ' if negated else ''}{gt.predicate.name}({args})"
    return None


def _probe_states(dataset: Dataset, n: int) -> list[State]:
    """Up to ``n`` dataset states, evenly spread (deterministic), for equivalence checks."""
    states = [s for tr in dataset.trajectories for s in tr.states]
    if len(states) <= n:
        return states
    idx = np.linspace(0, len(states) - 1, n).round().astype(int)
    return [states[i] for i in idx]


def _truth_values(clf: LearnedClassifier, states: Sequence[State]) -> np.ndarray:
    res = clf.probabilities_batch(states)
    return np.concatenate([p >= clf.threshold for _, p in res]) if res else np.zeros(0, bool)


def make_proposer(name: str, options: Mapping[str, Any] | None = None) -> Proposer:
    """A proposer by name: ``enumerate``, or the ``make_proposer(options)`` of the module
    ``learning.proposers.<name>`` (offline, llm, replay)."""
    opts = dict(options or {})
    if name == "enumerate":
        from .proposers.enumerate import EnumerateConfig, EnumerateProposer

        return EnumerateProposer(EnumerateConfig(**opts))
    import importlib

    try:
        mod = importlib.import_module(f"unipred_pddl.learning.proposers.{name}")
    except ImportError:
        raise ValueError(f"unknown proposer {name!r}") from None
    factory = getattr(mod, "make_proposer", None)
    if factory is None:
        raise ValueError(f"proposer module {name!r} has no make_proposer(options)")
    proposer: Proposer = factory(opts)
    return proposer


def run_for_pipeline(dataset: Dataset, given: GivenDomain, config: LearnConfig, checkpoint: Path,
                     say: Callable[[str], None]) -> tuple[list[LearnedPredicate], dict[str, Any]]:
    """The pipeline's invention stage: the proposer of ``config.proposer`` (the llm and replay
    proposers keep their transcript beside the checkpoint and read the partial PDDL, when the
    domain has one), the loop of ``config.invention``, the given predicates and classifiers."""
    options = config.proposer.options()
    if config.proposer.name in ("llm", "replay"):
        options["log_dir"] = str(checkpoint)
        if given.partial_pddl_path is not None and given.partial_pddl_path.is_file():
            options["partial_pddl"] = str(given.partial_pddl_path)
    proposer = make_proposer(config.proposer.name, options)
    pool = invent_predicates(dataset, proposer, given.given_predicates, config.invention, checkpoint, say,
                             given_classifiers=given.given_classifiers)
    return list(pool.entries), dict(pool.metrics)
