"""Environments by name. Users add a domain without editing the package, in one of three ways:

- ``register_env("my_domain", factory)`` from their own code before calling the toolkit;
- an entry point in their package's metadata, group ``unipred.envs``
  (``my_domain = "my_pkg.my_env:MyEnv"``);
- a module path instead of a name: ``make_env("my_pkg.my_env:MyEnv")`` or ``make_env("my_pkg.my_env")``
  (the module's ``make_env`` function, else its only ``Env`` subclass).
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any, cast

from unipred_pddl.errors import InputError

from .base import Env

EnvFactory = Callable[..., Env]

_BUILTIN: dict[str, str] = {
    "table_clean": "envs2d.table_clean:TableCleanEnv",
    "table_clean_image": "envs2d.table_clean:TableCleanImageEnv",
    "blocks": "envs2d.blocks:BlocksEnv",
    "satellites": "envs2d.satellites:SatellitesEnv",
    "tools": "envs2d.tools",
    "packing": "envs2d.packing",
}
_REGISTERED: dict[str, EnvFactory | str] = {}
ENTRY_POINT_GROUP = "unipred.envs"


class UnknownEnvError(InputError, KeyError):
    """No environment of that name (or the named module does not give exactly one).

    Bad input to the command line (exit code 2); still a ``KeyError`` for code that looks names up."""

    def __str__(self) -> str:
        return str(self.args[0])


def register_env(name: str, factory: EnvFactory | str) -> None:
    """Make ``make_env(name)`` build ``factory(**kwargs)`` (a callable or a ``module:attr`` path)."""
    _REGISTERED[name] = factory


def available_envs() -> list[str]:
    names = set(_BUILTIN) | set(_REGISTERED)
    names |= {ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)}
    return sorted(names)


def _resolve_path(path: str) -> EnvFactory:
    mod_name, _, attr = path.partition(":")
    module = importlib.import_module(mod_name)
    if attr:
        factory = getattr(module, attr, None)
        if not callable(factory):
            raise UnknownEnvError(f"module {mod_name} has no environment class or factory {attr!r}")
        return cast(EnvFactory, factory)
    if callable(getattr(module, "make_env", None)):
        return cast(EnvFactory, module.make_env)
    classes = [c for _, c in inspect.getmembers(module, inspect.isclass)
               if issubclass(c, Env) and c.__module__ == module.__name__ and not inspect.isabstract(c)]
    if len(classes) != 1:
        raise UnknownEnvError(f"module {mod_name} defines {len(classes)} Env classes; name one as "
                              f"{mod_name}:ClassName")
    return classes[0]


def env_factory(name: str) -> EnvFactory:
    if name in _REGISTERED:
        f = _REGISTERED[name]
        return _resolve_path(f) if isinstance(f, str) else f
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            return cast(EnvFactory, ep.load())
    if name in _BUILTIN:
        return _resolve_path(_BUILTIN[name])
    if "." in name or ":" in name:
        try:
            return _resolve_path(name)
        except ModuleNotFoundError as e:
            raise UnknownEnvError(f"cannot import environment module {name!r} ({e})") from None
    raise UnknownEnvError(f"unknown environment {name!r}; known: {', '.join(available_envs())} "
                          "(or register one with envs2d.register_env, or give module:Class)")


def make_env(name: str, **kwargs: Any) -> Env:
    return env_factory(name)(**kwargs)
