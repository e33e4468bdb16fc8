"""The Python API: learn, load, plan, evaluate and export, in the built-in or your own environments.

``learn`` runs the learning pipeline in a run folder (resuming a run that was interrupted) on the
demonstrations of an environment's oracle, or on a dataset folder, and returns a ``LearnedRun``;
``load_model`` reads a learned model back with its environment's given classifiers, ready to plan
(``model.plan(state, goal)``: a symbolic plan) and act (``model.solve(env, task)``: bilevel
planning and closed-loop execution in the simulator); ``evaluate`` and ``export`` are the
``unipred eval`` / ``unipred export`` commands, ``evaluate_families`` and ``check_model`` are
``unipred eval --family`` / ``--check-model``. The examples of ``docs/api.md`` run in the test
suite. The environment is the only place the oracle lives: learning receives
``env.given_domain()`` (types, controllers, given predicates and their classifiers).

A model remembers how its environment was built (``model.json``'s ``env_spec``: what was given as
``--domain`` and, for a ``module:Class`` path, the folder the module imports from), so
``model_env`` rebuilds it from any working directory, and says which environment it builds.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from unipred_pddl.errors import InputError

if TYPE_CHECKING:
    from envs2d.base import Env
    from unipred_pddl.learning.config import LearnConfig
    from unipred_pddl.learning.learned_predicate import LearnedPredicate
    from unipred_pddl.learning.model import LearnedModel


@dataclass(frozen=True)
class LearnedRun:
    """A finished learning run: its folder, the learned model and the run's metrics."""

    folder: Path
    model: LearnedModel

    @property
    def metrics(self) -> dict[str, Any]:
        """``RUN/metrics.json``: classifier trainings, time per stage, selected predicates, ..."""
        data: dict[str, Any] = json.loads((self.folder / "metrics.json").read_text())
        return data


def learn(config: LearnConfig, out: Path | str, env: Env | None = None,
          progress: Callable[[str, str], None] | None = None,
          invent: Callable[..., tuple[list[LearnedPredicate], dict[str, Any]]] | None = None,
          allow_empty_pool: bool = False) -> LearnedRun:
    """Learn a model into the run folder ``out`` (``RUN/model``, ``RUN/metrics.json``, ...).

    ``env`` defaults to the registered environment ``config.data.domain``; its oracle makes the
    demonstrations unless ``config.data.data`` names a dataset folder. An empty basic pool raises
    ``learning.pipeline.EmptyPoolError`` unless ``allow_empty_pool``."""
    from envs2d.oracle import demo_source
    from envs2d.registry import make_env
    from unipred_pddl.learning.pipeline import run_pipeline

    env = env if env is not None else make_env(config.data.domain)
    model = run_pipeline(out, config, env.given_domain(), demo_source(env), invent, progress, allow_empty_pool)
    recorded = record_env(out, env)
    if recorded is not None:
        model.env_spec = recorded
    return LearnedRun(Path(out), model)


def record_env(run: Path | str, env: Env) -> dict[str, Any] | None:
    """Write into ``RUN/model/model.json`` how ``env`` was built (``env.env_spec``, set by
    ``envs2d.make_env``), so ``model_env`` can build it again; nothing for an env constructed
    directly. Returns the record."""
    from unipred_pddl.learning.model import LearnedModel

    folder = _model_folder(run)
    if env.env_spec is None or not (folder / "model.json").is_file():  # built directly, or no model (yet)
        return None
    record = env.env_spec.to_json()
    LearnedModel.record_env_spec(folder, record)
    return record


def _model_folder(run: Path | str) -> Path:
    folder = Path(run)
    return folder / "model" if (folder / "model" / "model.json").is_file() else folder


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def model_env(run: Path | str, domain: str | None = None,
              announce: Callable[[str], None] | None = _stderr) -> Env:
    """The environment a run folder's (or model folder's) model was learned in, built again.

    ``domain`` (a name, an entry point or ``module:Class``) overrides what the model records;
    otherwise the model's ``env_spec`` is used (the text given at ``learn``, with the folder its
    module imported from), and for a model without one its environment's name. ``announce``
    receives one line saying which environment is built and from what, before any import (by
    default on stderr): a recorded module path is code the user named, but not in this command.
    ``InputError`` when it cannot be built or is not the model's environment."""
    from envs2d.registry import EnvSpec, UnknownEnvError, env_spec, make_env_from_spec
    from unipred_pddl.learning.model import LearnedModel, ModelFolderError

    folder = _model_folder(run)
    name = LearnedModel.env_name_of(folder)
    recorded = LearnedModel.env_spec_of(folder)
    if domain is not None:
        spec, origin = env_spec(domain), "--domain"
    elif recorded is not None:
        try:
            spec, origin = EnvSpec.from_json(recorded), "recorded by learn"
        except ValueError as e:
            raise ModelFolderError(f"{folder / 'model.json'}: field 'env_spec': {e}") from None
    else:
        try:
            spec, origin = env_spec(name), "the model's environment name"
        except UnknownEnvError as e:
            raise UnknownEnvError(f"{e}. The model records only its environment's name {name!r}, not how to "
                                  "build it: give --domain (the name or module:Class given to learn)") from None
    if announce is not None:
        announce(f"environment: {spec.describe()} [{origin}]")
    env = make_env_from_spec(spec)
    if env.name != name:
        raise ModelFolderError(f"the model was learned in environment {name!r}, but {spec.spec!r} builds "
                               f"{env.name!r}; give --domain with the environment given to learn")
    return env


