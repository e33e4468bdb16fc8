"""Effect hypotheses (the paper's lifted effect vector Δ^ψ with argument mappings).

A hypothesis says, for a predicate over typed parameters, what every controller does to it: nothing,
add or delete, and — for add/delete — which controller argument fills each predicate argument. The
paper's footnote assumptions are built into the type:

1. a predicate appears at most once in an operator's effects: at most one ``ControllerEffect`` per
   controller;
2. ground effects touch only atoms over the controller's arguments: every predicate argument maps
   to a controller argument (distinct predicate arguments to distinct controller arguments, since
   groundings use distinct objects) — with one principled exception, the *exclusive add* below.

**Exclusive adds** (the functional-predicate pattern of PDDL, ``at(robot, loc)``, ``sees(s, t)``):
``ControllerEffect(C, ADD, arg_map, exclusive=j)`` adds ``ψ(args[arg_map])`` and deletes
``ψ(x)`` for every grounding ``x`` that agrees with ``args[arg_map]`` on every parameter but ``j``
(the *free* parameter) and has another object at ``j`` — in PDDL
``(forall (?o - T_j) (not (ψ ... ?o ...)))`` then ``(ψ ... ?t ...)`` (deletes apply before adds).
Only an add can be exclusive: the negation of an exclusive add would delete ``¬ψ(args)`` and *add*
``¬ψ(x)`` for every other object, which is not a delete-then-add pattern, so ``negated()`` of a
hypothesis with an exclusive effect raises instead of inventing a second kind of effect. The
deleted atoms need not have been true (most were false already): the loss asks them to be false
after the step and nothing else (entry ``FALSE_AFTER`` in the ground effect vector).

``scope`` supports bottom-up search over partial effect vectors (the ``enumerate`` proposer): a
hypothesis whose ``scope`` is a tuple of controller names speaks only about those controllers, and
its loss is computed on their transitions only; ``scope=None`` (a complete hypothesis) speaks about
every controller, and only complete hypotheses can be accepted into the predicate pool.

This module needs only numpy.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from functools import total_ordering
from typing import Any

from unipred_pddl.data import ControllerSpec
from unipred_pddl.logic import Predicate, PredicateKind, TypeHierarchy, Variable

FALSE_AFTER = -2
"""Ground effect vector entry of an atom an exclusive add deletes: false after the step (its value
before is not constrained). The other entries are +1 (added), -1 (deleted) and 0 (unaffected)."""


class EffectKind(IntEnum):
    """The entry δ_i of the lifted effect vector for one controller."""

    DELETE = -1
    NONE = 0
    ADD = 1


@total_ordering
@dataclass(frozen=True, slots=True)
class ControllerEffect:
    """Controller ``controller`` adds (``kind=ADD``) or deletes (``DELETE``) the atom
    ``ψ(args[arg_map[0]], ..., args[arg_map[k-1]])`` of its ground arguments ``args``.

    ``exclusive=j`` (adds only): the add also deletes every atom that differs from the added one
    only in predicate parameter ``j`` (see the module docstring). ``None``: a plain effect.
    """

    controller: str
    kind: EffectKind
    arg_map: tuple[int, ...]
    exclusive: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", EffectKind(int(self.kind)))
        object.__setattr__(self, "arg_map", tuple(int(i) for i in self.arg_map))
        if self.kind is EffectKind.NONE:
            raise ValueError(f"{self.controller}: a ControllerEffect is an add or a delete; "
                             "leave the controller out for no effect")
        if len(set(self.arg_map)) != len(self.arg_map) or any(i < 0 for i in self.arg_map):
            raise ValueError(f"{self.controller}: arg_map {self.arg_map} must be distinct non-negative "
                             "controller argument positions")
        if self.exclusive is not None:
            if isinstance(self.exclusive, bool):
                raise ValueError(f"{self.controller}: exclusive is a predicate parameter position "
                                 "(an int) or None, not a bool")
            object.__setattr__(self, "exclusive", int(self.exclusive))
            if self.kind is not EffectKind.ADD:
                raise ValueError(f"{self.controller}: only an add can be exclusive (got a delete with "
                                 f"exclusive={self.exclusive})")
            if not 0 <= self.exclusive < len(self.arg_map):
                raise ValueError(f"{self.controller}: exclusive={self.exclusive} is not a parameter position "
                                 f"of a predicate with {len(self.arg_map)} parameters")

    def __setstate__(self, state: Sequence[Any]) -> None:
        # pickles of earlier versions hold (controller, kind, arg_map)
        names = ("controller", "kind", "arg_map", "exclusive")
        for n, v in zip(names, (*state, None)[:4], strict=False):
            object.__setattr__(self, n, v)

    @property
    def is_exclusive(self) -> bool:
        return self.exclusive is not None

    def sort_key(self) -> tuple[str, int, tuple[int, ...], int]:
        return (self.controller, int(self.kind), self.arg_map, -1 if self.exclusive is None else self.exclusive)

    def __lt__(self, other: object) -> bool:
        if not isinstance(other, ControllerEffect):
            return NotImplemented
        return self.sort_key() < other.sort_key()

    def plain(self) -> ControllerEffect:
        """The same add or delete without exclusivity."""
        return ControllerEffect(self.controller, self.kind, self.arg_map)

    def to_json(self) -> list[Any]:
        """``[controller, kind, arg_map]`` (plain: the format of every earlier version) or
        ``[controller, kind, arg_map, exclusive]``."""
        row: list[Any] = [self.controller, int(self.kind), list(self.arg_map)]
        if self.exclusive is not None:
            row.append(self.exclusive)
        return row

    @staticmethod
    def from_json(row: Sequence[Any]) -> ControllerEffect:
        if len(row) not in (3, 4):
            raise ValueError(f"an effect is [controller, kind, arg_map] or [controller, kind, arg_map, exclusive], "
                             f"got {list(row)!r}")
        excl = row[3] if len(row) == 4 else None
        return ControllerEffect(str(row[0]), EffectKind(int(row[1])), tuple(row[2]),
                                None if excl is None else int(excl))

    def describe(self) -> str:
        """``pick+[0, 1]``; an exclusive add ``move-to+[0, 1]!x1`` (exclusive in parameter ?x1)."""
        excl = "" if self.exclusive is None else f"!x{self.exclusive}"
        return f"{self.controller}{'+' if self.kind > 0 else '-'}{list(self.arg_map)}{excl}"


@dataclass(frozen=True, slots=True)
class EffectHypothesis:
    """A predicate signature and its effects per controller (controllers not listed: no effect).

    ``types`` are the predicate's parameter types. ``effects`` is sorted by controller name and has
    at most one entry per controller. ``scope`` is ``None`` (complete: every controller not listed
    has no effect) or the sorted controller names the hypothesis speaks about (partial).
    """

    types: tuple[str, ...]
    effects: tuple[ControllerEffect, ...] = ()
    scope: tuple[str, ...] | None = None
    origin: str = field(default="", compare=False)  # who proposed it (informational only)

    def __post_init__(self) -> None:
        object.__setattr__(self, "types", tuple(self.types))
        effs = tuple(sorted(self.effects, key=ControllerEffect.sort_key))
        object.__setattr__(self, "effects", effs)
        names = [e.controller for e in effs]
        if len(set(names)) != len(names):
            raise ValueError(f"hypothesis over {self.types}: more than one effect for a controller "
                             f"({names}); a predicate appears at most once in an operator's effects")
        for e in effs:
            if len(e.arg_map) != len(self.types):
                raise ValueError(f"{e.controller}: arg_map {e.arg_map} has {len(e.arg_map)} entries, "
                                 f"the predicate has {len(self.types)} parameters")
        if self.scope is not None:
            scope = tuple(sorted(set(self.scope)))
            object.__setattr__(self, "scope", scope)
            missing = [n for n in names if n not in scope]
            if missing:
                raise ValueError(f"effects on {missing} lie outside the hypothesis scope {scope}")

    # -- queries ------------------------------------------------------------------------------
    @property
    def arity(self) -> int:
        return len(self.types)

    @property
    def is_complete(self) -> bool:
        return self.scope is None

    @property
    def has_exclusive(self) -> bool:
        """Whether some effect is an exclusive add."""
        return any(e.exclusive is not None for e in self.effects)

    @property
    def is_trivial(self) -> bool:
        """No add and no delete anywhere: a constant classifier satisfies it (never accepted)."""
        return not self.effects

    def effect_of(self, controller: str) -> ControllerEffect | None:
        for e in self.effects:
            if e.controller == controller:
                return e
        return None

    def covers(self, controller: str) -> bool:
        """Whether the hypothesis constrains the transitions of ``controller``."""
        return self.scope is None or controller in self.scope

    def vector(self, controllers: Sequence[str]) -> tuple[int, ...]:
        """The lifted effect vector Δ^ψ ∈ {-1, 0, 1}^M over ``controllers`` (mappings dropped)."""
        return tuple(int(e.kind) if (e := self.effect_of(c)) else 0 for c in controllers)

    def with_scope(self, scope: Iterable[str] | None) -> EffectHypothesis:
        return EffectHypothesis(self.types, self.effects, None if scope is None else tuple(scope), self.origin)

    def negated(self) -> EffectHypothesis:
        """The hypothesis of ¬ψ: every add becomes a delete and vice versa.

        Raises ``ValueError`` for a hypothesis with an exclusive add, whose negation (delete here,
        add for every other object) is not an effect of this method (module docstring).
        """
        if self.has_exclusive:
            raise ValueError(f"hypothesis {self.describe()}: the negation of an exclusive add is not a "
                             "representable effect (it would add the atoms of every other object)")
        return EffectHypothesis(self.types, tuple(
            ControllerEffect(e.controller, EffectKind(-int(e.kind)), e.arg_map) for e in self.effects),
            self.scope, self.origin)

    def permuted(self, perm: Sequence[int]) -> EffectHypothesis:
        """The same relation with parameters reordered: new parameter i is old parameter perm[i]."""
        perm = tuple(perm)
        return EffectHypothesis(tuple(self.types[p] for p in perm), tuple(
            ControllerEffect(e.controller, e.kind, tuple(e.arg_map[p] for p in perm),
                             None if e.exclusive is None else perm.index(e.exclusive))
            for e in self.effects), self.scope, self.origin)

    def canonical(self) -> EffectHypothesis:
        """A fixed representative among parameter orders that describe the same relation.

        Parameters are ordered by type name; among orders that keep the types (same-type
        parameters), the one with the smallest effect key wins. Two hypotheses describe the same
        relation up to argument order exactly when their canonical forms are equal.
        """
        best: EffectHypothesis | None = None
        for perm in itertools.permutations(range(self.arity)):
            cand = self.permuted(perm)
            if list(cand.types) != sorted(cand.types):
                continue
            if best is None or cand._effect_key() < best._effect_key():
                best = cand
        return best if best is not None else self

    def _effect_key(self) -> tuple:
        return tuple(e.sort_key() for e in self.effects)

    @property
    def key(self) -> str:
        """A stable text identity (JSON of the canonical fields) for histories and checkpoints."""
        return json.dumps(self.to_json(), sort_keys=True, separators=(",", ":"))

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.key.encode()).hexdigest()[:8]

    def default_name(self) -> str:
        """A deterministic predicate name, e.g. ``p-robot-toy-3fa2c1d0``."""
        return "-".join(("p", *self.types, self.digest))

    def predicate(self, name: str | None = None) -> Predicate:
        """The core predicate (kind ``BASIC``) this hypothesis invents."""
        from .naming import parameter_names

        params = tuple(Variable(n, (t,)) for n, t in zip(parameter_names(self.types), self.types, strict=True))
        return Predicate(name or self.default_name(), params, PredicateKind.BASIC)

    def describe(self) -> str:
        """Human-readable: ``(robot toy): pick+[0, 1] place-[0, 1]``; an exclusive add in parameter
        ``?x1`` reads ``move-to+[0, 1]!x1``."""
        parts = [e.describe() for e in self.effects]
        scope = "" if self.scope is None else f" [scope: {', '.join(self.scope)}]"
        return f"({' '.join(self.types)}): {' '.join(parts) or 'no effects'}{scope}"

    # -- JSON ---------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        # a plain effect keeps the three-entry form, so keys, digests and names of hypotheses
        # without exclusive adds are those of earlier versions (checkpoints stay valid)
        return {"types": list(self.types),
                "effects": [e.to_json() for e in self.effects],
                "scope": None if self.scope is None else list(self.scope)}

    @staticmethod
    def from_json(d: Mapping[str, Any], origin: str = "") -> EffectHypothesis:
        return EffectHypothesis(tuple(d["types"]), tuple(ControllerEffect.from_json(r) for r in d["effects"]),
                                None if d.get("scope") is None else tuple(d["scope"]), origin)


def check_hypothesis(h: EffectHypothesis, controllers: Sequence[ControllerSpec],
                     hierarchy: TypeHierarchy) -> None:
    """Raise ``ValueError`` (saying which controller and argument) unless every effect of ``h``
    names a known controller and maps each predicate parameter to a controller argument whose
    objects can have the parameter's type."""
    by_name = {c.name: c for c in controllers}
    for e in h.effects:
        c = by_name.get(e.controller)
        if c is None:
            raise ValueError(f"hypothesis {h.describe()}: unknown controller {e.controller!r}")
        for j, i in enumerate(e.arg_map):
            if i >= len(c.arg_types):
                raise ValueError(f"hypothesis {h.describe()}: {c.name} has {len(c.arg_types)} arguments, "
                                 f"parameter {j} maps to argument {i}")
            if not compatible(c.arg_types[i], h.types[j], hierarchy):
                raise ValueError(f"hypothesis {h.describe()}: parameter {j} ({h.types[j]}) maps to "
                                 f"{c.name} argument {i} of type {c.arg_types[i]}")
    if h.scope is not None:
        for n in h.scope:
            if n not in by_name:
                raise ValueError(f"hypothesis {h.describe()}: unknown controller {n!r} in scope")


def compatible(arg_type: str, param_type: str, hierarchy: TypeHierarchy) -> bool:
    """Can an object passed as a controller argument of ``arg_type`` fill a ``param_type`` slot?
    (Either is a subtype of the other: the ground check happens per transition.)"""
    return hierarchy.is_subtype(arg_type, param_type) or hierarchy.is_subtype(param_type, arg_type)


def arg_maps(param_types: Sequence[str], controller: ControllerSpec,
             hierarchy: TypeHierarchy) -> list[tuple[int, ...]]:
    """Every injective map of predicate parameters to type-compatible controller arguments."""
    pools = [[i for i, t in enumerate(controller.arg_types) if compatible(t, pt, hierarchy)]
             for pt in param_types]
    return [m for m in itertools.product(*pools) if len(set(m)) == len(m)]
