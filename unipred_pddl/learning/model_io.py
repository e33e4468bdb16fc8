"""The learned model on disk as data: JSON for its signature, PDDL for its domain, weights for its
classifiers. Nothing a model folder holds is executed when it is read (no pickles).

``model.json`` carries the types (with feature names), the controllers, the given predicates with
their kinds, the derived forms and the samplers; ``domain.pddl`` the planning domain, read back by
``pddl_io`` and given the predicates' kinds again (PDDL has no goal/static/basic distinction);
``classifiers/`` the basic predicates (``learned_predicate.save_predicates``: JSON plus tensors
loaded with ``torch.load(weights_only=True)``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

from unipred_pddl.data import ControllerSpec
from unipred_pddl.logic import Predicate, PredicateKind, Type, Variable

T = TypeVar("T")


def type_to_json(t: Type) -> dict[str, Any]:
    return {"name": t.name, "parents": list(t.parents), "features": list(t.feature_names)}


def type_from_json(d: Mapping[str, Any]) -> Type:
    return Type(str(d["name"]), tuple(d["parents"]), tuple(d["features"]))


def predicate_to_json(p: Predicate) -> dict[str, Any]:
    return {"name": p.name, "parameters": [[v.name, list(v.types)] for v in p.parameters], "kind": p.kind.value}


def predicate_from_json(d: Mapping[str, Any]) -> Predicate:
    return Predicate(str(d["name"]), tuple(Variable(n, tuple(t)) for n, t in d["parameters"]),
                     PredicateKind(d["kind"]))


def controller_to_json(c: ControllerSpec) -> dict[str, Any]:
    return {"name": c.name, **c.to_json()}


def controller_from_json(d: Mapping[str, Any]) -> ControllerSpec:
    rest = {k: v for k, v in d.items() if k != "name"}
    return ControllerSpec.from_json(str(d["name"]), rest)


def with_predicates(obj: T, table: Mapping[str, Predicate]) -> T:
    """``obj`` (a domain, operator, formula, ...) with every predicate replaced by the one of the
    same name in ``table``: the kinds a PDDL file cannot say come back this way."""
    if isinstance(obj, Predicate):
        out: Any = table.get(obj.name, obj)
        return out
    if isinstance(obj, tuple):
        return type(obj)(with_predicates(x, table) for x in obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        changes = {f.name: with_predicates(getattr(obj, f.name), table) for f in dataclasses.fields(obj) if f.init}
        return dataclasses.replace(obj, **changes)
    return obj
