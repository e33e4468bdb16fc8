"""Grounding and the compiled derived closure, on domains built in code."""

from __future__ import annotations

import random

import pytest
from planning_domains import (
    CELLS,
    adj,
    at,
    cells_task,
    clean_ax,
    on,
    open_,
    reach_axioms,
    table_clean_task,
)

from unipred_pddl.logic import (
    Axiom,
    Domain,
    FunctionTerm,
    Not,
    Object,
    Predicate,
    PredicateKind,
    Problem,
    Task,
    UnstratifiableAxiomsError,
    derived_closure,
)
from unipred_pddl.planning import ground


def _by_label(gt):
    return {op.label: op for op in gt.operators}


def test_derived_atom_disappears_after_an_action() -> None:
    gt = ground(table_clean_task(1))
    ops = _by_label(gt)
    s0 = gt.init
    assert "(table-clear tab)" not in gt.true_atoms(s0)
    assert "(table-clear shelf)" in gt.true_atoms(s0)
    s1 = gt.successor(s0, ops["(pick toy0 tab)"])
    assert {"(table-clear tab)", "(table-clear shelf)"} <= set(gt.true_atoms(s1))
    s2 = gt.successor(s1, ops["(place toy0 shelf)"])
    # not add-only: the derived atom that held in s1 is gone once a toy is on the shelf
    assert "(table-clear shelf)" not in gt.true_atoms(s2)
    assert "(table-clear tab)" in gt.true_atoms(s2)
    s3 = gt.successor(gt.successor(s2, ops["(pick toy0 shelf)"]), ops["(place toy0 tab)"])
    assert s3 == s0


def _basic_atoms(task: Task, rng: random.Random) -> set:
    """A random set of basic atoms over the task's objects (static ones from init kept)."""
    from unipred_pddl.logic import GroundAtom

    out = {a for a in task.init if a.predicate.kind is PredicateKind.STATIC}
    for p in task.domain.predicates:
        if p.kind is not PredicateKind.BASIC:
            continue
        for b in task.universe.bindings(p.parameters):
            if rng.random() < 0.4:
                out.add(GroundAtom(p, tuple(b[v] for v in p.parameters)))
    return out


@pytest.mark.parametrize("make", [lambda: table_clean_task(3), lambda: cells_task(6, (1, 2, 4))])
def test_compiled_closure_matches_the_reference_closure(make) -> None:
    task = make()
    gt = ground(task)
    rng = random.Random(0)
    derived_names = {p.name for p in task.domain.predicates if p.kind is PredicateKind.DERIVED}
    n_nonempty = 0
    for _ in range(40):
        basic = _basic_atoms(task, rng)
        ref = derived_closure(basic, task.domain.axioms, task.universe)
        want = sorted(str(a) for a in ref if a.predicate.name in derived_names)
        got = sorted(a for a in gt.true_atoms(gt.state_from_atoms(basic))
                     if a[1:].split()[0].rstrip(")") in derived_names)
        assert got == want
        n_nonempty += bool(want)
    assert n_nonempty > 5


def test_recursive_closure_follows_open_cells_only() -> None:
    gt = ground(cells_task(5, (1, 2, 4)))
    true = set(gt.true_atoms(gt.init))
    assert {"(reach c0 c1)", "(reach c0 c2)", "(reach c1 c2)"} <= true
    assert "(reach c0 c3)" not in true and "(reach c0 c4)" not in true


def test_static_facts_prune_operators_and_atoms() -> None:
    cells = tuple(Object(f"c{i}", ("cell",)) for i in range(4))
    init = {adj(cells[0], cells[1]), adj(cells[1], cells[0]), adj(cells[1], cells[2]),
            adj(cells[2], cells[1]), at(cells[0]), open_(cells[1])}
    costs = tuple((FunctionTerm("toggle-cost", (c,)), 1.0) for c in cells)
    task = Task(CELLS, Problem("p", "cells", cells, frozenset(init), at(cells[2]), costs))
    gt = ground(task)
    labels = set(_by_label(gt))
    # c3 has no neighbour: nothing reaches it, no jump to or from it is grounded
    assert not any(lbl.startswith("(jump") and "c3" in lbl for lbl in labels)
    assert "(reach c0 c3)" not in gt.atom_names and "(at c3)" not in gt.atom_names
    assert "(jump c0 c1)" in labels and "(jump c0 c2)" in labels
    # static adjacency is folded away: no atom of it is indexed
    assert not any(name.startswith("(adj") for name in gt.atom_names)


def test_conditional_effects_and_numeric_costs() -> None:
    gt = ground(cells_task(4, (1,)))
    ops = _by_label(gt)
    s = gt.init
    assert "(open c1)" in gt.true_atoms(s)
    t = gt.successor(s, ops["(toggle c1)"])
    assert "(open c1)" not in gt.true_atoms(t)
    assert "(open c1)" in gt.true_atoms(gt.successor(t, ops["(toggle c1)"]))
    assert ops["(toggle c2)"].cost == 3 and ops["(jump c0 c1)"].cost == 5
    # forall/when effect: light-all lights every cell reachable from here
    u = gt.successor(gt.successor(s, ops["(toggle c2)"]), ops["(light-all c0)"])
    assert {"(lit c1)", "(lit c2)"} <= set(gt.true_atoms(u)) and "(lit c3)" not in gt.true_atoms(u)


