"""LearnedModel: classifiers + operators + derived axioms + samplers, saved, loaded, exported as PDDL.

``ground(state)`` gives the atoms the planners start from: the given (goal/static) predicates by
the environment's classifiers (except a given predicate selection defined by a derived form: its
atoms come from the closure), the selected basic predicates by their learned classifiers and, in
the ``derived_aware=False`` ablation, the selected derived candidates from their definitions (they
are plain predicates there). Derived atoms of a derived-aware model are left to the planners'
closure (``ground(state, closure=True)`` adds them, for inspection).

On disk (``save``, see ``model_io``): ``model.json`` (types, controllers, given predicates, basic
predicates with their hypotheses, derived forms, operator names, samplers' weights, all as JSON),
``classifiers/`` (the basic predicates' classifiers: JSON and weights) and ``domain.pddl``, which
``load`` reads back as the model's planning domain. ``model.json`` may also hold ``env_spec``: how
to build the environment again (what was given as ``--domain`` and, for a module path, the folder
it imports from; see ``envs2d.registry.EnvSpec``), recorded by the caller that knows the
environment (``unipred_pddl.api``); learning itself never reads it. Models without it name only
their environment (``env``). Nothing in a model folder is executed when it
is read: a folder of an earlier version that holds a pickle (``model.pkl``) is refused. The given
classifiers are not stored: ``load`` takes them from the caller (the environment).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from unipred_pddl.data import ControllerSpec, GivenClassifier, GivenDomain, Simulator, State
from unipred_pddl.errors import InputError
from unipred_pddl.logic import (
    And,
    Domain,
    GroundAtom,
    Object,
    Predicate,
    Problem,
    Task,
    Type,
    TypeHierarchy,
    Universe,
    derived_closure,
)
from unipred_pddl.outputs import write_text

from .derived_forms import DerivedForm, form_from_json
from .learned_predicate import LearnedPredicate, load_predicates, save_predicates
from .model_io import (
    controller_from_json,
    controller_to_json,
    predicate_from_json,
    predicate_to_json,
    type_from_json,
    type_to_json,
    with_predicates,
)
from .naming import pddl_name
from .operators import StateGrounder, classifier_grounder
from .samplers import ParamSampler

MODEL_FORMAT = "unipred-learned-model"
MODEL_VERSION = 2  # 1: the domain and signatures pickled in model.pkl (refused, never unpickled)


class ModelFolderError(InputError, ValueError):
    """A saved model that cannot be read or used as asked."""


@dataclass
class LearnedModel:
    env_name: str
    types: tuple[Type, ...]
    controllers: tuple[ControllerSpec, ...]
    given: tuple[Predicate, ...]
    basics: list[LearnedPredicate]
    derived: tuple[DerivedForm, ...]
    derived_aware: bool
    domain: Domain
    samplers: dict[str, ParamSampler]
    given_classifiers: Mapping[str, GivenClassifier] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    env_spec: dict[str, Any] | None = None  # how to rebuild the environment (envs2d.registry.EnvSpec.to_json)

    def check_env(self, env: Simulator | GivenDomain) -> None:
        """Raise ``ValueError`` unless ``env`` observes the objects the model was learned on (same
        types with the same feature names): classifiers and samplers read features by position."""
        have = {t.name: tuple(t.feature_names) for t in env.types}
        for t in self.types:
            if t.name not in have:
                raise ModelFolderError(f"the model's type {t.name!r} is not a type of environment {env.name}")
            if have[t.name] != tuple(t.feature_names):
                raise ModelFolderError(f"type {t.name!r}: the model was learned on features {list(t.feature_names)}, "
                                 f"environment {env.name} observes {list(have[t.name])}; relearn the model")

    # -- grounding ------------------------------------------------------------------------------
    @property
    def hierarchy(self) -> TypeHierarchy:
        return self.domain.hierarchy

    def _grounders(self) -> list[tuple[Predicate, StateGrounder]]:
        cached = self.__dict__.get("_grounder_cache")
        if cached is None:
            cached = []
            # a given predicate that a derived form defines is the planners' closure, never init
            # atoms (PDDL: a derived predicate is not in a problem's init)
            defined = {f.defines for f in self.derived if f.defines is not None}
            for p in self.given:
                if p.name in defined:
                    continue
                if p.name not in self.given_classifiers:
                    raise ModelFolderError(f"no classifier for the given predicate {p.name}: load the model "
                                           "with its environment's classifiers (LearnedModel.load(folder, "
                                           "env.classifiers()))")
                cached.append((p, classifier_grounder(p, self.given_classifiers[p.name])))
            for b in self.basics:
                cached.append((b.predicate, b.grounder()))
            self.__dict__["_grounder_cache"] = cached
        return cached

    def ground_many(self, states: Sequence[State], closure: bool = False) -> list[frozenset[GroundAtom]]:
        per_state: list[set[GroundAtom]] = [set() for _ in states]
        for _, g in self._grounders():
            for acc, found in zip(per_state, g(list(states)), strict=True):
                acc |= found
        out = []
        for s, atoms in zip(states, per_state, strict=True):
            universe = Universe(s.objects, self.hierarchy)
            if not self.derived_aware:
                for f in self.derived:  # the ablation: definitions grounded as basic atoms
                    atoms |= f.atoms(atoms, universe)
            elif closure and self.derived:
                atoms = set(derived_closure(atoms, [f.axiom for f in self.derived], universe))
            out.append(frozenset(atoms))
        return out

    def ground(self, state: State, closure: bool = False) -> frozenset[GroundAtom]:
        return self.ground_many([state], closure)[0]

    # -- tasks ----------------------------------------------------------------------------------
    def goal_atoms(self, objects: Sequence[Object], goal: Iterable[Sequence[str]]) -> tuple[GroundAtom, ...]:
        by_name = {o.name: o for o in objects}
        preds = {p.name: p for p in self.given}
        out = []
        for g in goal:
            if g[0] not in preds:
                raise ValueError(f"goal atom {tuple(g)}: {g[0]!r} is not a given goal predicate")
            out.append(GroundAtom(preds[g[0]], tuple(by_name[n] for n in g[1:])))
        return tuple(out)

    def problem(self, state: State, goal: Iterable[Sequence[str]], name: str = "task") -> Problem:
        init = self.ground(state)  # derived atoms of a derived-aware model: by the planner's closure
        return Problem(pddl_name(name), self.domain.name, tuple(state.objects), init,
                       And(self.goal_atoms(state.objects, goal)))

    def task(self, state: State, goal: Iterable[Sequence[str]], name: str = "task") -> Task:
        return Task(self.domain, self.problem(state, goal, name))

    # -- planning and acting ----------------------------------------------------------------------
    def plan(self, state: State, goal: Iterable[Sequence[str]], time_limit: float = 20.0
             ) -> list[tuple[str, tuple[str, ...]]] | None:
        """A symbolic plan (controller name, object names per step) from the observed ``state`` to
        ``goal`` in the learned domain (built-in planner, derived atoms by closure); ``None`` when
        the planner finds none within ``time_limit`` seconds."""
        from unipred_pddl.planning import plan as search_plan

        res = search_plan(self.task(state, goal), time_limit=time_limit)
        return [(s.operator, tuple(s.objects)) for s in res.plan] if res.solved and res.plan is not None else None

    def solve(self, env: Simulator, task: Any, seed: int = 0, config: Any = None) -> Any:
        """Bilevel planning and closed-loop execution of ``task`` (an environment task with ``init``
        and ``goal``) in ``env``: ``learning.bilevel.EpisodeResult`` (``solved``, ``actions``, ...).
        ``config`` is a ``BilevelConfig``."""
        import numpy as np

        from .bilevel import BilevelConfig, BilevelPlanner

        planner = BilevelPlanner(self, env, config or BilevelConfig())
        return planner.solve(task.init, task.goal, np.random.default_rng(seed), getattr(task, "name", "") or "task")

    # -- PDDL -----------------------------------------------------------------------------------
    def domain_pddl(self) -> str:
        from unipred_pddl.pddl_io import write_domain

        return write_domain(self.domain)

    def export_pddl(self, out_dir: Path | str, problems: Sequence[tuple[str, State, Sequence[Sequence[str]]]] = (),
                    inline_derived: bool = False) -> list[Path]:
        """Write ``domain.pddl`` and one ``problems/<name>.pddl`` per ``(name, state, goal)``.

        With ``inline_derived`` the domain has no ``:derived`` axioms: each derived atom in a
        precondition, effect condition or goal is replaced by its definition
        (``logic.inline.domain_without_axioms``), so planners without axiom support (pyperplan,
        unified-planning's reader) read it; the plans are the same. Recursive axioms cannot be
        inlined and raise ``RecursiveAxiomsError`` (an ``InputError``) naming the cycle, before
        anything is written."""
        from unipred_pddl.logic.inline import domain_without_axioms, problem_without_axioms
        from unipred_pddl.pddl_io import write_domain, write_problem

        domain = domain_without_axioms(self.domain) if inline_derived else self.domain
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "domain.pddl", write_domain(domain))
        paths = [out / "domain.pddl"]
        if problems:
            (out / "problems").mkdir(exist_ok=True)
        for name, state, goal in problems:
            p = self.problem(state, goal, name)
            if inline_derived:
                p = problem_without_axioms(p, self.domain)
            path = out / "problems" / f"{p.name}.pddl"
            write_text(path, write_problem(p, domain))
            paths.append(path)
        return paths

    # -- disk -----------------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        return {
            "format": MODEL_FORMAT, "format_version": MODEL_VERSION, "env": self.env_name,
            "derived_aware": self.derived_aware, "domain_name": self.domain.name,
            "requirements": list(self.domain.requirements),
            "types": [type_to_json(t) for t in self.types],
            "controllers": [controller_to_json(c) for c in self.controllers],
            "given": [predicate_to_json(p) for p in self.given],
            "basic": [{"name": b.name, "types": list(b.predicate.types), "hypothesis": b.hypothesis.to_json(),
                       "val_loss": None if math.isnan(b.val_loss) else b.val_loss} for b in self.basics],
            "derived": [f.to_json() for f in self.derived],
            "operators": [o.name for o in self.domain.operators],
            "samplers": {k: v.to_json() for k, v in sorted(self.samplers.items())},
            "meta": self.meta,
            **({"env_spec": self.env_spec} if self.env_spec is not None else {}),
        }

    def save(self, folder: Path | str) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        save_predicates(self.basics, folder / "classifiers")
        write_text(folder / "domain.pddl", self.domain_pddl())
        # model.json last: a folder with it is a complete model
        write_text(folder / "model.json", json.dumps(self.summary(), indent=1, sort_keys=True) + "\n")
        return folder

    @staticmethod
    def load(folder: Path | str, given_classifiers: Mapping[str, GivenClassifier] | None = None) -> LearnedModel:
        """Read a saved model. The given predicates' classifiers are not stored with it: pass those
        of its environment (``env.classifiers()``) to ground states; without them the model can be
        inspected and exported, and grounding says what is missing."""
        from unipred_pddl.pddl_io import PDDLError, parse_domain

        folder = Path(folder)
        js = folder / "model.json"
        if not js.is_file() or not (folder / "domain.pddl").is_file():
            raise FileNotFoundError(f"{folder}: not a saved model (model.json / domain.pddl missing)")
        try:
            summary = json.loads(js.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ModelFolderError(f"{js}: cannot be read ({e})") from None
        if summary.get("format") != MODEL_FORMAT:
            raise ModelFolderError(f"{js}: field 'format': expected {MODEL_FORMAT!r}")
        if summary.get("format_version") != MODEL_VERSION:
            raise ModelFolderError(
                f"{js}: a model of format version {summary.get('format_version')} (this version reads "
                f"{MODEL_VERSION}); earlier versions stored the model as a pickle, which is never loaded "
                "because unpickling runs code: relearn the model (the run folder resumes from its stages)")
        try:
            types = tuple(type_from_json(t) for t in summary["types"])
            controllers = tuple(controller_from_json(c) for c in summary["controllers"])
            given = tuple(predicate_from_json(p) for p in summary["given"])
        except (KeyError, TypeError, ValueError) as e:
            raise ModelFolderError(f"{js}: malformed signature ({type(e).__name__}: {e})") from None
        try:
            basics = load_predicates(folder / "classifiers")
        except FileNotFoundError:
            raise ModelFolderError(f"{folder}: no classifiers/ folder; relearn the model") from None
        bases = [*given, *(b.predicate for b in basics)]
        derived = tuple(form_from_json(f, bases) for f in summary["derived"])
        if not summary["derived_aware"]:
            derived = tuple(f.as_basic() for f in derived)
        table = {p.name: p for p in (*bases, *(f.predicate for f in derived))}
        try:
            parsed = parse_domain((folder / "domain.pddl").read_text(), str(folder / "domain.pddl"))
        except PDDLError as e:
            raise ModelFolderError(f"the model's domain cannot be read: {e}") from None
        domain = replace(with_predicates(parsed, table), requirements=tuple(summary["requirements"]))
        by_name = {c.name: c for c in controllers}
        samplers = {k: ParamSampler.from_json(v, by_name[k]) for k, v in summary["samplers"].items()}
        return LearnedModel(summary["env"], types, controllers, given, basics, derived, bool(summary["derived_aware"]),
                            domain, samplers, dict(given_classifiers or {}), dict(summary.get("meta") or {}),
                            LearnedModel.env_spec_of(folder))

    @staticmethod
    def env_name_of(folder: Path | str) -> str:
        """The name of the environment a saved model was learned in (from its ``model.json``)."""
        js = Path(folder) / "model.json"
        try:
            return str(json.loads(js.read_text())["env"])
        except (OSError, json.JSONDecodeError, KeyError, TypeError) as e:
            raise ModelFolderError(f"{js}: cannot read the model's environment ({e})") from None

    @staticmethod
    def env_spec_of(folder: Path | str) -> dict[str, Any] | None:
        """How to rebuild the environment of a saved model (``model.json``'s ``env_spec``), or
        ``None`` for a model that records only the environment's name."""
        js = Path(folder) / "model.json"
        try:
            spec = json.loads(js.read_text()).get("env_spec")
        except (OSError, json.JSONDecodeError, AttributeError) as e:
            raise ModelFolderError(f"{js}: cannot read the model's environment ({e})") from None
        if spec is not None and not isinstance(spec, dict):
            raise ModelFolderError(f"{js}: field 'env_spec': expected an object, got {type(spec).__name__}")
        return spec

    @staticmethod
    def record_env_spec(folder: Path | str, env_spec: Mapping[str, Any]) -> None:
        """Write how to rebuild the environment into a saved model's ``model.json`` (the pipeline
        saves the model without it: learning does not know how its environment was built)."""
        js = Path(folder) / "model.json"
        try:
            summary = json.loads(js.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ModelFolderError(f"{js}: cannot be read ({e})") from None
        if summary.get("env_spec") == dict(env_spec):
            return
        summary["env_spec"] = dict(env_spec)
        write_text(js, json.dumps(summary, indent=1, sort_keys=True) + "\n")
