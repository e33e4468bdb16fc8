"""Learning: effect hypotheses, the effect loss, encoders, batched classifier training, proposers,
predicate invention (and, from other modules, selection, operators, samplers, the pipeline).

Importing this package needs only numpy; the torch-based parts load on first use
(``from unipred_pddl.learning import train_hypotheses`` imports torch then).
"""

from __future__ import annotations

import importlib
from typing import Any

from .effects import ControllerEffect, EffectHypothesis, EffectKind, arg_maps, check_hypothesis
from .grounding_index import DatasetIndex, SignatureGroundings, ground_effect_vectors
from .proposers.base import (
    ControllerStats,
    DatasetStats,
    History,
    HistoryEntry,
    Proposer,
    ProposerContext,
    build_context,
    dataset_stats,
)

_LAZY = {
    # loss.py
    "LossConfig": "loss", "bernoulli_js": "loss", "effect_loss": "loss", "score_from_loss": "loss",
    "group_scores": "loss",
    # encoders.py
    "FeatureExtractor": "encoders", "EncoderConfig": "encoders", "VectorEncoder": "encoders",
    "PointNetEncoder": "encoders", "CropCNNEncoder": "encoders", "DinoFeatureAdapter": "encoders",
    # classifiers.py
    "TrainConfig": "classifiers", "TrainResult": "classifiers", "LearnedClassifier": "classifiers",
    "train_hypotheses": "classifiers", "train_sequential": "classifiers", "Trainer": "classifiers",
    "PredicateNet": "classifiers",
    # invention.py
    "InventionConfig": "invention", "PredicatePool": "invention", "LearnedPredicate": "learned_predicate",
    "invent_predicates": "invention", "make_proposer": "invention",
    # proposers
    "EnumerateProposer": "proposers.enumerate", "EnumerateConfig": "proposers.enumerate",
}


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{mod}"), name)


__all__ = [
    "ControllerEffect", "ControllerStats", "DatasetIndex", "DatasetStats", "EffectHypothesis", "EffectKind",
    "History", "HistoryEntry", "Proposer", "ProposerContext", "SignatureGroundings", "arg_maps",
    "build_context", "check_hypothesis", "dataset_stats", "ground_effect_vectors", *_LAZY,
]
