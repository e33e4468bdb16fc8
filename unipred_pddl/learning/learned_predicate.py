"""One record for a learned basic predicate, from invention through selection into the model.

A ``LearnedPredicate`` is what invention accepts and what selection and the model consume: the core
``Predicate`` (kind ``BASIC``), the effect hypothesis whose loss it was trained on, the trained
classifier and the losses. Selection reads only the predicate and the hypothesis (its classifier
has already grounded the demonstrations), so tests and tools may build records without one.

On disk (``save_predicates`` / ``load_predicates``) a folder holds ``predicates.json`` (signatures,
hypotheses, losses, where each classifier lies) and one classifier file per predicate, written
through the classifier's own ``save``/``load`` (state dicts, robust to code changes).
"""

from __future__ import annotations

import importlib
import json
import math
import os
import pickle
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from unipred_pddl.data import State
from unipred_pddl.errors import InputError
from unipred_pddl.logic import GroundAtom, Object, Predicate, PredicateKind, Variable

from .effects import EffectHypothesis
from .operators import StateGrounder, classifier_grounder

PREDICATES_FILE = "predicates.json"


class PredicateFolderError(InputError, ValueError):
    """A saved predicate folder that cannot be read (missing, truncated, of another version)."""


@dataclass(frozen=True)
class LearnedPredicate:
    """An invented basic predicate with its effect hypothesis, classifier and losses."""

    predicate: Predicate
    hypothesis: EffectHypothesis
    classifier: Any = None  # a LearnedClassifier, or anything ``as_grounder`` accepts; None: not needed
    val_loss: float = math.nan
    train_loss: float = math.nan
    score: float = math.nan  # the invention score (0..100) of the validation loss

    @property
    def name(self) -> str:
        return self.predicate.name

    def grounder(self) -> StateGrounder:
        """Ground this predicate in a batch of states with its classifier."""
        if self.classifier is None:
            raise ValueError(f"predicate {self.name} has no classifier to ground states with")
        return as_grounder(self.predicate, self.classifier)

    def ground(self, states: Sequence[State]) -> list[frozenset[GroundAtom]]:
        return self.grounder()(states)

    def renamed(self, name: str) -> LearnedPredicate:
        """The same record under another name (the classifier's predicate follows)."""
        pred = replace(self.predicate, name=name)
        if self.classifier is not None and hasattr(self.classifier, "predicate"):
            self.classifier.predicate = pred
        return replace(self, predicate=pred)


def as_grounder(pred: Predicate, classifier: Any) -> StateGrounder:
    """A ``StateGrounder`` for ``pred`` from what a classifier offers: ``probabilities_batch(states)``
    with a ``threshold`` (``learning.classifiers.LearnedClassifier``: one forward pass for all
    states), ``ground_states(states)``, ``holds(state, objects)``, or a callable ``(state, objects)``."""
    batch = getattr(classifier, "probabilities_batch", None)
    if callable(batch):
        thr = float(getattr(classifier, "threshold", 0.5))

        def run(states: Sequence[State]) -> list[frozenset[GroundAtom]]:
            return [frozenset(GroundAtom(pred, tuple(c)) for c, p in zip(gs, ps, strict=True) if p >= thr)
                    for gs, ps in batch(list(states))]

        return run
    ground_states = getattr(classifier, "ground_states", None)
    if callable(ground_states):
        grounder: StateGrounder = ground_states
        return grounder
    holds = getattr(classifier, "holds", None)
    if callable(holds):
        return classifier_grounder(pred, holds)
    if callable(classifier):
        fn: Callable[[State, tuple[Object, ...]], bool] = classifier
        return classifier_grounder(pred, fn)
    raise TypeError(f"{pred.name}: classifier {type(classifier).__name__} offers no way to ground states")


# -- disk -------------------------------------------------------------------------------------------------

def save_predicates(preds: Sequence[LearnedPredicate], folder: Path | str) -> Path:
    """Write ``preds`` to ``folder``: ``predicates.json`` and one classifier file each (``<name>.pt``
    through the classifier's ``save``; a classifier without one is pickled). A classifier file that
    already exists is kept, so saving a growing pool after every iteration writes only what is new;
    ``predicates.json`` is replaced atomically."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for b in preds:
        clf = b.classifier
        cls = type(clf)
        if clf is None:
            how: dict[str, str] = {"kind": "none"}
        elif callable(getattr(clf, "save", None)) and callable(getattr(cls, "load", None)):
            how = {"kind": "saved", "class": f"{cls.__module__}:{cls.__qualname__}", "file": f"{b.name}.pt"}
            if not (folder / how["file"]).exists():
                clf.save(folder / how["file"])
        else:
            how = {"kind": "pickle", "file": f"{b.name}.pkl"}
            with open(folder / how["file"], "wb") as fh:
                pickle.dump(clf, fh, protocol=4)
        entries.append({"name": b.name, "parameters": [[v.name, list(v.types)] for v in b.predicate.parameters],
                        "hypothesis": b.hypothesis.to_json(), "val_loss": _num(b.val_loss),
                        "train_loss": _num(b.train_loss), "score": _num(b.score), "classifier": how})
    tmp = folder / (PREDICATES_FILE + ".tmp")
    tmp.write_text(json.dumps(entries, indent=1) + "\n")
    os.replace(tmp, folder / PREDICATES_FILE)
    return folder


def load_predicates(folder: Path | str) -> list[LearnedPredicate]:
    """Read what ``save_predicates`` wrote; raises ``FileNotFoundError`` for a folder without
    ``predicates.json`` and ``PredicateFolderError`` for one that cannot be read."""
    folder = Path(folder)
    path = folder / PREDICATES_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{folder}: no {PREDICATES_FILE}")
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise PredicateFolderError(f"{path}: cannot be read ({err})") from None
    out = []
    for k, e in enumerate(doc):
        pred = Predicate(e["name"], tuple(Variable(n, tuple(t)) for n, t in e["parameters"]), PredicateKind.BASIC)
        clf = _load_classifier(folder, e["classifier"], f"{path}: entry {k} ({e['name']})")
        if clf is not None and hasattr(clf, "predicate"):  # the record's predicate is the one to ground
            clf.predicate = pred
        out.append(LearnedPredicate(pred, EffectHypothesis.from_json(e["hypothesis"]), clf,
                                    _float(e.get("val_loss")), _float(e.get("train_loss")), _float(e.get("score"))))
    return out


def _load_classifier(folder: Path, how: dict[str, str], where: str) -> Any:
    try:
        if how["kind"] == "none":
            return None
        if how["kind"] == "saved":
            mod, _, qual = how["class"].partition(":")
            return getattr(importlib.import_module(mod), qual).load(folder / how["file"])
        with open(folder / how["file"], "rb") as fh:
            return pickle.load(fh)
    except Exception as err:  # a file of another code version: say which one
        raise PredicateFolderError(f"{where}: cannot load its classifier {how.get('file')} "
                                   f"({type(err).__name__}: {err})") from None


def _num(x: float) -> float | None:
    return None if math.isnan(x) else x


def _float(x: Any) -> float:
    return math.nan if x is None else float(x)
