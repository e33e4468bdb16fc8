"""Goal-shift task families: the standard tasks of an env with other goals or other initial states.

A family is a named task generator over the env's own task samplers: its goal is made of the
env's goal predicates (a subset of the standard goal atoms, or a recombination of them over the
same objects), its initial state comes from the standard sampler, or from the same sampler with
one scenario forced (toys already in the box, the towel in hand). Task ``k`` of a family is drawn
from ``np.random.default_rng([seed, FAMILY_OFFSET + k])``, so a family is the same set of tasks
for every model and for the oracle. ``docs/evaluation.md`` lists the families of every env.

Every env has the generic families (``Env.task_families`` starts from :func:`generic_families`):

- ``one-goal-atom``: a standard task whose goal is one of its goal atoms (one not yet true when
  there is one);
- ``goal-subset``: a standard task whose goal is a random non-empty subset of its goal atoms,
  never the whole goal (when it has more than one atom).

An env adds its own in ``task_families`` (``super().task_families()`` plus its entries).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from unipred_pddl.data import GoalAtom

if TYPE_CHECKING:
    from .base import Env, EnvTask

FAMILY_OFFSET = 2_000_000
"""Task ``k`` of a family is seeded ``(seed, FAMILY_OFFSET + k)``: disjoint from demonstrations
``(seed, k)`` and from the standard evaluation ``(seed, 1000000 + k)``."""

FamilySampler = Callable[[str, np.random.Generator], "EnvTask"]
"""``sample(split, rng)``: one task of the family."""


@dataclass(frozen=True)
class TaskFamily:
    """A named task generator: ``sample(split, rng)`` gives one task; ``description`` says what
    changes against the standard tasks."""

    name: str
    description: str
    sample: FamilySampler

    def tasks(self, split: str, n: int, seed: int = 0) -> list[EnvTask]:
        """Tasks ``0..n-1`` of the family (task ``k`` seeded ``(seed, FAMILY_OFFSET + k)``)."""
        return [self.sample(split, np.random.default_rng([seed, FAMILY_OFFSET + k])) for k in range(n)]


def with_goal(task: EnvTask, goal: Sequence[GoalAtom], family: str) -> EnvTask:
    """``task`` with another goal, its name and ``meta["family"]`` saying which family made it."""
    return replace(task, goal=tuple(tuple(g) for g in goal), name=f"{family}-{task.name}",
                   meta={**task.meta, "family": family})


def unmet(env: Env, task: EnvTask, atoms: Sequence[GoalAtom]) -> list[GoalAtom]:
    """The atoms of ``atoms`` that do not hold in the task's initial state (all of them when every
    one holds: a family never makes a task that is solved before it starts, unless it must)."""
    open_ = [g for g in atoms if not env.goal_reached(task.init, [g])]
    return open_ or list(atoms)


def one_goal_atom(env: Env) -> FamilySampler:
    def sample(split: str, rng: np.random.Generator) -> EnvTask:
        task = env.sample_task(split, rng)
        pool = unmet(env, task, task.goal)
        return with_goal(task, [pool[int(rng.integers(len(pool)))]], "one-goal-atom")

    return sample


def goal_subset(env: Env) -> FamilySampler:
    def sample(split: str, rng: np.random.Generator) -> EnvTask:
        task = env.sample_task(split, rng)
        goal = list(task.goal)
        if len(goal) < 2:
            return with_goal(task, goal, "goal-subset")
        open_ = unmet(env, task, goal)
        # at least one open atom, never the whole goal
        first = open_[int(rng.integers(len(open_)))]
        rest = [g for g in goal if g != first]
        k = int(rng.integers(0, len(rest)))  # 0 .. len(goal) - 2 more atoms
        more = [rest[int(i)] for i in rng.permutation(len(rest))[:k]]
        chosen = {first, *more}
        return with_goal(task, [g for g in goal if g in chosen], "goal-subset")

    return sample


def generic_families(env: Env) -> list[TaskFamily]:
    return [
        TaskFamily("one-goal-atom", "a standard task; its goal is one of its goal atoms (one that does not "
                   "hold yet)", one_goal_atom(env)),
        TaskFamily("goal-subset", "a standard task; its goal is a random non-empty proper subset of its goal "
                   "atoms, at least one of them open", goal_subset(env)),
    ]
