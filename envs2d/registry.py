"""Environments by name. Users add a domain without editing the package, in one of three ways:

- ``register_env("my_domain", factory)`` from their own code before calling the toolkit;
- an entry point in their package's metadata, group ``unipred.envs``
  (``my_domain = "my_pkg.my_env:MyEnv"``);
- a module path instead of a name: ``make_env("my_pkg.my_env:MyEnv")`` or ``make_env("my_pkg.my_env")``
  (the module's ``make_env`` function, else its only ``Env`` subclass).

``env_spec(domain)`` turns what a user gives as ``--domain`` into an ``EnvSpec``: the text itself,
how it resolves (registered, entry point, built in, module path) and, for a module path, the
folder that must be on ``sys.path`` for it to import (its *import root*). A learned model records
that spec, so ``unipred eval RUN`` rebuilds the same environment from any working directory with
``make_env_from_spec``. A recorded spec is only ever the text the user typed at ``learn``; the
import root only puts that folder on ``sys.path`` so the same module imports again. A module path
that does not import otherwise is also looked for in the working directory (``./sort_env.py``),
as ``python -m`` does.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
import sysconfig
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from importlib.metadata import entry_points
from pathlib import Path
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
    """The environment ``name`` (a registered name, an entry point, a built-in or a module path)
    builds; it remembers how it was built in ``env.env_spec``."""
    return make_env_from_spec(env_spec(name), **kwargs)


SPEC_KINDS = ("registered", "entry_point", "builtin", "module")


@dataclass(frozen=True)
class EnvSpec:
    """How to build an environment again: what the user gave as ``--domain`` and how it resolves.

    ``spec`` is that text; ``kind`` one of ``SPEC_KINDS``; ``import_root`` (module paths only) the
    folder that must be on ``sys.path`` for the module to import, ``None`` when it imports from the
    installation itself; ``name`` the environment's own ``Env.name`` once known."""

    spec: str
    kind: str
    import_root: str | None = None
    name: str | None = None

    def describe(self) -> str:
        """One line for the user: which environment, from what, imported from where."""
        head = f"{self.name} ({self.spec})" if self.name and self.name != self.spec else self.spec
        where = {"registered": "registered in this process", "entry_point": "entry point",
                 "builtin": "built in"}.get(self.kind)
        if self.kind == "module":
            where = f"imported from {self.import_root}" if self.import_root else "installed module"
        return f"{head}, {where}"

    def to_json(self) -> dict[str, Any]:
        return {"spec": self.spec, "kind": self.kind, "import_root": self.import_root, "name": self.name}

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> EnvSpec:
        """The spec recorded by ``to_json``; ``ValueError`` for a malformed record."""
        spec, kind = data.get("spec"), data.get("kind")
        root, name = data.get("import_root"), data.get("name")
        if not isinstance(spec, str) or not spec or kind not in SPEC_KINDS:
            raise ValueError(f"expected 'spec' (text) and 'kind' (one of {', '.join(SPEC_KINDS)}), got {dict(data)}")
        if (root is not None and not isinstance(root, str)) or (name is not None and not isinstance(name, str)):
            raise ValueError(f"'import_root' and 'name' must be text or null, got {dict(data)}")
        return EnvSpec(spec, str(kind), root, name)


def _kind_of(domain: str) -> str:
    """How ``domain`` resolves, in ``env_factory``'s order; ``UnknownEnvError`` when it does not."""
    if domain in _REGISTERED:
        return "registered"
    if any(ep.name == domain for ep in entry_points(group=ENTRY_POINT_GROUP)):
        return "entry_point"
    if domain in _BUILTIN:
        return "builtin"
    if "." in domain or ":" in domain:
        return "module"
    raise UnknownEnvError(f"unknown environment {domain!r}; known: {', '.join(available_envs())} "
                          "(or register one with envs2d.register_env, or give module:Class)")


def _installed_roots() -> set[Path]:
    paths = sysconfig.get_paths()
    return {Path(paths[k]).resolve() for k in ("stdlib", "platstdlib", "purelib", "platlib") if k in paths}


def import_root(module_name: str) -> str | None:
    """The folder that must be on ``sys.path`` for ``module_name`` to import: the one holding its
    top-level package or module file. ``None`` for a module of the installation (site-packages,
    the standard library) or one without a file. Imports the top-level module."""
    top = module_name.split(".")[0]
    try:
        spec = importlib.import_module(top).__spec__
    except ModuleNotFoundError as e:
        raise UnknownEnvError(f"cannot import environment module {module_name!r} ({e})") from None
    if spec is None:
        return None
    if spec.submodule_search_locations:  # a package (a namespace package too): its folder's parent
        root = Path(next(iter(spec.submodule_search_locations))).parent
    elif spec.origin and spec.has_location:
        root = Path(spec.origin).parent
    else:
        return None
    root = root.resolve()
    return None if root in _installed_roots() else str(root)


def env_spec(domain: str) -> EnvSpec:
    """What ``--domain DOMAIN`` means, resolved now: a registered name, an entry point, a built-in
    name or a module path (``pkg.mod:Class`` or ``pkg.mod``); for a module path also its import
    root. ``UnknownEnvError`` when it names no environment."""
    kind = _kind_of(domain)
    if kind != "module":
        return EnvSpec(domain, kind)
    module = domain.partition(":")[0]
    _look_in_working_directory(module)
    return EnvSpec(domain, kind, import_root(module))


def _look_in_working_directory(module: str) -> None:
    """Let ``sort_env:SortEnv`` name ``./sort_env.py`` (or a package folder ``./sort_env/``) as
    ``python -m`` would: put the working directory on ``sys.path`` when the module does not import
    otherwise and its file or folder is right there."""
    top = module.split(".")[0]
    if not top.isidentifier():
        return
    cwd = Path.cwd()
    if importlib.util.find_spec(top) is None and ((cwd / f"{top}.py").is_file() or (cwd / top).is_dir()):
        sys.path.insert(0, str(cwd))


def make_env_from_spec(spec: EnvSpec, **kwargs: Any) -> Env:
    """Build the environment ``spec`` describes. A module path with an import root puts that folder
    at the front of ``sys.path`` first (it is where the module imported from when the spec was
    made); a recorded spec whose folder is gone, or a name that is no longer registered, is an
    ``UnknownEnvError`` that says what to pass instead."""
    if spec.kind == "module" and spec.import_root is not None:
        root = Path(spec.import_root)
        if root.is_dir():
            if str(root) not in sys.path:
                sys.path.insert(0, str(root))
        elif importlib.util.find_spec(spec.spec.partition(":")[0].split(".")[0]) is None:
            raise UnknownEnvError(f"environment {spec.spec!r} was imported from {root}, which no longer exists; "
                                  "give --domain with a name or module path that imports now")
    try:
        factory = env_factory(spec.spec)
    except UnknownEnvError as e:
        if spec.kind == "registered":
            raise UnknownEnvError(f"{e}; {spec.spec!r} was registered with envs2d.register_env in the process "
                                  "that made it: register it again, or give --domain module:Class") from None
        raise
    env = factory(**kwargs)
    if not isinstance(env, Env):
        raise UnknownEnvError(f"{spec.spec!r} built a {type(env).__name__}, not an envs2d.Env")
    env.env_spec = replace(spec, name=env.name)
    return env
