"""The model check against the oracle (``unipred_pddl.eval.model_check``): on a model equal to the
oracle every metric is 1; with a precondition removed the model applies where the oracle does not
(precision drops) and never misses where the oracle applies (recall stays 1)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from oracle_models import drop_precondition, oracle_model

from envs2d import make_env
from envs2d.oracle import OracleSolver
from unipred_pddl.eval.model_check import LearnedView, OracleView, check_model, collect_states


@pytest.fixture(scope="module")
def table_clean() -> tuple[Any, OracleSolver, tuple[list[Any], list[Any], dict[str, int]]]:
    env = make_env("table_clean")
    solver = OracleSolver(env)
    return env, solver, collect_states(env, solver, OracleView(solver), tasks=2, seed=0, walk=2)


def test_states_come_from_oracle_rollouts_and_valid_random_walks(table_clean: Any) -> None:
    _, _, (states, transitions, info) = table_clean
    assert info["solved"] == 2 and info["walk_states"] > 0
    assert len(states) == info["rollout_states"] + info["walk_states"]
    assert all(0 <= i < len(states) and 0 <= j < len(states) for i, _, j in transitions)


def test_a_model_equal_to_the_oracle_scores_one_everywhere(table_clean: Any) -> None:
    env, solver, (states, transitions, _) = table_clean
    res = check_model(LearnedView(oracle_model(env), env), OracleView(solver), env, states, transitions)
    total = res["total"]
    assert total["precision"] == total["recall"] == 1.0
    assert total["given_effect_accuracy"] == total["effect_consistency"] == 1.0
    assert total["predicted"] == total["transitions"] == len(transitions)
    for c in res["per_controller"].values():
        assert c["fp"] == c["fn"] == 0


def test_a_removed_precondition_keeps_recall_and_lowers_precision(table_clean: Any) -> None:
    env, solver, (states, transitions, _) = table_clean
    broken = drop_precondition(solver.domain, "pick-towel-from-box", "near")
    res = check_model(LearnedView(oracle_model(env, broken), env), OracleView(solver), env, states, transitions)
    pick = res["per_controller"]["pick-towel-from-box"]
    assert pick["recall"] == 1.0 and pick["fp"] > 0 and pick["precision"] < 1.0
    others = [c for n, c in res["per_controller"].items() if n != "pick-towel-from-box"]
    assert all(c["precision"] in (1.0, None) and c["recall"] in (1.0, None) for c in others)
    assert res["total"]["recall"] == 1.0 and res["total"]["precision"] < 1.0
