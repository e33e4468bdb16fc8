"""One serialiser for every config class: dataclass trees to JSON-ready values and back.

``config_to_json`` turns nested frozen dataclasses into dicts (tuples become lists, mappings dicts
with sorted keys); ``config_from_json(cls, d)`` rebuilds ``cls`` from such a dict by reading the
class's type hints (nested configs, ``tuple[...]``, ``Mapping[str, Config]``, optional values).
Missing keys take their defaults; an unknown key or a value of the wrong kind raises
``ConfigError`` naming its path, e.g. ``LearnConfig.invention.train.epoch``.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Mapping
from dataclasses import fields, is_dataclass
from typing import Any, TypeVar

from unipred_pddl.errors import InputError


class ConfigError(InputError, ValueError):
    """A configuration value or key that is not valid; the message names its path."""


C = TypeVar("C")


def config_to_json(cfg: Any) -> Any:
    """A config (any dataclass tree) as JSON-ready values: tuples become lists, mappings dicts."""
    if is_dataclass(cfg) and not isinstance(cfg, type):
        return {f.name: config_to_json(getattr(cfg, f.name)) for f in fields(cfg)}
    if isinstance(cfg, Mapping):
        return {str(k): config_to_json(v) for k, v in sorted(cfg.items())}
    if isinstance(cfg, (list, tuple)):
        return [config_to_json(v) for v in cfg]
    return cfg


def config_from_json(cls: type[C], d: Any, path: str = "") -> C:
    """Rebuild a ``cls`` config from ``config_to_json`` output. Missing keys take their defaults;
    an unknown key or a value of the wrong kind raises ``ConfigError`` with its path."""
    return typing.cast(C, _from_json(cls, d, path or cls.__name__))


def _from_json(tp: Any, v: Any, path: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if v is None and type(None) in args:
            return None
        rest = [a for a in args if a is not type(None)]
        return _from_json(rest[0], v, path) if len(rest) == 1 else v
    if is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(v, Mapping):
            raise ConfigError(f"{path}: expected a table of {tp.__name__} options, got {type(v).__name__}")
        hints = typing.get_type_hints(tp)
        known = {f.name for f in fields(tp) if f.init}
        unknown = sorted(set(v) - known)
        if unknown:
            raise ConfigError(f"{path}: unknown option{'s' if len(unknown) > 1 else ''} "
                              f"{', '.join(unknown)} (known: {', '.join(sorted(known))})")
        kwargs = {k: _from_json(hints[k], x, f"{path}.{k}") for k, x in v.items()}
        try:
            return tp(**kwargs)
        except ConfigError:
            raise
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{path}: {e}") from None
    if origin is tuple:
        if not isinstance(v, (list, tuple)):
            raise ConfigError(f"{path}: expected a list, got {type(v).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_from_json(args[0], x, f"{path}[{i}]") for i, x in enumerate(v))
        return tuple(_from_json(a, x, f"{path}[{i}]") for i, (a, x) in enumerate(zip(args, v, strict=False)))
    if origin in (Mapping, dict, typing.Mapping) or tp is dict:
        if not isinstance(v, Mapping):
            raise ConfigError(f"{path}: expected a table, got {type(v).__name__}")
        val_t = args[1] if len(args) == 2 else Any
        return {k: _from_json(val_t, x, f"{path}.{k}") for k, x in v.items()}
    if tp is float and isinstance(v, int) and not isinstance(v, bool):
        return float(v)
    if tp in (int, float, str, bool) and not isinstance(v, tp):
        raise ConfigError(f"{path}: expected {tp.__name__}, got {v!r}")
    return v
