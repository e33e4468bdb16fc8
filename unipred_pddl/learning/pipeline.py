"""The learning pipeline: data → predicate invention → derived-aware selection → operators and
samplers → LearnedModel, with a checkpoint per stage in a run folder.

Run folder layout::

    RUN/config.json           the LearnConfig (a restarted run must use the same config)
    RUN/log.txt               one line per event, appended
    RUN/data/                 the demonstrations (dataset format), unless --data was given
    RUN/stages/<stage>.json   a finished stage's summary; stages/<stage>.pkl its result
    RUN/stages/invention_pool the basic pool (classifiers saved through their own save/load)
    RUN/model/                the LearnedModel (model.json, model.pkl, domain.pddl)
    RUN/metrics.json          classifier_trainings, tau_predinv_s, tau_predsel_s, tau_skill_s, ...

A stage whose checkpoint exists is loaded, not recomputed, so an interrupted run resumes at the
first unfinished stage (the invention stage also keeps its own partial checkpoint when the
invention loop offers one). Learning reads only the dataset, the types, the controllers and the
given goal/static predicates with their classifiers — never the oracle (``env.oracle()`` is used
only to generate the demonstrations in the data stage).
"""

from __future__ import annotations

import json
import math
import pickle
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from unipred_pddl.data import Dataset, load_dataset
from unipred_pddl.logic import TypeHierarchy

from .learned_predicate import LearnedPredicate, load_predicates, save_predicates
from .model import LearnedModel
from .operators import AbstractDemos, classifier_grounder
from .samplers import SamplerConfig, learn_samplers
from .score import ScoreConfig
from .selection import SelectionConfig, SelectionResult, Selector, assemble

STAGES = ("data", "invention", "selection", "skills")


@dataclass(frozen=True)
class LearnConfig:
    domain: str = "table_clean"
    data: str | None = None  # a dataset folder; None: generate `demos` oracle demonstrations
    demos: int = 50
    demo_split: str = "train"
    proposer: str = "enumerate"
    seed: int = 0
    derived_aware: bool = True
    selection: SelectionConfig = field(default_factory=SelectionConfig)
    samplers: SamplerConfig = field(default_factory=SamplerConfig)
    invention: dict[str, Any] = field(default_factory=dict)  # passed to the invention loop's config

    def to_json(self) -> dict[str, Any]:
        return _jsonable(asdict(self))

    @staticmethod
    def from_json(d: dict[str, Any]) -> LearnConfig:
        sel = dict(d.get("selection") or {})
        sel["score"] = ScoreConfig(**(sel.get("score") or {}))
        if "given_forms" in sel:
            sel["given_forms"] = tuple(sel["given_forms"])
        return LearnConfig(**{**d, "selection": SelectionConfig(**sel),
                              "samplers": SamplerConfig(**(d.get("samplers") or {}))})


def _jsonable(x: Any) -> Any:
    if is_dataclass(x) and not isinstance(x, type):
        return {f.name: _jsonable(getattr(x, f.name)) for f in fields(x)}
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


# -- building a model from a basic pool (no disk) --------------------------------------------------------

def ground_demos(dataset: Dataset, env, pool: Sequence[LearnedPredicate]) -> AbstractDemos:  # type: ignore[no-untyped-def]
    """Ground every demonstration state with the given classifiers and the pool's classifiers."""
    demos = AbstractDemos(dataset, TypeHierarchy(dataset.types), env.given_predicates)
    given = env.classifiers()
    for p in env.given_predicates:
        demos.add_grounded(p, classifier_grounder(p, given[p.name]))
    for b in pool:
        demos.add_grounded(b.predicate, b.grounder())
    return demos


def select(dataset: Dataset, env, pool: Sequence[LearnedPredicate], config: SelectionConfig,  # type: ignore[no-untyped-def]
           progress: Callable[[int, str, float], None] | None = None) -> SelectionResult:
    demos = ground_demos(dataset, env, pool)
    return Selector(f"{env.name}-learned", dataset.types, dataset.controllers, demos,
                    env.given_predicates, pool, config).run(progress)


def build_model(dataset: Dataset, env, pool: Sequence[LearnedPredicate], selection: SelectionResult,  # type: ignore[no-untyped-def]
                sampler_config: SamplerConfig | None = None, meta: dict | None = None,
                precondition_support: float | None = None) -> LearnedModel:
    """Operators (intersection rule, ``SelectionConfig.precondition_support`` unless given) over the
    selected predicates, samplers, and the model."""
    if precondition_support is None:
        precondition_support = SelectionConfig().precondition_support
    sampler_config = sampler_config or SamplerConfig()
    chosen = [b for b in pool if b.name in set(selection.basic)]
    demos = ground_demos(dataset, env, chosen)
    sym = assemble(_domain_name(env.name), dataset.types, dataset.controllers, demos, env.given_predicates,
                   chosen, selection.derived, selection.derived_aware, precondition_support)
    samplers = learn_samplers(dataset, dataset.controllers, sampler_config)
    return LearnedModel(env.name, tuple(dataset.types), tuple(dataset.controllers), tuple(env.given_predicates),
                        chosen, sym.derived, sym.derived_aware, sym.domain, samplers, env.classifiers(),
                        dict(meta or {}))