def load_model(run: Path | str, env: Env | None = None, domain: str | None = None,
               announce: Callable[[str], None] | None = _stderr) -> LearnedModel:
    """The model of a run folder (or a model folder), with the given classifiers of ``env`` (by
    default the environment the model records, rebuilt by ``model_env``; ``domain`` overrides
    it)."""
    from unipred_pddl.learning.model import LearnedModel

    folder = _model_folder(run)
    env = env if env is not None else model_env(folder, domain, announce)
    model = LearnedModel.load(folder, env.classifiers())
    model.check_env(env)
    return model


def evaluate(run: Path | str, split: str = "test", tasks: int = 50, seed: int = 0, planner: str = "builtin",
             env: Env | None = None) -> dict[str, Any]:
    """``unipred eval``: bilevel planning with the run's model on ``tasks`` sampled ``split`` tasks
    (task ``k`` is seeded ``(seed, 1000000 + k)``); writes ``RUN/eval_<split>.json`` / ``.md`` and
    returns the results (``success_rate``, ``per_task``, ...)."""
    from unipred_pddl.eval.learned import EvalConfig, evaluate_run
    from unipred_pddl.learning.bilevel import BilevelConfig

    if planner not in ("builtin", "fd"):
        raise InputError(f"planner must be 'builtin' or 'fd', got {planner!r}")
    cfg = EvalConfig(split, tasks, seed, BilevelConfig(planner="fd" if planner == "fd" else "builtin"))
    return evaluate_run(run, cfg, env)


def evaluate_families(run: Path | str, families: Sequence[str] = ("all",), tasks: int = 30, split: str = "test",
                      seed: int = 0, planner: str = "builtin", env: Env | None = None) -> list[dict[str, Any]]:
    """``unipred eval --family``: the learned model and the oracle on ``tasks`` tasks of each named
    goal-shift task family (``all``: every family of the environment; docs/evaluation.md); writes
    ``RUN/eval_family_<name>.json`` and ``RUN/eval_families.md``, returns one result per family
    (``success_rate``, ``oracle_success_rate``, ``side_effect_rate``, ``per_task``, ...)."""
    from unipred_pddl.eval.families import evaluate_families_run
    from unipred_pddl.learning.bilevel import BilevelConfig

    if planner not in ("builtin", "fd"):
        raise InputError(f"planner must be 'builtin' or 'fd', got {planner!r}")
    return evaluate_families_run(run, list(families), tasks, split, seed,
                                 BilevelConfig(planner="fd" if planner == "fd" else "builtin"), env)


def check_model(run: Path | str, tasks: int = 10, seed: int = 0, env: Env | None = None) -> dict[str, Any]:
    """``unipred eval --check-model``: the learned operators against the oracle's on states of
    ``tasks`` oracle rollouts and random walks from them (applicability precision and recall per
    controller, given-predicate effects, effect consistency; docs/evaluation.md); writes
    ``RUN/eval_model_check.json`` / ``.md`` and returns the results."""
    from unipred_pddl.eval.model_check import check_model_run

    return check_model_run(run, tasks, seed, env)


def export(run: Path | str, out: Path | str, tasks: int = 10, split: str = "test", seed: int = 0,
           env: Env | None = None) -> list[Path]:
    """``unipred export``: the learned domain (``OUT/domain.pddl``) and ``tasks`` grounded problems
    (``OUT/problems/``) of sampled ``split`` tasks, for any PDDL planner. Returns the written files."""
    import numpy as np

    from unipred_pddl.eval.learned import EVAL_OFFSET

    env = env if env is not None else model_env(run)
    model = load_model(run, env)
    problems = []
    for k in range(tasks):
        t = env.sample_task(split, np.random.default_rng([seed, EVAL_OFFSET + k]))
        problems.append((f"{split}-{k:03d}-{t.name}", env.observe(t.init), t.goal))
    return model.export_pddl(out, problems)
