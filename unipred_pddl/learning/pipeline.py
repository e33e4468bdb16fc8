"""The learning pipeline: data → predicate invention → derived-aware selection → operators and
samplers → LearnedModel, with a checkpoint per stage in a run folder.

Run folder layout::

    RUN/config.json           the LearnConfig (``learning.config``; a restarted run must use the same config)
    RUN/log.txt               the event log, appended (every stage event, invention iterations, selection
                              steps and candidates, timings; one line each)
    RUN/versions.json         unipred-pddl version, git commit and Python of the run (and of resumes, if other)
    RUN/data/                 the demonstrations (dataset format), unless --data was given
    RUN/stages/<stage>.json   a finished stage's summary (JSON; the selection stage's is its result)
    RUN/stages/invention_pool the basic pool (classifiers saved through their own save/load)
    RUN/model/                the LearnedModel (model.json, classifiers/, domain.pddl: data, no code)
    RUN/metrics.json          classifier_trainings, tau_predinv_s, tau_predsel_s, tau_skill_s, encoders, ...,
                              unipred_version and git_commit of the code that wrote it

A stage whose checkpoint exists is loaded, not recomputed, so an interrupted run resumes at the
first unfinished stage (the invention stage also keeps its own partial checkpoint when the
invention loop offers one). Learning reads only the dataset and the ``GivenDomain`` (types,
controllers, the given goal/static predicates with their classifiers): it never receives an
environment, so it cannot reach an oracle. When the config names no dataset folder, the caller's
``DemoSource`` makes the demonstrations (``envs2d.oracle.demo_source(env)`` for the built-in
environments).

Progress is reported through stdlib ``logging`` under ``unipred.learning.*`` (this module, and
``invention`` and ``selection`` for their loops); records carry ``stage`` and, for ticks,
``progress=(done, total)`` (``unipred_pddl.cli.progress`` draws them). While ``run_pipeline``
runs, a file handler writes every record to ``RUN/log.txt``, and the ``unipred`` logger passes
INFO at least (so the file is complete whatever the caller configured). The ``progress(stage,
message)`` callback still gets the stage events, as before.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

from unipred_pddl import git_commit, version, versions
from unipred_pddl.data import Dataset, DemoSource, GivenDomain, load_dataset
from unipred_pddl.data.validate import dataset_hash, validate_dataset
from unipred_pddl.errors import InputError, UnipredError
from unipred_pddl.logic import TypeHierarchy
from unipred_pddl.outputs import check_writable, write_text

from .config import LearnConfig, derive_seeds
from .config_io import config_to_json
from .derived_forms import form_name
from .domain_builder import assemble, learned_domain_name
from .invention import run_for_pipeline
from .learned_predicate import LearnedPredicate, load_predicates, save_predicates
from .model import LearnedModel
from .operators import AbstractDemos, classifier_grounder
from .samplers import SamplerConfig, learn_samplers
from .selection import SelectionConfig, SelectionResult, Selector

STAGES = ("data", "invention", "selection", "skills")
LOG_FORMAT = "%(asctime)s %(levelname)-7s %(name)s: %(message)s"
log = logging.getLogger("unipred.learning.pipeline")
logging.getLogger("unipred").addHandler(logging.NullHandler())  # a library: the caller decides what is shown


class RunFolderError(InputError, ValueError):
    """A run folder that does not fit the run (another config, a damaged checkpoint)."""


class EmptyPoolError(UnipredError, RuntimeError):
    """Invention ended without one accepted predicate, so a model would hold only the given ones.

    Not bad input: the usual cause is an LLM endpoint that never answered (``stats`` holds the
    invention metrics, the proposer's included). The invention stage is left unfinished, so the
    same run resumes it; ``run_pipeline(..., allow_empty_pool=True)`` builds the model anyway."""

    def __init__(self, message: str, stats: dict[str, Any]) -> None:
        super().__init__(message)
        self.stats = stats


def empty_pool_reason(proposer: str, stats: dict[str, Any]) -> str:
    """Why the pool is empty, from the invention metrics: every LLM call failed (with the first
    error), the LLM answered but nothing was usable or accepted, or the proposer found nothing."""
    trained = int(stats.get("classifier_trainings", 0))
    if "llm_queries" in stats:
        queries, errors = int(stats.get("llm_queries", 0)), int(stats.get("llm_errors", 0))
        calls = int(stats.get("llm_calls", 0))
        if queries and errors == queries:
            return (f"every LLM call failed: {queries} queries, {calls} HTTP tries, no answer; the first error: "
                    f"{stats.get('llm_first_error')}")
        bad = int(stats.get("llm_bad_answers", 0))
        first_bad = f"; the first bad answer: {stats.get('llm_first_bad_answer')}" if bad else ""
        return (f"the {proposer} proposer accepted no predicate: {queries} queries, {errors} failed, {bad} bad "
                f"answers, {trained} hypotheses trained; stopped: {stats.get('llm_stop_reason') or 'done'}"
                f"{first_bad}")
    return f"the {proposer} proposer accepted no predicate ({trained} hypotheses trained; stopped: " \
           f"{stats.get('stop', 'done')})"


# -- building a model from a basic pool (no disk) --------------------------------------------------------

def ground_demos(dataset: Dataset, given: GivenDomain, pool: Sequence[LearnedPredicate]) -> AbstractDemos:
    """Ground every demonstration state with the given classifiers and the pool's classifiers."""
    demos = AbstractDemos(dataset, TypeHierarchy(dataset.types), given.given_predicates)
    for p in given.given_predicates:
        demos.add_grounded(p, classifier_grounder(p, given.given_classifiers[p.name]))
    for b in pool:
        demos.add_grounded(b.predicate, b.grounder())
    return demos


def select(dataset: Dataset, given: GivenDomain, pool: Sequence[LearnedPredicate], config: SelectionConfig,
           progress: Callable[[int, str, float], None] | None = None) -> SelectionResult:
    """Derived-aware hill climbing over ``pool`` on the demonstrations. The dataset's probes are
    left out: they prune the final operators only (``build_model``), so that the selected set is
    the one the demonstrations alone choose."""
    demos = ground_demos(replace(dataset, probes=[]), given, pool)
    return Selector(f"{given.name}-learned", dataset.types, dataset.controllers, demos,
                    given.given_predicates, pool, config).run(progress)


def build_model(dataset: Dataset, given: GivenDomain, pool: Sequence[LearnedPredicate], selection: SelectionResult,
                sampler_config: SamplerConfig | None = None, meta: dict[str, Any] | None = None,
                rules: SelectionConfig | None = None) -> LearnedModel:
    """Operators over the selected predicates (the precondition rules of ``rules``:
    ``precondition_support``, ``probe_evidence``, ``probe_share``; the defaults unless given),
    samplers, and the model."""
    rules = rules or SelectionConfig()
    sampler_config = sampler_config or SamplerConfig()
    chosen = [b for b in pool if b.name in set(selection.basic)]
    demos = ground_demos(dataset, given, chosen)
    sym = assemble(learned_domain_name(given.name), dataset.types, dataset.controllers, demos,
                   given.given_predicates, chosen, selection.derived, selection.derived_aware,
                   rules.precondition_support, selection.definitions, rules.probe_evidence, rules.probe_share)
    samplers = learn_samplers(dataset, dataset.controllers, sampler_config)
    return LearnedModel(given.name, tuple(dataset.types), tuple(dataset.controllers), tuple(given.given_predicates),
                        chosen, sym.derived, sym.derived_aware, sym.domain, samplers, dict(given.given_classifiers),
                        dict(meta or {}))


def learn_from_pool(dataset: Dataset, given: GivenDomain, pool: Sequence[LearnedPredicate],
                    selection: SelectionConfig | None = None,
                    samplers: SamplerConfig | None = None) -> tuple[LearnedModel, SelectionResult]:
    selection = selection or SelectionConfig()
    sel = select(dataset, given, pool, selection)
    return build_model(dataset, given, pool, sel, samplers, {"selection": sel.to_json()}, selection), sel


def _check_same_dataset(run: Run, data_dir: Path) -> None:
    """A resumed run must read the dataset it started with (its checkpoints were learned on it)."""
    summary = run.load_stage("data")
    started = summary.get("dataset_hash")
    if started is None:  # a run folder of an earlier version: nothing to compare with
        return
    now = dataset_hash(data_dir)
    if now != started:
        raise RunFolderError(f"{data_dir}: the dataset changed since the run started (content hash {now[:16]}..., "
                             f"the run's {started[:16]}...); use a new --out folder, or restore the dataset")


# -- the resumable run --------------------------------------------------------------------------------------

class Run:
    """A run folder with per-stage checkpoints (see the module docstring)."""

    def __init__(self, folder: Path | str, config: LearnConfig) -> None:
        self.folder = Path(folder)
        self.config = config
        check_writable(self.folder)  # before any work: a read-only --out is reported at once
        (self.folder / "stages").mkdir(exist_ok=True)
        cfg_path = self.folder / "config.json"
        new = config.to_json()
        if cfg_path.is_file():
            old = json.loads(cfg_path.read_text())
            try:  # fields added since the run started take their defaults
                old = LearnConfig.from_json(old).to_json()
            except InputError as e:
                raise RunFolderError(f"{cfg_path}: the run was started with a config this version cannot read "
                                     f"({e}); use a new --out folder") from None
            if old != new:
                diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                raise RunFolderError(f"{cfg_path}: the run was started with a different config "
                                 f"(fields {', '.join(diff)}); use a new --out folder")
        else:
            write_text(cfg_path, json.dumps(new, indent=1, sort_keys=True) + "\n")

    def log(self, msg: str, stage: str = "") -> None:
        """An event of the run (``RUN/log.txt`` while ``run_pipeline`` runs, see ``log_to_file``)."""
        log.info(msg, extra={"stage": stage})

    @contextmanager
    def log_to_file(self) -> Iterator[None]:
        """Every ``unipred`` record into ``RUN/log.txt`` while the block runs; the ``unipred`` logger
        passes INFO at least meanwhile (its level is restored afterwards)."""
        handler = logging.FileHandler(self.folder / "log.txt", mode="a", encoding="utf-8")
        handler.setFormatter(logging.Formatter(LOG_FORMAT, "%Y-%m-%d %H:%M:%S"))
        root = logging.getLogger("unipred")
        old_level = root.level
        if root.getEffectiveLevel() > logging.INFO:
            root.setLevel(logging.INFO)
        root.addHandler(handler)
        try:
            yield
        finally:
            root.removeHandler(handler)
            root.setLevel(old_level)
            handler.close()

    def record_versions(self) -> dict[str, Any]:
        """Write ``RUN/versions.json``: the versions the run started with, and those of a resume
        that runs other code (``resumed_with``). ``config.json`` stays the config alone."""
        path = self.folder / "versions.json"
        now = versions()
        try:
            doc: dict[str, Any] = json.loads(path.read_text()) if path.is_file() else dict(now)
        except (OSError, json.JSONDecodeError):
            doc = dict(now)
        if {k: doc.get(k) for k in now} != now and now not in doc.get("resumed_with", []):
            doc["resumed_with"] = [*doc.get("resumed_with", []), now]
        write_text(path, json.dumps(doc, indent=1) + "\n")
        return now

    def done(self, stage: str) -> bool:
        return (self.folder / "stages" / f"{stage}.json").is_file()

    def save_stage(self, stage: str, summary: dict[str, Any]) -> None:
        """Mark ``stage`` finished with its summary (JSON: a run folder holds data, never code)."""
        write_text(self.folder / "stages" / f"{stage}.json", json.dumps(config_to_json(summary), indent=1) + "\n")
        seconds = summary.get("seconds")
        took = f" in {float(seconds):.1f} s" if isinstance(seconds, (int, float)) else ""
        log.info("stage %s finished%s", stage, took, extra={"stage": stage, "finished": True})

    def load_stage(self, stage: str) -> dict[str, Any]:
        path = self.folder / "stages" / f"{stage}.json"
        try:
            summary: dict[str, Any] = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise RunFolderError(f"{path}: the summary of stage {stage} cannot be read ({err}); delete it to "
                                 "recompute the stage") from None
        return summary

    @property
    def model_dir(self) -> Path:
        return self.folder / "model"

    def metrics(self) -> dict[str, Any]:
        p = self.folder / "metrics.json"
        return json.loads(p.read_text()) if p.is_file() else {}

    def write_metrics(self, m: dict[str, Any]) -> None:
        """``metrics.json``, with the version (and git commit) of the code that wrote it."""
        m.update(unipred_version=version(), git_commit=git_commit())
        write_text(self.folder / "metrics.json", json.dumps(config_to_json(m), indent=1, sort_keys=True) + "\n")


Progress = Callable[[str, str], None]
"""``progress(stage, message)``."""


def run_pipeline(folder: Path | str, config: LearnConfig, given: GivenDomain, demos: DemoSource | None = None,
                 invent: Callable[..., tuple[list[LearnedPredicate], dict[str, Any]]] | None = None,
                 progress: Progress | None = None, allow_empty_pool: bool = False) -> LearnedModel:
    """Run (or resume) every stage; returns the learned model.

    ``given`` is what learning may read of the domain; ``demos(split, n, seed)`` makes the
    demonstrations when ``config.data.data`` names no dataset folder. Every child seed comes from
    ``config.seed`` (``LearnConfig.seeded``). ``invent(dataset, given, config, checkpoint_dir,
    progress) -> (pool, stats)`` replaces the invention stage (tests pass a hand-made pool); by
    default the invention loop of ``learning.invention`` runs with the configured proposer.
    ``stats`` should hold ``classifier_trainings``. An empty basic pool raises ``EmptyPoolError``
    (the invention stage stays unfinished, a rerun resumes it) unless ``allow_empty_pool``.
    """
    config = config.seeded()
    run = Run(folder, config)
    with run.log_to_file():
        v = run.record_versions()
        log.info("run %s: unipred-pddl %s%s, Python %s; domain %s, proposer %s, seed %d", run.folder, v["unipred_pddl"],
                 f" (git {v['git_commit'][:12]})" if v["git_commit"] else "", v["python"], config.data.domain,
                 config.proposer.name, config.seed)
        t0 = time.perf_counter()
        try:
            model = _run_stages(run, config, given, demos, invent, progress, allow_empty_pool)
        except BaseException as e:
            log.info("run stopped after %.1f s: %s: %s", time.perf_counter() - t0, type(e).__name__, e,
                     extra={"console": False})  # the caller reports the error itself
            raise
        log.info("run finished in %.1f s", time.perf_counter() - t0)
        return model


def _run_stages(run: Run, config: LearnConfig, given: GivenDomain, demos: DemoSource | None,
                invent: Callable[..., tuple[list[LearnedPredicate], dict[str, Any]]] | None,
                progress: Progress | None, allow_empty_pool: bool) -> LearnedModel:
    def say(stage: str, msg: str) -> None:
        """A stage event: logged, and passed to the caller's ``progress``."""
        log.info(msg, extra={"stage": stage})
        if progress is not None:
            progress(stage, msg)

    def tell(stage: str, msg: str) -> None:
        """An event the invention or selection loop logs itself: for the caller's ``progress`` only."""
        if progress is not None:
            progress(stage, msg)

    metrics = run.metrics()
    data_cfg = config.data

    # 1. data: checked before any work, and tied to the run by its content hash
    data_dir = Path(data_cfg.data) if data_cfg.data else run.folder / "data"
    if not run.done("data"):
        say("data", "collecting demonstrations" if not data_cfg.data else f"checking {data_dir}")
        t0 = time.perf_counter()
        if data_cfg.data:
            info: dict[str, Any] = {"source": str(data_cfg.data)}
        elif demos is None:
            raise InputError("no dataset folder in the config and no demonstration source given")
        else:
            seed = derive_seeds(config.seed).demos
            # only the keywords a probing source needs, so that any other source keeps working
            probing: dict[str, int] = {"probes": data_cfg.probes} if data_cfg.probes else {}
            if data_cfg.probes and data_cfg.probe_walk != 1:
                probing["probe_walk"] = data_cfg.probe_walk
            made_ds, made = demos(data_cfg.split, data_cfg.demos, seed, **probing)
            made_ds.save(data_dir)
            info = {"source": "oracle", **made}
        check = validate_dataset(data_dir, given)
        run.save_stage("data", {**info, "trajectories": check.trajectories, "transitions": check.transitions,
                                "probes": check.probes, "dataset_hash": check.hash,
                                "seconds": time.perf_counter() - t0})
    else:
        _check_same_dataset(run, data_dir)
    ds = load_dataset(data_dir)
    say("data", f"{len(ds)} demonstrations, {ds.num_transitions} transitions"
        + (f", {len(ds.probes)} probes" if ds.probes else ""))

    # 2. invention
    if not run.done("invention"):
        say("invention", f"inventing basic predicates ({config.proposer.name})")
        t0 = time.perf_counter()
        ckpt = run.folder / "stages" / "invention_partial"
        ckpt.mkdir(exist_ok=True)
        fn = invent or run_for_pipeline
        pool, stats = fn(ds, given, config, ckpt, lambda msg: tell("invention", msg))
        if not pool:
            why = f"invention ended with an empty basic pool: {empty_pool_reason(config.proposer.name, stats)}"
            log.warning(why, extra={"stage": "invention", "console": False})  # EmptyPoolError says it
            if not allow_empty_pool:
                raise EmptyPoolError(why, stats)
            say("invention", f"{why} (allowed: the model holds only the given predicates)")
        tau = time.perf_counter() - t0 + float(stats.get("resumed_seconds", 0.0))
        save_predicates(pool, run.folder / "stages" / "invention_pool")
        # which encoder each learned predicate reads each argument type with (vector, builtin, ...)
        encoders = {b.name: {t: e.kind for t, e in sorted(getattr(b.classifier, "encoders", {}).items())}
                    for b in pool}
        run.save_stage("invention", {"pool": [{"name": b.name, "hypothesis": b.hypothesis.to_json(),
                                               "val_loss": None if math.isnan(b.val_loss) else b.val_loss,
                                               "encoders": encoders[b.name]}
                                              for b in pool], "stats": stats, "seconds": tau})
        metrics.update(classifier_trainings=int(stats.get("classifier_trainings", 0)), tau_predinv_s=tau,
                       pool_size=len(pool), encoders=encoders)
        metrics.update({k: v for k, v in stats.items()  # LLM calls/tokens, accepted per iteration
                        if k.startswith(("llm_", "offline_")) or k == "accepted_per_iteration"})
        run.write_metrics(metrics)
    try:
        pool = load_predicates(run.folder / "stages" / "invention_pool")
    except FileNotFoundError:
        raise RunFolderError(f"{run.folder / 'stages'}: the invention stage is marked finished but its pool "
                             "(invention_pool/) is missing; delete stages/invention.json to recompute it") from None
    say("invention", f"basic pool: {len(pool)} predicates")

    # 3. selection
    if not run.done("selection"):
        say("selection", f"hill climbing (derived_aware={config.selection.derived_aware})")
        t0 = time.perf_counter()
        sel = select(ds, given, pool, config.selection,
                     lambda step, cand, j: tell("selection", f"step {step}: {cand} J={j:.3f}"))
        tau = time.perf_counter() - t0
        run.save_stage("selection", {**sel.to_json(), "seconds": tau})
        metrics.update(tau_predsel_s=tau, selected_predicates=sel.selected, selection_J=sel.J,
                       given_definitions={d.name: form_name(d.base, d.form, d.argument) for d in sel.definitions},
                       selection_curve=[{"step": 0, "added": None, "J": sel.empty_J}]
                       + [{"step": s.step, "added": s.added, "J": s.J} for s in sel.curve])
        run.write_metrics(metrics)
    try:
        sel = SelectionResult.from_json(run.load_stage("selection"),
                                        [*given.given_predicates, *(b.predicate for b in pool)])
    except (KeyError, TypeError, ValueError) as e:
        raise RunFolderError(f"{run.folder / 'stages' / 'selection.json'}: malformed ({type(e).__name__}: {e}); "
                             "delete it to recompute the selection") from None
    say("selection", f"selected: {', '.join(sel.selected) or '(none)'}")
    for d in sel.definitions:
        say("selection", f"{d.name} := {form_name(d.base, d.form, d.argument)} (a derived predicate)")

    # 4. operators + samplers
    if not run.done("skills"):
        say("skills", "operators and samplers")
        t0 = time.perf_counter()
        model = build_model(ds, given, pool, sel, config.samplers,
                            {"selection": sel.to_json(), "config": config.to_json()}, config.selection)
        model.save(run.model_dir)
        tau = time.perf_counter() - t0
        run.save_stage("skills", {"operators": [o.name for o in model.domain.operators], "seconds": tau})
        metrics.update(tau_skill_s=tau, operators=len(model.domain.operators))
        metrics["tau_total_s"] = sum(float(metrics.get(k, 0.0)) for k in
                                     ("tau_predinv_s", "tau_predsel_s", "tau_skill_s"))
        run.write_metrics(metrics)
    model = LearnedModel.load(run.model_dir, given.given_classifiers)
    say("skills", f"{len(model.domain.operators)} operators")
    return model
