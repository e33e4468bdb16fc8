"""Inlining derived predicates must agree with the stratified closure on every state."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from unipred_pddl.logic import Atom, Axiom, PredicateKind, derived_closure, evaluate
from unipred_pddl.logic.inline import RecursiveAxiomsError, inline_derived
from unipred_pddl.pddl_io import read_domain, read_task
from unipred_pddl.pddl_io.bench import find_benchmarks

REPO = Path(__file__).resolve().parents[2]
BENCH_DERIVED = find_benchmarks() / "derived"


def _random_states(task, n: int, seed: int):
    rng = random.Random(seed)
    basics = [p for p in task.domain.predicates if p.kind is not PredicateKind.DERIVED]
    atoms = []
    for p in basics:
        for b in task.universe.bindings(p.parameters):
            atoms.append(Atom(p, p.parameters).ground(b))
    for _ in range(n):
        yield {a for a in atoms if rng.random() < 0.3}


@pytest.mark.parametrize("problem", ["train-2toys.pddl", "test-3toys-holding-towel.pddl"])
def test_inlined_preconditions_agree_with_closure(problem: str) -> None:
    task = read_task(REPO / "domains_pddl/table_clean/oracle.pddl",
                     REPO / "domains_pddl/table_clean/problems" / problem)
    axioms = task.domain.axioms
    for state in _random_states(task, 40, seed=1):
        closed = derived_closure(state, axioms, task.universe)
        for op in task.domain.operators:
            inlined = inline_derived(op.precondition, axioms)
            for b in task.universe.bindings(op.parameters):
                assert evaluate(op.precondition, closed, task.universe, b) == \
                    evaluate(inlined, state, task.universe, b), (op.name, b)


def _is_recursive(axioms) -> bool:
    from unipred_pddl.logic import predicates_in

    deps = {}
    for ax in axioms:
        deps.setdefault(ax.predicate, set()).update(predicates_in(ax.body))
    derived = set(deps)

    def reaches(src, dst, seen) -> bool:
        for q in deps.get(src, ()):
            if q == dst or (q in derived and q not in seen and reaches(q, dst, seen | {q})):
                return True
        return False

    return any(reaches(p, p, {p}) for p in derived)


@pytest.mark.parametrize("folder,problem", [
    ("philosophers", "p01-phil2.pddl"),
    ("optical-telegraphs", "p01-opt2.pddl"),
    ("pddlgym-derivedblocks", "problem0.pddl"),
    ("psr-middle", "p01-s17-n2-l2-f30.pddl"),
])
def test_benchmark_axioms_inline_iff_non_recursive(folder: str, problem: str) -> None:
    task = read_task(BENCH_DERIVED / folder / "domain.pddl", BENCH_DERIVED / folder / problem)
    axioms = task.domain.axioms
    if _is_recursive(axioms):
        with pytest.raises(RecursiveAxiomsError):
            for op in task.domain.operators:
                inline_derived(op.precondition, axioms)
            inline_derived(task.goal, axioms)
        return
    formulas = [(op.precondition, op.parameters) for op in task.domain.operators[:4]]
    formulas.append((task.goal, ()))
    for state in _random_states(task, 10, seed=2):
        closed = derived_closure(state, axioms, task.universe)
        for f, params in formulas:
            inlined = inline_derived(f, axioms)
            for k, b in enumerate(task.universe.bindings(params)):
                if k >= 20:
                    break
                assert evaluate(f, closed, task.universe, b) == evaluate(inlined, state, task.universe, b)


def test_recursive_axioms_are_refused_with_the_cycle() -> None:
    dom = read_domain(REPO / "domains_pddl/table_clean/oracle.pddl")
    clear = dom.predicate("table-clear")
    rec = Axiom(Atom(clear, clear.parameters), Atom(clear, clear.parameters))
    with pytest.raises(RecursiveAxiomsError) as err:
        inline_derived(Atom(clear, clear.parameters), [rec])
    assert err.value.cycle == ["table-clear", "table-clear"]
