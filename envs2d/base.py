"""The environment contract every 2D domain implements, and what it gives learning and the oracle.

What the method may read: ``types`` (with feature names), ``controllers`` (typed signatures and
parameter boxes), ``given_predicates`` with ``classifiers`` (goal and static predicates only),
``partial_pddl_path``, ``sample_task`` / ``step`` / ``observe`` / ``render``. What it must not read:
``oracle()`` (oracle PDDL, oracle classifiers of the dynamic predicates, oracle samplers) — it is
for generating demonstrations and for evaluation only.

States are ``unipred_pddl.data.State``. ``step`` is deterministic: the same state and action give a
bit-identical next state. An env may keep simulator-only data in ``State.hidden``; ``observe``
strips it (and, in image modes, adds the rendered scene and crops). ``step`` raises ``ValueError``
for an action of the wrong arity or argument types or with parameters outside the controller's
box (clip samples with ``env.controller(name).params.clip``); an action that is well formed but
physically infeasible just leaves the world as physics has it.

Transitions are written per controller: ``controller_handlers()`` maps each controller name to a
handler that takes exactly that controller's objects and parameters (``ControllerHandler``);
``Env.step`` (handlers return the next state) and ``InPlaceEnv.step`` (handlers change a ``World``)
check the action and call its handler through ``call_handler``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np

from unipred_pddl.data import (
    Action,
    ControllerSpec,
    Dataset,
    GivenClassifier,
    GivenDomain,
    GoalAtom,
    ParamSpace,
    State,
    Trajectory,
)
from unipred_pddl.logic import Domain, Object, Predicate, PredicateKind, Type, Variable

from .world import FeatureDicts, World, feature_dicts, object_features, state_from_dicts

if TYPE_CHECKING:
    from PIL import Image

    from .families import TaskFamily
    from .registry import EnvSpec

Classifier = GivenClassifier
"""``holds(state, (o1, ..., ok))`` for one predicate (the type learning receives them as)."""

Sampler = Callable[[State, tuple[Object, ...], np.random.Generator], np.ndarray]
"""``params = sample(state, controller_objects, rng)`` for one controller."""

ControllerHandler = Callable[..., Any]
"""``handler(world, *objects, *params)``: the transition of one controller. After the world (for
``Env.step`` the ``State`` itself, and the handler returns the next state; for ``InPlaceEnv.step`` a
``World`` that the handler changes in place) come exactly the controller's arguments: its objects
(``Object``, in the order of ``ControllerSpec.arg_types``), then its continuous parameters (floats,
in the order of its parameter box)."""

_R = TypeVar("_R")

SPLITS = ("train", "test")
PDDL_ROOT = Path(__file__).resolve().parents[1] / "domains_pddl"

__all__ = [
    "PDDL_ROOT", "SPLITS", "Action", "Classifier", "ControllerHandler", "ControllerSpec", "Env", "EnvTask",
    "FeatureDicts", "InPlaceEnv", "Oracle", "ParamSpace", "Sampler", "State", "World", "call_handler",
    "feature_dicts", "feature_flag", "ground_atoms", "object_features", "predicate", "state_from_dicts",
]


def predicate(name: str, *arg_types: str, kind: PredicateKind = PredicateKind.BASIC) -> Predicate:
    """``predicate("in-box", "toy", "box", kind=GOAL)`` with variables ``?a0 ?a1``."""
    return Predicate(name, tuple(Variable(f"?a{i}", (t,)) for i, t in enumerate(arg_types)), kind)


@dataclass(frozen=True, eq=False)
class EnvTask:
    """One task: objects, initial (simulator) state and goal atoms."""

    domain: str
    split: str
    objects: tuple[Object, ...]
    init: State
    goal: tuple[GoalAtom, ...]
    name: str = ""
    meta: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Oracle:
    """Demonstration and evaluation only: never handed to learning."""

    domain_path: Path
    classifiers: Mapping[str, Classifier]
    samplers: Mapping[str, Sampler]


def feature_flag(feature: str, arg: int = 0, *, is_set: bool = True) -> Classifier:
    """The classifier "binary ``feature`` of argument ``arg`` is set" (> 0.5), or with ``is_set=False``
    "is unset" (< 0.5): ``holding(?r, ?b)`` is ``feature_flag("held", 1)``."""

    def holds(state: State, objs: tuple[Object, ...]) -> bool:
        value = state.get(objs[arg], feature)
        return value > 0.5 if is_set else value < 0.5

    return holds


def ground_atoms(
    state: State, predicates: Iterable[Predicate], classifiers: Mapping[str, Classifier]
) -> set[GoalAtom]:
    """Every atom of ``predicates`` over the state's objects (typed) that its classifier accepts."""
    out: set[GoalAtom] = set()
    for p in predicates:
        fn = classifiers[p.name]
        pools = [[o for o in state.objects if any(t in o.types for t in v.types)] for v in p.parameters]
        for combo in product(*pools):
            if len(set(combo)) < len(combo):
                continue
            if fn(state, combo):
                out.add((p.name, *(o.name for o in combo)))
    return out


