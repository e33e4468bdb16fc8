"""One record for a learned basic predicate, from invention through selection into the model.

A ``LearnedPredicate`` is what invention accepts and what selection and the model consume: the core
``Predicate`` (kind ``BASIC``), the effect hypothesis whose loss it was trained on, the trained
classifier and the losses. Selection reads only the predicate and the hypothesis (its classifier
has already grounded the demonstrations), so tests and tools may build records without one.

On disk (``save_predicates`` / ``load_predicates``) a folder holds ``predicates.json`` (signatures,
hypotheses, losses, where each classifier lies) and one classifier file per predicate, written
through the classifier's own ``save``/``load`` (JSON and tensors, robust to code changes). Reading
a folder runs no code it names: a classifier class must be registered
(``register_classifier_class``; ``LearnedClassifier`` is), never imported by the name in the file.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

from unipred_pddl.data import State
from unipred_pddl.errors import InputError
from unipred_pddl.logic import GroundAtom, Object, Predicate, PredicateKind, Variable

from .effects import EffectHypothesis
from .operators import StateGrounder, classifier_grounder

PREDICATES_FILE = "predicates.json"
C = TypeVar("C")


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
    through the classifier's ``save``; its class must be registered). A classifier file that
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
        else:
            key = _class_key(cls)
            if _registered(key) is None:
                raise TypeError(f"predicate {b.name}: classifier class {key} is not registered "
                                "(register_classifier_class) and cannot be saved")
            how = {"kind": "saved", "class": key, "file": f"{b.name}.pt"}
            if not (folder / how["file"]).exists():
                clf.save(folder / how["file"])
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


_CLASSIFIER_LOADERS: dict[str, Callable[[Path], Any]] = {}
_BUILT_IN = "unipred_pddl.learning.classifiers:LearnedClassifier"


def register_classifier_class(cls: type[C]) -> type[C]:
    """Allow ``load_predicates`` to load classifiers of ``cls`` (which has ``save(path)`` and a
    static ``load(path)``); usable as a class decorator."""
    load = getattr(cls, "load", None)
    if not (callable(getattr(cls, "save", None)) and callable(load)):
        raise TypeError(f"{cls.__qualname__}: a classifier class needs save(path) and a static load(path)")
    _CLASSIFIER_LOADERS[_class_key(cls)] = load
    return cls


def _class_key(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _registered(key: str) -> Callable[[Path], Any] | None:
    """The ``load`` of a registered classifier class (the built-in one is registered on first use)."""
    if key == _BUILT_IN and key not in _CLASSIFIER_LOADERS:
        from .classifiers import LearnedClassifier

        _CLASSIFIER_LOADERS[key] = LearnedClassifier.load
    return _CLASSIFIER_LOADERS.get(key)


def _load_classifier(folder: Path, how: dict[str, str], where: str) -> Any:
    if how.get("kind") == "none":
        return None
    load = _registered(str(how.get("class"))) if how.get("kind") == "saved" else None
    if load is None:
        raise PredicateFolderError(f"{where}: classifier of kind {how.get('kind')!r}, class {how.get('class')!r} "
                                   "is not one this installation loads (only registered classifier classes are; "
                                   "pickles never are)")
    try:
        return load(folder / how["file"])
    except Exception as err:  # a file of another code version: say which one
        raise PredicateFolderError(f"{where}: cannot load its classifier {how.get('file')} "
                                   f"({type(err).__name__}: {err})") from None


def _num(x: float) -> float | None:
    return None if math.isnan(x) else x


def _float(x: Any) -> float:
    return math.nan if x is None else float(x)
