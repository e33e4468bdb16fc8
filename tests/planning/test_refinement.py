"""Backtracking refinement: a step that cannot follow its predecessor sends the search back."""

from __future__ import annotations

from unipred_pddl.planning.refinement import refine_backtracking


def test_backtracks_to_an_earlier_step_when_a_later_one_keeps_failing() -> None:
    # states are the tuple of chosen values; step 1 only works after step 0 chose value 2
    def try_step(i: int, s: tuple[int, ...], attempt: int) -> tuple[int, tuple[int, ...]] | None:
        if i == 1 and s[-1] != 2:
            return None
        return attempt, (*s, attempt)

    ok, actions, states, used = refine_backtracking((), 2, try_step, samples_per_step=3, max_samples=50)
    assert ok and actions == [2, 0] and states[-1] == (2, 0)
    assert used == 1 + 3 + 1 + 3 + 1 + 1  # value 0 then 3 failures, value 1 then 3, value 2 then success


def test_gives_the_longest_prefix_when_the_budget_ends() -> None:
    def try_step(i: int, s: tuple[int, ...], attempt: int) -> tuple[int, tuple[int, ...]] | None:
        return None if i == 2 else (attempt, (*s, attempt))

    ok, actions, states, used = refine_backtracking((), 3, try_step, samples_per_step=2, max_samples=9)
    assert not ok and len(actions) == 2 and len(states) == 3 and used == 9
