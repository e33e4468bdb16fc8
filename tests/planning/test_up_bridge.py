"""unified-planning bridge: derived predicates inlined, solved by UP's Fast Downward engine."""

from __future__ import annotations

from pathlib import Path

import pytest

from unipred_pddl.logic.inline import RecursiveAxiomsError
from unipred_pddl.pddl_io import read_task
from unipred_pddl.pddl_io.bench import find_benchmarks
from unipred_pddl.planning.up_bridge import solve_with_up, to_up_problem
from unipred_pddl.planning.validate import validate_plan

REPO = Path(__file__).resolve().parents[2]
TC = REPO / "domains_pddl" / "table_clean"
BENCH = find_benchmarks()


def test_up_problem_has_no_derived_fluents_and_keeps_the_rest() -> None:
    task = read_task(TC / "oracle.pddl", TC / "problems" / "train-2toys.pddl")
    prob = to_up_problem(task)
    names = {f.name for f in prob.fluents}
    assert "table-clear" not in names and "box-away" not in names
    assert {"on-table", "near", "in-box", "clean"} <= names
    assert len(prob.actions) == len(task.domain.operators)
    assert len(prob.all_objects) == len(task.objects)


@pytest.mark.parametrize("folder,domain,problem", [
    ("table_clean", "oracle.pddl", "problems/test-3toys-holding-towel.pddl"),
    ("bench:adl/miconic-fulladl", "domain.pddl", "f1-0.pddl"),  # quantifiers, conditional effects
    ("bench:derived/philosophers", "domain.pddl", "p01-phil2.pddl"),  # non-recursive axioms
    ("bench:strips/sokoban-opt08-strips", "domain.pddl", "p01.pddl"),  # action costs
])
def test_up_fast_downward_plans_validate(folder: str, domain: str, problem: str) -> None:
    base = BENCH / folder[6:] if folder.startswith("bench:") else REPO / "domains_pddl" / folder
    task = read_task(base / domain, base / problem)
    res = solve_with_up(task, "fast-downward", timeout=60)
    assert res.solved, res.message
    report = validate_plan(task, res.plan)
    assert report.valid, str(report)


def test_recursive_axioms_give_a_clear_error() -> None:
    base = BENCH / "derived" / "psr-middle"
    task = read_task(base / "domain.pddl", base / "p01-s17-n2-l2-f30.pddl")
    with pytest.raises(RecursiveAxiomsError, match="recursive derived predicates"):
        to_up_problem(task)


def _engine_or_skip(engine: str) -> None:
    import importlib.util

    package = {"pyperplan": "up_pyperplan", "fast-downward": "up_fast_downward"}[engine]
    if importlib.util.find_spec(package) is None:
        pytest.skip(f"the unified-planning engine {engine} ({package}) is not installed")


@pytest.mark.parametrize("problem", sorted(p.name for p in (TC / "problems").glob("*.pddl")))
def test_up_pyperplan_solves_table_clean_after_compiling(problem: str) -> None:
    """pyperplan lacks quantified and negative conditions: UP's compilers remove them, the plan
    maps back to the original actions and our validator (with the derived closure) accepts it."""
    _engine_or_skip("pyperplan")
    task = read_task(TC / "oracle.pddl", TC / "problems" / problem)
    res = solve_with_up(task, "pyperplan", timeout=60)
    assert res.solved, res.message
    assert res.message == "compiled with QUANTIFIERS_REMOVING, NEGATIVE_CONDITIONS_REMOVING"
    assert {op for op, _ in res.plan} <= {op.name for op in task.domain.operators}
    report = validate_plan(task, res.plan)
    assert report.valid, str(report)


def test_compilers_run_only_when_the_engine_needs_them() -> None:
    from unipred_pddl.planning.up_bridge import compile_for_engine

    task = read_task(TC / "oracle.pddl", TC / "problems" / "train-2toys.pddl")
    problem = to_up_problem(task)
    same, applied, map_backs = compile_for_engine(problem, "fast-downward")
    assert same is problem and applied == [] and map_backs == []


def test_an_engine_lacking_a_feature_says_which_and_is_not_a_traceback() -> None:
    """pyperplan has no action costs and no compiler removes them: status unsupported, naming them."""
    _engine_or_skip("pyperplan")
    from unipred_pddl.planning.deadline import Deadline
    from unipred_pddl.planning.up_bridge import solve_with_up_bounded

    base = BENCH / "strips" / "sokoban-opt08-strips"
    task = read_task(base / "domain.pddl", base / "p01.pddl")
    res = solve_with_up_bounded(task, "pyperplan", Deadline(60))
    assert res.status == "unsupported"
    assert "engine pyperplan does not support this problem" in res.message and "ACTIONS_COST" in res.message
    assert "Traceback" not in res.message


def test_domain_without_axioms_names_the_recursive_cycle() -> None:
    from unipred_pddl.logic.inline import domain_without_axioms

    base = BENCH / "derived" / "psr-middle"
    task = read_task(base / "domain.pddl", base / "p01-s17-n2-l2-f30.pddl")
    with pytest.raises(RecursiveAxiomsError, match=r"recursive derived predicates cannot be inlined: (\S+) -> .*\1"):
        domain_without_axioms(task.domain)


def test_domain_without_axioms_keeps_the_plans() -> None:
    """The inlined oracle domain has no axioms, and a plan of it is a plan of the original."""
    from unipred_pddl.logic import Task
    from unipred_pddl.logic.inline import domain_without_axioms, problem_without_axioms
    from unipred_pddl.planning import plan

    task = read_task(TC / "oracle.pddl", TC / "problems" / "test-3toys-holding-toy.pddl")
    flat = Task(domain_without_axioms(task.domain), problem_without_axioms(task.problem, task.domain))
    assert not flat.domain.axioms
    assert not {ax.predicate.name for ax in task.domain.axioms} & {p.name for p in flat.domain.predicates}
    res = plan(flat, search="astar", heuristic="hff", time_limit=30)
    assert res.solved
    assert validate_plan(task, [(s.operator, tuple(s.objects)) for s in res.plan]).valid