def test_unstratifiable_axioms_are_rejected() -> None:
    p = Predicate("p", (), PredicateKind.DERIVED)
    q = Predicate("q", (), PredicateKind.DERIVED)
    dom = Domain("bad", predicates=(p, q), axioms=(Axiom(p(), Not(q())), Axiom(q(), p())))
    with pytest.raises(UnstratifiableAxiomsError, match="not stratifiable"):
        ground(Task(dom, Problem("x", "bad", goal=p())))


def test_unreachable_goal_is_detected_when_grounding() -> None:
    gt = ground(table_clean_task(2, goal=on(Object("toy0", ("toy",)), Object("nowhere", ("table",)))))
    assert not gt.goal_satisfiable


def test_grounding_keeps_reference_axioms_usable() -> None:
    # the fixtures' axioms are what the reference closure evaluates; guard against drift
    assert len(reach_axioms) == 2 and clean_ax.predicate.name == "table-clear"


BENCH_DERIVED = ["derived/philosophers/p01-phil2.pddl", "derived/pddlgym-derivedblocks/problem0.pddl",
                 "derived/optical-telegraphs/p01-opt2.pddl",
                 pytest.param("derived/psr-middle/p01-s17-n2-l2-f30.pddl", marks=pytest.mark.slow)]


@pytest.mark.parametrize("pair_id", BENCH_DERIVED)
def test_compiled_closure_matches_reference_on_benchmark_random_walks(pair_id: str) -> None:
    from bench_helpers import pair, read_pair

    from unipred_pddl.logic import GroundAtom

    task = read_pair(pair(pair_id))
    gt = ground(task)
    preds = {p.name: p for p in task.domain.predicates}
    objs = {o.name: o for o in task.objects}
    derived = {ax.predicate.name for ax in task.domain.axioms}
    static = [a for a in task.init if a.predicate.name not in derived and a.key not in gt.atom_index]
    names = {i: key for key, i in gt.atom_index.items()}
    rng = random.Random(1)
    s = gt.init
    for _ in range(8 if "phil" in pair_id or "blocks" in pair_id else 3):
        basic = [GroundAtom(preds[k[0]], tuple(objs[o] for o in k[1:]))
                 for i, k in names.items() if (s >> i) & 1 and k[0] not in derived]
        ref = derived_closure([*basic, *static], task.domain.axioms, task.universe)
        want = sorted(str(a) for a in ref if a.predicate.name in derived)
        got = sorted(gt.atom_names[i] for i, k in names.items() if (s >> i) & 1 and k[0] in derived)
        assert got == want
        succ = gt.applicable(s)
        if not succ:
            break
        s = gt.successor(s, rng.choice(succ))


@pytest.mark.parametrize("pair_id", ["derived/psr-middle/p01-s17-n2-l2-f30.pddl", "derived/philosophers/p01-phil2.pddl",
                                     "derived/optical-telegraphs/p01-opt2.pddl", "adl/miconic-fulladl/f1-2.pddl"])
def test_incremental_successor_closure_equals_full_closure(pair_id: str) -> None:
    from bench_helpers import pair, read_pair

    gt = ground(read_pair(pair(pair_id)))
    rng = random.Random(2)
    s = gt.init
    for _ in range(60):
        succ = gt.applicable(s)
        if not succ:
            break
        for op in succ:
            assert gt.successor(s, op) == gt.close(op.apply_basic(s))
        s = gt.successor(s, rng.choice(succ))


NESTED_OR_DOMAIN = """(define (domain nested-or) (:requirements :adl)
  (:predicates (at ?a ?b) (p ?x) (q ?x) (r ?x ?y) (s ?y) (done ?a ?b))
  (:action go :parameters (?a ?b)
    :precondition (and (at ?a ?b) (or (p ?a) (q ?b)) (or (r ?a ?b) (and (s ?b) (not (p ?b)))))
    :effect (done ?a ?b)))
"""


@pytest.mark.parametrize(("init", "expected"), [
    ("(at o1 o2) (p o3) (s o2)", set()),  # neither (p o1) nor (q o2)
    ("(at o1 o2) (q o2) (s o2)", {"(go o1 o2)"}),  # second disjunction through (s o2)
    ("(at o1 o2) (at o3 o4) (p o1) (p o3) (r o3 o4)", {"(go o3 o4)"}),  # (go o1 o2) lacks (r o1 o2) / (s o2)
])
def test_nested_disjunctions_ground_exactly_the_reachable_instances(init: str, expected: set[str]) -> None:
    """Each nested disjunction is an auxiliary relation over its free variables whose rules carry
    the enclosing literals as context: the operator instances are those of a DNF split, no more
    (a disjunct that mentions only ?a must not enumerate every ?b)."""
    from unipred_pddl.pddl_io import parse_domain, parse_problem

    domain = parse_domain(NESTED_OR_DOMAIN)
    problem = parse_problem("(define (problem n) (:domain nested-or) (:objects o1 o2 o3 o4)"
                            f" (:init {init}) (:goal (done o1 o2)))", domain)
    gt = ground(Task(domain, problem))
    assert {op.label for op in gt.operators} == expected
