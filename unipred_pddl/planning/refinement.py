"""Refining an abstract plan into continuous actions: depth-first sampling with backtracking.

Shared by the oracle demonstrator and the learned bilevel planner; they differ only in how one
step is sampled and checked, which ``try_step`` does.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

S = TypeVar("S")
A = TypeVar("A")


def refine_backtracking(
    state: S,
    n_steps: int,
    try_step: Callable[[int, S, int], tuple[A, S] | None],
    samples_per_step: int,
    max_samples: int,
    stop: Callable[[], bool] | None = None,
) -> tuple[bool, list[A], list[S], int]:
    """Refine ``n_steps`` steps from ``state``.

    ``try_step(i, s, attempt)`` samples step ``i`` in ``s`` (``attempt`` counts earlier tries of
    that step since it was last reached) and returns the action and next state when the outcome
    is as the abstract plan expects, else None. A step that fails ``samples_per_step`` times sends
    the search back one step. ``stop()``, asked before every sample (a deadline that passed),
    ends the search as failed. Returns (refined, actions, states, samples used); on failure the
    longest refined prefix.
    """
    states: list[S] = [state]
    actions: list[A] = []
    tries = [0] * (n_steps + 1)
    used = 0
    best: tuple[list[A], list[S]] = ([], [state])
    while True:
        i = len(actions)
        if i == n_steps:
            return True, actions, states, used
        if used >= max_samples or (stop is not None and stop()):
            return False, best[0], best[1], used
        if tries[i] >= samples_per_step:
            if i == 0:
                return False, best[0], best[1], used
            tries[i] = 0
            actions.pop()
            states.pop()
            continue
        attempt = tries[i]
        tries[i] += 1
        used += 1
        got = try_step(i, states[-1], attempt)
        if got is not None:
            actions.append(got[0])
            states.append(got[1])
            tries[i + 1] = 0
            if len(actions) > len(best[0]):
                best = (list(actions), list(states))
