"""External planners read and solve what we export.

A Table Clean model learned from oracle demonstrations over the threshold pool is exported twice:
as learned (with ``:derived`` axioms) and with ``--inline-derived`` (axioms compiled away).
unified-planning's own ``PDDLReader`` reads the inlined export; ``up:pyperplan`` and
``up:fast-downward`` solve it (UP's compilers remove what pyperplan lacks); VAL accepts their
plans against the original export, axioms included.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "learning"))
from tc_pool import learned_pool, mixed_demos, sample_test_tasks

from unipred_pddl.learning.model import LearnedModel
from unipred_pddl.learning.pipeline import learn_from_pool
from unipred_pddl.learning.samplers import SamplerConfig
from unipred_pddl.learning.selection import SelectionConfig

pytest.importorskip("unified_planning", reason="unified-planning is not installed")

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")  # UP's reader uses old pyparsing names

ENGINE_PACKAGES = {"pyperplan": "up_pyperplan", "fast-downward": "up_fast_downward"}


def _engine_or_skip(engine: str) -> None:
    if importlib.util.find_spec(ENGINE_PACKAGES[engine]) is None:
        pytest.skip(f"the unified-planning engine {engine} ({ENGINE_PACKAGES[engine]}) is not installed")


def _val_or_skip() -> None:
    from unipred_pddl.planning.validate import ValNotInstalledError, val_binary

    try:
        val_binary()
    except ValNotInstalledError as e:
        pytest.skip(f"VAL is not installed: {e}")


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> tuple[LearnedModel, Path, Path, list[str]]:
    """The learned model, its export with axioms, its inlined export, and the problem file names."""
    tmp = tmp_path_factory.mktemp("export")
    env, ds = mixed_demos(8, seed=0)
    model, _ = learn_from_pool(ds, env.given_domain(), learned_pool(), SelectionConfig(given_forms=()),
                               SamplerConfig(epochs=5))
    assert model.domain.axioms, "the learned domain should have derived predicates"
    tasks = [(f"t{i}", env.observe(t.init), t.goal) for i, (t, _) in enumerate(sample_test_tasks(env, 2))]
    original = model.export_pddl(tmp / "original", tasks)
    inlined = model.export_pddl(tmp / "inlined", tasks, inline_derived=True)
    assert [p.name for p in original] == [p.name for p in inlined]
    return model, tmp / "original", tmp / "inlined", [p.name for p in original[1:]]


def test_inlined_export_has_no_axioms_and_up_reads_it(exported) -> None:
    from unified_planning.io import PDDLReader

    _, original, inlined, problems = exported
    assert "(:derived" in (original / "domain.pddl").read_text()
    text = (inlined / "domain.pddl").read_text()
    assert "(:derived" not in text and ":derived-predicates" not in text
    for name in problems:
        problem = PDDLReader().parse_problem(str(inlined / "domain.pddl"), str(inlined / "problems" / name))
        assert len(problem.actions) == len(exported[0].domain.operators)


@pytest.mark.parametrize("engine", ["pyperplan", "fast-downward"])
def test_up_engines_solve_the_inlined_export_and_val_accepts_against_the_original(exported, engine, tmp_path) -> None:
    from unipred_pddl.pddl_io import read_task
    from unipred_pddl.planning.deadline import Deadline
    from unipred_pddl.planning.up_bridge import solve_with_up_bounded
    from unipred_pddl.planning.validate import run_val

    _engine_or_skip(engine)
    _val_or_skip()
    _, original, inlined, problems = exported
    for name in problems:
        task = read_task(inlined / "domain.pddl", inlined / "problems" / name)
        assert not task.domain.axioms
        res = solve_with_up_bounded(task, engine, Deadline(60))
        assert res.status == "solved", res.message
        assert res.plan
        plan_file = tmp_path / f"{name}.{engine}.plan"
        plan_file.write_text("".join("(" + " ".join((op, *objs)) + ")\n" for op, objs in res.plan))
        report = run_val(original / "domain.pddl", original / "problems" / name, plan_file)
        assert report.valid, str(report)


def test_up_reader_problem_is_solved_by_pyperplan_after_compiling(exported) -> None:
    """The file alone, read by UP (not by us), is enough for pyperplan once UP's compilers ran."""
    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import OneshotPlanner, PlanValidator, get_environment

    from unipred_pddl.planning.up_bridge import compile_for_engine, map_plan_back

    _engine_or_skip("pyperplan")
    get_environment().credits_stream = None
    _, _, inlined, problems = exported
    problem = PDDLReader().parse_problem(str(inlined / "domain.pddl"), str(inlined / "problems" / problems[0]))
    compiled, applied, map_backs = compile_for_engine(problem, "pyperplan")
    assert applied  # the learned domain has quantified and negative conditions, which pyperplan lacks
    with OneshotPlanner(name="pyperplan") as planner:
        result = planner.solve(compiled)
    assert result.plan is not None, result.status
    plan = map_plan_back(result.plan, map_backs)  # a plan of the problem as read: UP's validator agrees
    with PlanValidator(problem_kind=problem.kind, plan_kind=plan.kind) as validator:
        assert validator.validate(problem, plan).status.name == "VALID"
