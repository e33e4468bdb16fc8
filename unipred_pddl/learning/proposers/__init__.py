"""Proposers of effect hypotheses (``enumerate`` here; ``llm`` / ``offline`` plug into the same interface)."""

from .base import (
    ControllerStats,
    DatasetStats,
    History,
    HistoryEntry,
    Proposer,
    ProposerContext,
    build_context,
    dataset_stats,
)

__all__ = ["ControllerStats", "DatasetStats", "History", "HistoryEntry", "Proposer", "ProposerContext",
           "build_context", "dataset_stats"]
