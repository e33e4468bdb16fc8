"""The plan counter of the selection score against brute-force enumeration of operator sequences."""

from __future__ import annotations

import math

import pytest

from unipred_pddl.learning.score import _log_count_plans
from unipred_pddl.logic import Task
from unipred_pddl.pddl_io import parse_domain, parse_problem
from unipred_pddl.planning import ground

DOMAIN = """
(define (domain marks)
  (:requirements :strips :typing :negative-preconditions)
  (:types thing)
  (:predicates (marked ?x - thing) (busy))
  (:action mark :parameters (?x - thing) :precondition (not (marked ?x)) :effect (marked ?x))
  (:action unmark :parameters (?x - thing) :precondition (marked ?x) :effect (not (marked ?x)))
  (:action fidget :parameters () :precondition (and) :effect (busy)))
"""


def problem(n: int) -> str:
    objs = " ".join(f"t{i}" for i in range(n))
    goal = " ".join(f"(marked t{i})" for i in range(n))
    return f"(define (problem p) (:domain marks) (:objects {objs} - thing) (:init) (:goal (and {goal})))"


def brute_force(gt, s: int, d: int) -> int:
    if gt.is_goal(s):
        return 1
    if d == 0:
        return 0
    return sum(brute_force(gt, gt.successor(s, op), d - 1) for op in gt.applicable(s))


@pytest.mark.parametrize(("n", "horizon"), [(1, 1), (1, 4), (2, 2), (2, 5), (3, 6)])
def test_plan_count_equals_brute_force_enumeration(n: int, horizon: int) -> None:
    dom = parse_domain(DOMAIN)
    gt = ground(Task(dom, parse_problem(problem(n), dom)))
    want = brute_force(gt, gt.init, horizon)
    got = _log_count_plans(gt, horizon, budget=10_000)
    assert want > 0 and got is not None and math.isclose(got, math.log(want), rel_tol=1e-12, abs_tol=1e-12)


def test_plan_count_gives_up_beyond_its_state_budget() -> None:
    dom = parse_domain(DOMAIN)
    gt = ground(Task(dom, parse_problem(problem(4), dom)))
    assert _log_count_plans(gt, 8, budget=3) is None
    assert _log_count_plans(gt, 8, budget=10_000) is not None