def _domain_name(env_name: str) -> str:
    return (env_name.replace("_", "-") + "-learned").lower()


def learn_from_pool(dataset: Dataset, env, pool: Sequence[LearnedPredicate],  # type: ignore[no-untyped-def]
                    selection: SelectionConfig | None = None,
                    samplers: SamplerConfig | None = None) -> tuple[LearnedModel, SelectionResult]:
    selection = selection or SelectionConfig()
    sel = select(dataset, env, pool, selection)
    return build_model(dataset, env, pool, sel, samplers, {"selection": sel.to_json()},
                       selection.precondition_support), sel


# -- the resumable run --------------------------------------------------------------------------------------

class Run:
    """A run folder with per-stage checkpoints (see the module docstring)."""

    def __init__(self, folder: Path | str, config: LearnConfig) -> None:
        self.folder = Path(folder)
        self.config = config
        self.folder.mkdir(parents=True, exist_ok=True)
        (self.folder / "stages").mkdir(exist_ok=True)
        cfg_path = self.folder / "config.json"
        new = config.to_json()
        if cfg_path.is_file():
            old = json.loads(cfg_path.read_text())
            try:  # fields added since the run started take their defaults
                old = LearnConfig.from_json(old).to_json()
            except TypeError:
                pass
            if old != new:
                diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                raise ValueError(f"{cfg_path}: the run was started with a different config "
                                 f"(fields {', '.join(diff)}); use a new --out folder")
        else:
            cfg_path.write_text(json.dumps(new, indent=1, sort_keys=True) + "\n")

    def log(self, msg: str) -> None:
        with open(self.folder / "log.txt", "a") as fh:
            fh.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {msg}\n")

    def done(self, stage: str) -> bool:
        return (self.folder / "stages" / f"{stage}.json").is_file()

    def save_stage(self, stage: str, summary: dict[str, Any], result: Any = None) -> None:
        if result is not None:
            tmp = self.folder / "stages" / f"{stage}.pkl.tmp"
            with open(tmp, "wb") as fh:
                pickle.dump(result, fh, protocol=4)
            tmp.replace(self.folder / "stages" / f"{stage}.pkl")
        (self.folder / "stages" / f"{stage}.json").write_text(json.dumps(_jsonable(summary), indent=1) + "\n")
        self.log(f"stage {stage} finished")

    def load_stage(self, stage: str) -> tuple[dict[str, Any], Any]:
        summary = json.loads((self.folder / "stages" / f"{stage}.json").read_text())
        pkl = self.folder / "stages" / f"{stage}.pkl"
        result = None
        if pkl.is_file():
            try:
                with open(pkl, "rb") as fh:
                    result = pickle.load(fh)
            except Exception as err:
                raise ValueError(f"{pkl}: the checkpoint of stage {stage} cannot be read ({type(err).__name__}: "
                                 f"{err}); delete {pkl.parent / stage}.* to recompute the stage") from None
        return summary, result

    @property
    def model_dir(self) -> Path:
        return self.folder / "model"

    def metrics(self) -> dict[str, Any]:
        p = self.folder / "metrics.json"
        return json.loads(p.read_text()) if p.is_file() else {}

    def write_metrics(self, m: dict[str, Any]) -> None:
        (self.folder / "metrics.json").write_text(json.dumps(_jsonable(m), indent=1, sort_keys=True) + "\n")


Progress = Callable[[str, str], None]
"""``progress(stage, message)``."""


