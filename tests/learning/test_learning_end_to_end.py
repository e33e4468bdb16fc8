"""End to end with the real invention loop (enumerate proposer): slow, run with `-m slow`."""

from __future__ import annotations

import pytest
from tc_pool import mixed_demos, sample_test_tasks

from unipred_pddl.learning.bilevel import BilevelPlanner
from unipred_pddl.learning.pipeline import LearnConfig, run_pipeline


@pytest.mark.slow
def test_invented_model_solves_held_towel_tasks_and_the_ablation_does_not(tmp_path) -> None:  # type: ignore[no-untyped-def]
    env, ds = mixed_demos(20, seed=0)
    ds.save(tmp_path / "data")
    solved = {}
    for aware in (True, False):
        cfg = LearnConfig(domain="table_clean", data=str(tmp_path / "data"), derived_aware=aware)
        model = run_pipeline(tmp_path / f"run-{aware}", cfg, env)
        planner = BilevelPlanner(model, env)
        solved[aware] = sum(planner.solve(t.init, t.goal, rng, t.name).solved
                            for t, rng in sample_test_tasks(env, 5, scenario="holding-towel"))
    assert solved[True] >= 4
    assert solved[False] == 0
