"""Types, objects and variables.

Types form a hierarchy that may have several parents per type: PDDL's
``t - (either a b)`` in a ``:types`` block declares ``t`` as a subtype of both
``a`` and ``b`` (conjunctive reading, as VAL reads it). Parameters typed
``(either a b)`` accept an object of any of the listed types (disjunctive).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

OBJECT_TYPE = "object"


@dataclass(frozen=True, slots=True)
class Type:
    """A named type. ``feature_names`` is used by environments for per-object features."""

    name: str
    parents: tuple[str, ...] = (OBJECT_TYPE,)
    feature_names: tuple[str, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        if self.name == OBJECT_TYPE and self.parents:
            object.__setattr__(self, "parents", ())

    def __str__(self) -> str:
        return self.name


ROOT_TYPE = Type(OBJECT_TYPE, ())


class TypeHierarchy:
    """Answers subtype questions over a fixed set of types (memoised ancestor sets)."""

    def __init__(self, types: Iterable[Type]) -> None:
        self._types: dict[str, Type] = {OBJECT_TYPE: ROOT_TYPE}
        for t in types:
            self._types[t.name] = t
        self._ancestors: dict[str, frozenset[str]] = {}
        for name in self._types:
            self._ancestors[name] = self._compute_ancestors(name, ())

    def _compute_ancestors(self, name: str, stack: tuple[str, ...]) -> frozenset[str]:
        if name in self._ancestors:
            return self._ancestors[name]
        if name in stack:
            raise ValueError(f"cyclic type hierarchy: {' -> '.join((*stack, name))}")
        t = self._types.get(name)
        result = {name, OBJECT_TYPE}
        if t is not None:
            for p in t.parents:
                result |= self._compute_ancestors(p, (*stack, name))
        return frozenset(result)

    @property
    def types(self) -> Mapping[str, Type]:
        return self._types

    def ancestors(self, name: str) -> frozenset[str]:
        """``name`` and every type it is a subtype of (always includes ``object``)."""
        got = self._ancestors.get(name)
        return got if got is not None else frozenset({name, OBJECT_TYPE})

    def is_subtype(self, name: str, of: str) -> bool:
        return of in self.ancestors(name)

    def object_has_type(self, obj: Object, type_names: tuple[str, ...]) -> bool:
        """True when ``obj`` belongs to any of ``type_names`` (an ``either`` is a disjunction)."""
        anc: set[str] = set()
        for t in obj.types:
            anc |= self.ancestors(t)
        return any(t in anc for t in type_names)


@dataclass(frozen=True, slots=True, order=True)
class Object:
    """A constant of a domain or an object of a problem. Several types = declared ``(either ...)``."""

    name: str
    types: tuple[str, ...] = (OBJECT_TYPE,)

    @property
    def type(self) -> str:
        return self.types[0]

    def __str__(self) -> str:
        return self.name

    def __repr__(self) -> str:
        return f"{self.name}:{'|'.join(self.types)}"


@dataclass(frozen=True, slots=True, order=True)
class Variable:
    """A typed variable; ``name`` keeps its leading ``?``. Several types = ``(either ...)``."""

    name: str
    types: tuple[str, ...] = (OBJECT_TYPE,)

    def __post_init__(self) -> None:
        if not self.name.startswith("?"):
            object.__setattr__(self, "name", "?" + self.name)

    @property
    def type(self) -> str:
        return self.types[0]

    def __str__(self) -> str:
        return self.name

    def __repr__(self) -> str:
        return f"{self.name}:{'|'.join(self.types)}"


Term = Object | Variable
