"""Learning and loading in the built-in (or your own) environments, in a few calls.

``learn`` runs the learning pipeline in a run folder (resuming a run that was interrupted) on the
demonstrations of an environment's oracle, or on a dataset folder; ``load_model`` reads a learned
model back with its environment's given classifiers, ready to plan with
``learning.bilevel.BilevelPlanner``. The environment is the only place the oracle lives: learning
receives ``env.given_domain()`` (types, controllers, given predicates and their classifiers).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from envs2d.base import Env
    from unipred_pddl.learning.config import LearnConfig
    from unipred_pddl.learning.learned_predicate import LearnedPredicate
    from unipred_pddl.learning.model import LearnedModel


def learn(config: LearnConfig, out: Path | str, env: Env | None = None,
          progress: Callable[[str, str], None] | None = None,
          invent: Callable[..., tuple[list[LearnedPredicate], dict[str, Any]]] | None = None,
          allow_empty_pool: bool = False) -> LearnedModel:
    """Learn a model into the run folder ``out`` (``RUN/model``, ``RUN/metrics.json``, ...).

    ``env`` defaults to the registered environment ``config.data.domain``; its oracle makes the
    demonstrations unless ``config.data.data`` names a dataset folder. An empty basic pool raises
    ``learning.pipeline.EmptyPoolError`` unless ``allow_empty_pool``."""
    from envs2d.oracle import demo_source
    from envs2d.registry import make_env
    from unipred_pddl.learning.pipeline import run_pipeline

    env = env if env is not None else make_env(config.data.domain)
    return run_pipeline(out, config, env.given_domain(), demo_source(env), invent, progress, allow_empty_pool)


def load_model(run: Path | str, env: Env | None = None) -> LearnedModel:
    """The model of a run folder (or a model folder), with the given classifiers of ``env`` (by
    default the registered environment the model was learned in)."""
    from envs2d.registry import make_env
    from unipred_pddl.learning.model import LearnedModel

    folder = Path(run)
    if (folder / "model" / "model.json").is_file():
        folder = folder / "model"
    env = env if env is not None else make_env(LearnedModel.env_name_of(folder))
    model = LearnedModel.load(folder, env.classifiers())
    model.check_env(env)
    return model
