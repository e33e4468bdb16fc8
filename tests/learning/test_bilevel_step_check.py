"""When a refined step is as planned: the whole expected abstract state, or only what the rest of
the skeleton needs (``BilevelConfig.step_check``)."""

from __future__ import annotations

from unipred_pddl.learning.bilevel import Skeleton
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
