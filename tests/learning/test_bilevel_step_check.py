"""When a refined step is as planned: the whole expected abstract state, or only what the rest of
the skeleton needs (``BilevelConfig.step_check``)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from unipred_pddl.data import Action
from unipred_pddl.learning.bilevel import BilevelConfig, BilevelPlanner, Skeleton
from unipred_pddl.logic import Task
from unipred_pddl.pddl_io import parse_domain, parse_problem
from unipred_pddl.planning import ground

DOMAIN = """(define (domain two-steps)
  (:requirements :strips :negative-preconditions :derived-predicates)
  (:predicates (p) (q) (r) (g) (ready))
  (:derived (ready) (and (p) (not (r))))
  (:action first :parameters () :precondition (and) :effect (and (p) (q)))
  (:action second :parameters () :precondition (ready) :effect (g))
  (:action spoil :parameters () :precondition (and) :effect (r)))"""
PROBLEM = "(define (problem one) (:domain two-steps) (:init) (:goal (g)))"


def _skeleton() -> Skeleton:
    domain = parse_domain(DOMAIN)
    gt = ground(Task(domain, parse_problem(PROBLEM, domain)))
    steps = [("first", ()), ("second", ())]
    basic = [(k, i) for k, i in gt.atom_index.items() if (gt.basic_mask >> i) & 1]
    s, expected = gt.init, []
    expected.append(frozenset(k for k, i in basic if (s >> i) & 1))
    for name, objs in steps:
        s = gt.successor(s, gt.operators[gt.operator_index[(name, objs)]])
        expected.append(frozenset(k for k, i in basic if (s >> i) & 1))
    return Skeleton(steps, expected, frozenset(k for k, _ in basic), 0.0, gt)


def test_an_atom_no_later_step_reads_may_differ_only_under_the_plan_check() -> None:
    sk = _skeleton()
    assert sk.expected[1] == {("p",), ("q",)}
    assert sk.as_planned(1, frozenset({("p",), ("q",)}), "expected")
    # q was planned but nothing after needs it
    assert not sk.as_planned(1, frozenset({("p",)}), "expected")
    assert sk.as_planned(1, frozenset({("p",)}), "plan")
    # without p, or with r (which falsifies the derived precondition of the next step), the rest fails
    assert not sk.as_planned(1, frozenset({("q",)}), "plan")
    assert not sk.as_planned(1, frozenset({("p",), ("q",), ("r",)}), "plan")
    # after the last step only the goal counts
    assert sk.as_planned(2, frozenset({("g",)}), "plan")
    assert not sk.as_planned(2, frozenset({("g",)}), "expected")
    assert not sk.as_planned(2, frozenset({("p",), ("q",)}), "plan")


class _Params:
    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(0, 1, 1)

    def clip(self, p: np.ndarray) -> np.ndarray:
        return p


class _World:
    """A world where ``first`` makes p and, for draws above ``q_above``, q; ``second`` makes g."""

    def __init__(self, q_above: float) -> None:
        self.q_above = q_above
        self.draws: list[float] = []

    def controller(self, name: str) -> SimpleNamespace:
        return SimpleNamespace(params=_Params())

    def step(self, s: frozenset, a: Action) -> frozenset:
        self.draws.append(a.params[0])
        if a.controller == "first":
            return s | {("p",)} | ({("q",)} if a.params[0] > self.q_above else set())
        return s | {("g",)}

    def observe(self, s: frozenset) -> frozenset:
        return s


def _planner(world: _World, check: str) -> BilevelPlanner:
    planner = object.__new__(BilevelPlanner)
    planner.env = world
    planner.model = SimpleNamespace(samplers={})
    planner.config = BilevelConfig(step_check=check, samples_per_step=4)
    planner.abstract = lambda s: frozenset(s)
    return planner


@pytest.mark.parametrize("q_above", [0.5, 2.0])
def test_expected_first_keeps_to_the_expected_state_where_a_draw_reaches_it(q_above: float) -> None:
    sk = _skeleton()
    start: frozenset = frozenset()
    strict = _planner(_World(q_above), "expected").refine(start, sk, np.random.default_rng(0))
    world = _World(q_above)
    ok, actions, _, used = _planner(world, "expected-first").refine(start, sk, np.random.default_rng(0))
    assert ok and [a.controller for a in actions] == ["first", "second"]
    if q_above < 1:  # some draw makes q: the same draws, the expected outcome, as with the strict check
        assert strict[0] and actions[0].params[0] > q_above and used == strict[3]
    else:  # no draw makes q: the strict check fails; the second round accepts p without q
        assert not strict[0]
        # per step four strict draws, then one that keeps the plan (the expected state after the
        # second step has q too)
        assert used == 2 * (4 + 1)
        assert all(d <= q_above for d in world.draws)
