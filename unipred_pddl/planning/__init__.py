"""Planning: grounding, compiled derived closure, heuristics, GBFS/A*, plan validation.

Imports are lazy so that ``import unipred_pddl.planning`` stays cheap (no torch, nothing heavy).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

_EXPORTS = {
    "GroundTask": "grounding", "GroundOperator": "grounding", "GroundingError": "grounding",
    "ground": "grounding",
    "PlanResult": "search", "PlanStep": "search", "SearchConfig": "search", "SearchStats": "search",
    "plan": "search", "search_ground": "search",
    "make_heuristic": "heuristics",
    "ValidationReport": "validate", "validate_plan": "validate", "ValReport": "validate",
    "run_val": "validate", "val_binary": "validate", "ValNotInstalledError": "validate",
}

__all__ = [
    "GroundOperator", "GroundTask", "GroundingError", "PlanResult", "PlanStep", "SearchConfig",
    "SearchStats", "ValNotInstalledError", "ValReport", "ValidationReport", "ground", "make_heuristic",
    "plan", "run_val", "search_ground", "val_binary", "validate_plan",
]

if TYPE_CHECKING:  # pragma: no cover
    from .grounding import GroundingError, GroundOperator, GroundTask, ground
    from .heuristics import make_heuristic
    from .search import PlanResult, PlanStep, SearchConfig, SearchStats, plan, search_ground
    from .validate import (
        ValidationReport,
        ValNotInstalledError,
        ValReport,
        run_val,
        val_binary,
        validate_plan,
    )


def __getattr__(name: str) -> Any:
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value
