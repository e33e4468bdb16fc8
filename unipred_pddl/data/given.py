"""What a learner is given about a domain, and the simulator a learned model plans in.

``GivenDomain`` is everything the method may read besides the demonstrations: the domain's name,
its types (with feature names), its controllers (typed signatures and parameter boxes) and the
given goal and static predicates with their classifiers, plus the partial PDDL file when the domain
ships one. It has no oracle, no oracle PDDL and no hidden simulator state, so code that receives a
``GivenDomain`` cannot reach them. An environment gives its view with ``env.given_domain()``.

``Simulator`` is what bilevel planning uses of an environment: observing a state as the sensors
would, stepping a controller, and checking the goal with the given goal classifiers.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from unipred_pddl.logic import Object, Predicate, Type

from .controllers import ControllerSpec
from .dataset import Dataset
from .state import Action, GoalAtom, State

GivenClassifier = Callable[[State, tuple[Object, ...]], bool]
"""``holds(state, objects)`` of a given goal or static predicate."""

DemoSource = Callable[..., tuple[Dataset, dict[str, object]]]
"""``demos(split, n, seed) -> (dataset, info)``: ``n`` demonstrations of tasks from ``split``.
Called with ``probes=k`` when the config asks for ``k`` probes per demonstration
(``DataConfig.probes``), and ``probe_walk=w`` when they come in walks of ``w`` > 1; a source that
cannot probe need not take the keywords."""


@dataclass(frozen=True)
class GivenDomain:
    """The inputs of learning about one domain (see the module docstring)."""

    name: str
    types: tuple[Type, ...]
    controllers: tuple[ControllerSpec, ...]
    given_predicates: tuple[Predicate, ...]  # goal and static predicates only
    given_classifiers: Mapping[str, GivenClassifier] = field(default_factory=dict)
    partial_pddl_path: Path | None = None

    def __post_init__(self) -> None:
        missing = [p.name for p in self.given_predicates if p.name not in self.given_classifiers]
        if missing:
            raise ValueError(f"domain {self.name}: no classifier for the given predicates {missing}")


class Simulator(Protocol):
    """The environment as bilevel planning sees it."""

    @property
    def name(self) -> str: ...

    @property
    def types(self) -> tuple[Type, ...]: ...

    def controller(self, name: str) -> ControllerSpec: ...

    def observe(self, state: State) -> State: ...

    def step(self, state: State, action: Action) -> State: ...

    def goal_reached(self, state: State, goal: Iterable[GoalAtom]) -> bool: ...