class Env(ABC):
    """A 2D domain: types, controllers, given predicates, task distributions, physics, pictures."""

    name: ClassVar[str]
    types: tuple[Type, ...]
    controllers: tuple[ControllerSpec, ...]
    given_predicates: tuple[Predicate, ...]  # goal and static predicates only
    env_spec: EnvSpec | None = None
    """How this env was built (``envs2d.make_env`` sets it), so a model learned in it can rebuild it."""
    demo_random_ties: ClassVar[bool] = False
    """Whether the demonstrator's planner breaks ties between equally good choices at random
    (``OracleConfig.random_ties``). An env sets it where the planner's fixed order would make its
    demonstrations one-sided: Packing's would fill a box's left region before its right one and
    widen a narrow left region whenever it could."""

    # -- the method's view ------------------------------------------------------------------
    @property
    def pddl_dir(self) -> Path:
        return PDDL_ROOT / self.name

    @property
    def partial_pddl_path(self) -> Path:
        return self.pddl_dir / "partial.pddl"

    def partial_domain(self) -> Domain:
        """``partial.pddl`` read and checked against the env (``envs2d.partial.check_partial_domain``:
        the same types, one empty action per controller with its argument types, the given
        predicates and nothing else; every mismatch reported at once, located), with each given
        predicate's kind (goal or static) set from the env: a reader alone sees every predicate of
        the partial domain as static."""
        from dataclasses import replace

        from unipred_pddl.pddl_io import read_domain

        from .partial import check_partial_domain

        dom = read_domain(self.partial_pddl_path)
        check_partial_domain(self, dom, self.partial_pddl_path)
        kinds = {p.name: p.kind for p in self.given_predicates}
        return replace(dom, predicates=tuple(p.with_kind(kinds.get(p.name, p.kind)) for p in dom.predicates))

    @property
    def feature_names(self) -> dict[str, tuple[str, ...]]:
        return {t.name: t.feature_names for t in self.types}

    def given_domain(self) -> GivenDomain:
        """What learning may read of this environment: no oracle, no hidden state. A ``partial.pddl``
        that disagrees with the env is refused here, before any learning (``partial_domain``)."""
        pddl = self.partial_pddl_path
        if pddl.is_file():
            self.partial_domain()
        return GivenDomain(self.name, tuple(self.types), tuple(self.controllers), tuple(self.given_predicates),
                           dict(self.classifiers()), pddl if pddl.is_file() else None)

    def controller(self, name: str) -> ControllerSpec:
        for c in self.controllers:
            if c.name == name:
                return c
        raise KeyError(f"{self.name} has no controller {name}")

    @abstractmethod
    def classifiers(self) -> Mapping[str, Classifier]:
        """Classifiers of the given (goal and static) predicates."""

    @abstractmethod
    def sample_task(self, split: str, rng: np.random.Generator) -> EnvTask: ...

    def controller_handlers(self) -> Mapping[str, ControllerHandler]:
        """The transition of every controller, by name (see ``ControllerHandler``).

        An env either defines this table and keeps ``step`` (``Env``'s or ``InPlaceEnv``'s), or
        overrides ``step``."""
        raise NotImplementedError(f"{type(self).__name__} defines neither step nor controller_handlers")

    def step(self, state: State, action: Action) -> State:
        """Deterministic transition; an infeasible action leaves the world as physics has it.

        The default checks the action and returns ``handler(state, *objects, *params)`` of its
        controller from ``controller_handlers``."""
        self.check_action(state, action)
        next_state: State = call_handler(self.controller_handlers(), state, action, state)
        return next_state

    def observe(self, state: State) -> State:
        """What learning sees of a simulator state."""
        return state.observation()

    @abstractmethod
    def render(self, state: State) -> Image.Image: ...

    # -- evaluation beyond the standard splits -------------------------------------------------
    def task_families(self) -> list[TaskFamily]:
        """Named goal-shift task families (``envs2d.families``): by default ``one-goal-atom`` and
        ``goal-subset``; an env adds its own (``super().task_families()`` plus its entries)."""
        from .families import generic_families

        return generic_families(self)

    def side_effects(self, init: State, final: State) -> list[str]:
        """What an episode from ``init`` to ``final`` did that no task of the env wants (a toy on the
        floor, a box tipped over), one phrase each; by default nothing. Read by evaluation only."""
        return []

    # -- oracle (demonstrations and evaluation only) ----------------------------------------
    @property
    def oracle_pddl_path(self) -> Path:
        return self.pddl_dir / "oracle.pddl"

    @abstractmethod
    def oracle(self) -> Oracle: ...

    # -- helpers ------------------------------------------------------------------------------
    def check_action(self, state: State, action: Action) -> ControllerSpec:
        """The controller of ``action`` after checking arity, argument types and parameter bounds."""
        c = self.controller(action.controller)
        if len(action.objects) != len(c.arg_types):
            raise ValueError(f"{action}: {c.name} takes {len(c.arg_types)} objects")
        for n, t in zip(action.objects, c.arg_types, strict=True):
            if t not in state.obj(n).types:
                raise ValueError(f"{action}: {n} is not a {t}")
        if not c.params.contains(action.params):
            raise ValueError(f"{action}: parameters outside {c.params}")
        return c

    def given_atoms(self, state: State) -> set[GoalAtom]:
        return ground_atoms(state, self.given_predicates, self.classifiers())

    def goal_reached(self, state: State, goal: Iterable[GoalAtom]) -> bool:
        cls = self.classifiers()
        for g in goal:
            if not cls[g[0]](state, tuple(state.obj(n) for n in g[1:])):
                return False
        return True

    def rollout(self, state: State, actions: Iterable[Action]) -> list[State]:
        states = [state]
        for a in actions:
            states.append(self.step(states[-1], a))
        return states

    def trajectory(
        self, task: EnvTask, actions: Iterable[Action], meta: Mapping[str, Any] | None = None
    ) -> Trajectory:
        """Observed trajectory of ``actions`` from the task's initial state."""
        actions = list(actions)
        states = [self.observe(s) for s in self.rollout(task.init, actions)]
        return Trajectory(task.objects, tuple(states), tuple(actions), task.goal, dict(meta or {}))

    def empty_dataset(self, **meta: Any) -> Dataset:
        return Dataset(self.name, self.types, [], self.controllers, dict(meta))


class InPlaceEnv(Env):
    """An env whose controller handlers change a ``World`` (a mutable copy of the state) in place.

    ``step`` checks the action, copies the state, calls the controller's handler on the copy,
    lets ``finish_step`` apply what every controller ends with, and returns the copy as the next
    state."""

    def step(self, state: State, action: Action) -> State:
        self.check_action(state, action)
        world = World.of(state)
        call_handler(self.controller_handlers(), state, action, world)
        self.finish_step(world, action)
        return world.to_state()

    def finish_step(self, world: World, action: Action) -> None:
        """What every controller of the env ends with (by default nothing)."""


def call_handler(handlers: Mapping[str, Callable[..., _R]], state: State, action: Action, world: object) -> _R:
    """``handlers[action.controller](world, *objects, *params)``, the objects looked up in ``state``.

    The one place where an action becomes a call of its controller's handler; ``check_action``
    has already made sure that the objects and parameters fit the controller's signature."""
    try:
        handler = handlers[action.controller]
    except KeyError:
        raise ValueError(f"{action}: no handler for controller {action.controller!r} "
                         f"(handlers: {', '.join(sorted(handlers))})") from None
    return handler(world, *(state.obj(n) for n in action.objects), *action.params)
