"""End to end with the real invention loop (enumerate proposer): slow, run with `-m slow`."""

from __future__ import annotations

import pytest
from tc_pool import mixed_demos, sample_test_tasks

from unipred_pddl.learning.bilevel import BilevelPlanner
from unipred_pddl.learning.config import DataConfig, LearnConfig, ProposerConfig
from unipred_pddl.learning.pipeline import run_pipeline


@pytest.mark.slow
def test_invented_model_solves_unseen_three_toy_tasks(tmp_path) -> None:
    env, ds = mixed_demos(20, seed=0)
    ds.save(tmp_path / "data")
    cfg = LearnConfig(data=DataConfig(domain="table_clean", data=str(tmp_path / "data")),
                      proposer=ProposerConfig(name="enumerate"))
    model = run_pipeline(tmp_path / "run", cfg, env.given_domain())
    assert model.domain.axioms  # quantified concepts were selected as :derived axioms
    planner = BilevelPlanner(model, env)
    tasks = sample_test_tasks(env, 10)
    assert sum(planner.solve(t.init, t.goal, rng, t.name).solved for t, rng in tasks) >= 8
    # Note: with the invented pool the --no-derived-aware ablation also solves these tasks — the
    # invention finds a STRIPS-consistent "table not yet wiped" predicate that picks require, which
    # orders toys before wiping. The ablation's failure is shown with the threshold pool
    # (test_model_bilevel.py), where no such predicate exists.
