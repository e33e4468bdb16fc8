"""2D pymunk environments (Satellites, Blocks, Tools, Packing, Table Clean) behind one contract.

``make_env(name)`` builds one; ``register_env(name, factory)`` adds a user's domain. Importing
this package does not import pymunk or Pillow; each domain module imports what it needs.
"""

from .base import PDDL_ROOT, SPLITS, Classifier, Env, EnvTask, InPlaceEnv, Oracle, Sampler, ground_atoms, predicate
from .registry import UnknownEnvError, available_envs, env_factory, make_env, register_env
from .world import World

__all__ = [
    "PDDL_ROOT", "SPLITS", "Classifier", "Env", "EnvTask", "InPlaceEnv", "Oracle", "Sampler", "UnknownEnvError",
    "World", "available_envs", "env_factory", "ground_atoms", "make_env", "predicate", "register_env",
]