def run_pipeline(folder: Path | str, config: LearnConfig, env=None,  # type: ignore[no-untyped-def]
                 invent: Callable[..., tuple[list[LearnedPredicate], dict[str, Any]]] | None = None,
                 progress: Progress | None = None) -> LearnedModel:
    """Run (or resume) every stage; returns the learned model.

    ``invent(dataset, env, config, checkpoint_dir, progress) -> (pool, stats)`` replaces the
    invention stage (tests pass a hand-made pool); by default the invention loop of
    ``unipred_pddl.learning.invention`` runs with the configured proposer. ``stats`` should hold
    ``classifier_trainings``.
    """
    from envs2d.registry import make_env

    env = env if env is not None else make_env(config.domain)
    run = Run(folder, config)
    say = progress or (lambda stage, msg: None)
    metrics = run.metrics()

    # 1. data
    if not run.done("data"):
        say("data", "collecting demonstrations")
        t0 = time.perf_counter()
        if config.data:
            ds = load_dataset(config.data)
            info = {"source": str(config.data)}
        else:
            from envs2d.oracle import collect_demos

            ds, info = collect_demos(env, config.demo_split, config.demos, config.seed)
            ds.save(run.folder / "data")
            info = {"source": "oracle", **info}
        run.save_stage("data", {**info, "trajectories": len(ds), "transitions": ds.num_transitions,
                                "seconds": time.perf_counter() - t0})
    ds = load_dataset(config.data) if config.data else load_dataset(run.folder / "data")
    say("data", f"{len(ds)} demonstrations, {ds.num_transitions} transitions")

    # 2. invention
    if not run.done("invention"):
        say("invention", f"inventing basic predicates ({config.proposer})")
        t0 = time.perf_counter()
        ckpt = run.folder / "stages" / "invention_partial"
        ckpt.mkdir(exist_ok=True)
        fn = invent or _default_invent
        pool, stats = fn(ds, env, config, ckpt, lambda msg: say("invention", msg))
        tau = time.perf_counter() - t0 + float(stats.get("resumed_seconds", 0.0))
        save_predicates(pool, run.folder / "stages" / "invention_pool")
        run.save_stage("invention", {"pool": [{"name": b.name, "hypothesis": b.hypothesis.to_json(),
                                               "val_loss": None if math.isnan(b.val_loss) else b.val_loss}
                                              for b in pool], "stats": stats, "seconds": tau})
        metrics.update(classifier_trainings=int(stats.get("classifier_trainings", 0)), tau_predinv_s=tau,
                       pool_size=len(pool))
        metrics.update({k: v for k, v in stats.items()  # LLM calls/tokens, accepted per iteration
                        if k.startswith(("llm_", "offline_")) or k == "accepted_per_iteration"})
        run.write_metrics(metrics)
    try:
        pool = load_predicates(run.folder / "stages" / "invention_pool")
    except FileNotFoundError:
        raise ValueError(f"{run.folder / 'stages'}: the invention stage is marked finished but its pool "
                         "(invention_pool/) is missing; delete stages/invention.json to recompute it") from None
    say("invention", f"basic pool: {len(pool)} predicates")

    # 3. selection
    if not run.done("selection"):
        say("selection", f"hill climbing (derived_aware={config.derived_aware})")
        t0 = time.perf_counter()
        sel_cfg = SelectionConfig(**{**{f.name: getattr(config.selection, f.name)
                                        for f in fields(config.selection)}, "derived_aware": config.derived_aware})
        sel = select(ds, env, pool, sel_cfg, lambda step, cand, j: say("selection", f"step {step}: {cand} J={j:.3f}"))
        tau = time.perf_counter() - t0
        run.save_stage("selection", {**sel.to_json(), "seconds": tau}, sel)
        metrics.update(tau_predsel_s=tau, selected_predicates=sel.selected, selection_J=sel.J,
                       selection_curve=[{"step": 0, "added": None, "J": sel.empty_J}]
                       + [{"step": s.step, "added": s.added, "J": s.J} for s in sel.curve])
        run.write_metrics(metrics)
    _, sel = run.load_stage("selection")
    say("selection", f"selected: {', '.join(sel.selected) or '(none)'}")

    # 4. operators + samplers
    if not run.done("skills"):
        say("skills", "operators and samplers")
        t0 = time.perf_counter()
        model = build_model(ds, env, pool, sel, config.samplers,
                            {"selection": sel.to_json(), "config": config.to_json()},
                            config.selection.precondition_support)
        model.save(run.model_dir)
        tau = time.perf_counter() - t0
        run.save_stage("skills", {"operators": [o.name for o in model.domain.operators], "seconds": tau})
        metrics.update(tau_skill_s=tau, operators=len(model.domain.operators))
        metrics["tau_total_s"] = sum(float(metrics.get(k, 0.0)) for k in
                                     ("tau_predinv_s", "tau_predsel_s", "tau_skill_s"))
        run.write_metrics(metrics)
    model = LearnedModel.load(run.model_dir, env.classifiers())
    say("skills", f"{len(model.domain.operators)} operators")
    return model


def _default_invent(ds: Dataset, env, config: LearnConfig, ckpt: Path,  # type: ignore[no-untyped-def]
                    say: Callable[[str], None]) -> tuple[list[LearnedPredicate], dict[str, Any]]:
    """The invention loop of ``learning.invention`` (another module), adapted to the pool type here."""
    from . import invention  # type: ignore[attr-defined]

    return invention.run_for_pipeline(ds, env, config, ckpt, say)  # type: ignore[attr-defined,no-any-return]
