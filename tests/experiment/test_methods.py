"""The methods registry, the method settings, skipped cells and the experiment config."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from grid_helpers import toy
from typer.testing import CliRunner

from envs2d.base import Env, EnvTask
from unipred_pddl.experiment import Cell, Method, TaskResult, method_names, register_method
from unipred_pddl.experiment.methods import get_method
from unipred_pddl.experiment.results import read_csv
from unipred_pddl.experiment.runner import ExperimentConfig, ExperimentError, read_config, run_grid

REPO = Path(__file__).resolve().parents[2]


class GiveUp(Method):
    """A user's method: gives up on every task at once (counts its calls)."""

    name = "give-up"
    calls: ClassVar[int] = 0

    def solve(self, cell: Cell, env: Env, task: EnvTask, rng: np.random.Generator, budget: float) -> TaskResult:
        GiveUp.calls += 1
        return TaskResult(False, 0.0, 0.0, 0, "no abstract plan from the current state")


def test_a_user_registered_method_runs_without_editing_the_runner(tmp_path: Path) -> None:
    register_method(GiveUp)
    assert "give-up" in method_names()
    GiveUp.calls = 0
    rows = run_grid(toy(tmp_path, methods=("give-up", "oracle")))
    assert GiveUp.calls == 4  # 2 train + 2 test tasks
    row = next(r for r in rows if r["method"] == "give-up")
    assert row["status"] == "done" and row["test_success"] == 0.0 and row["failures"] == "no-plan:4"


class Patient(Method):
    """A user's method whose evaluation depends on a setting (how many tasks it may try): a change
    of the setting evaluates its done cells again, and what it trained is kept."""

    name = "patient"
    patience: ClassVar[int] = 0
    trainings: ClassVar[int] = 0

    def evaluation_settings(self, cell: Cell) -> dict[str, object]:
        return {"patience": Patient.patience}

    def train(self, cell: Cell) -> dict[str, object]:
        model = cell.folder / "model.json"
        if not model.is_file():
            Patient.trainings += 1
            model.write_text(json.dumps({"tau_total_s": 12.5}))
        return json.loads(model.read_text())

    def solve(self, cell: Cell, env: Env, task: EnvTask, rng: np.random.Generator, budget: float) -> TaskResult:
        return TaskResult(Patient.patience > 0, 0.0, 0.0, 0, "" if Patient.patience > 0 else "gave up")


def test_a_done_cell_evaluated_with_other_settings_is_evaluated_again_and_keeps_its_training(
        tmp_path: Path) -> None:
    register_method(Patient)
    Patient.patience, Patient.trainings = 0, 0
    cfg = toy(tmp_path, methods=("patient",))
    first = run_grid(cfg)
    assert [r["test_success"] for r in first] == [0.0] and Patient.trainings == 1
    assert not any(r["computed"] for r in run_grid(cfg))  # the same settings: nothing recomputed
    Patient.patience = 3
    again = run_grid(cfg)
    assert [(r["computed"], r["test_success"], r["tau_s"]) for r in again] == [(True, 1.0, 12.5)]
    assert Patient.trainings == 1
    doc = json.loads((tmp_path / "table_clean" / "patient" / "seed0" / "cell.json").read_text())
    assert doc["evaluation"] == {"patience": 3} and doc["status"] == "done"
    assert not any(r["computed"] for r in run_grid(cfg))


def test_the_learned_methods_record_the_planner_they_were_evaluated_with() -> None:
    cell = Cell("table_clean", "unipred", 0, 10, 2, 7.0, Path("unused"))
    settings = get_method("unipred").evaluation_settings(cell)["planner"]
    assert settings["time_limit"] == 7.0 and settings["failure_scope"] == "local-state"
    assert get_method("oracle").evaluation_settings(cell) == {}


def test_a_plugin_module_registers_a_method_for_the_command(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "my_methods.py").write_text(textwrap.dedent("""
        from unipred_pddl.experiment import Method, TaskResult, register_method

        @register_method
        class Lucky(Method):
            name = "lucky"

            def solve(self, cell, env, task, rng, budget):
                return TaskResult(True)
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    from unipred_pddl.cli import get_app

    out = tmp_path / "grid"
    res = CliRunner().invoke(get_app(), ["experiment", "--plugin", "my_methods", "--methods", "lucky",
                                         "--domains", "table_clean", "--seeds", "0", "--tasks", "1", "--no-ray",
                                         "--out", str(out)])
    assert res.exit_code == 0, res.output
    rows = read_csv(out / "results.csv")
    assert [(r["method"], r["status"], r["train_success"], r["demos"]) for r in rows] == [("lucky", "done", "1.0",
                                                                                           "50")]


def test_the_llm_cell_is_skipped_with_its_reason_without_an_endpoint(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("UNIPRED_LLM_BASE_URL", raising=False)
    rows = run_grid(toy(tmp_path, methods=("unipred-llm",)))
    assert rows[0]["status"] == "skipped" and "UNIPRED_LLM_BASE_URL" in rows[0]["reason"]
    cell = json.loads((tmp_path / "table_clean" / "unipred-llm" / "seed0" / "cell.json").read_text())
    assert cell["status"] == "skipped" and cell["reason"] == rows[0]["reason"]
    assert read_csv(tmp_path / "results.csv")[0]["reason"] == rows[0]["reason"]
    assert "| unipred-llm | skipped | skipped |" in (tmp_path / "results.md").read_text()
    # with an endpoint in the experiment config the cell is not skipped
    cfg = toy(tmp_path, methods=("unipred-llm",),
              method_learn={"unipred-llm": {"proposer": {"endpoint": {"base_url": "http://127.0.0.1:9/v1"}}}})
    assert get_method("unipred-llm").skip_reason(cfg.cells()[0]) is None


def test_each_learning_method_fixes_its_proposer_and_selection(tmp_path: Path) -> None:
    cfg = toy(tmp_path, methods=("unipred", "no-derived-aware", "ivntr", "unipred-probes"), seeds=(3,), demos=7,
              learn={"invention": {"train": {"epochs": 9}}, "proposer": {"name": "llm"}},
              method_learn={"ivntr": {"invention": {"train": {"epochs": 4}}}})
    got = {}
    for cell in cfg.cells():
        lc = get_method(cell.method).learn_config(cell)  # type: ignore[attr-defined]
        got[cell.method] = (lc.proposer.name, lc.selection.derived_aware, lc.invention.train.epochs, lc.seed,
                            lc.data.demos, lc.data.domain, lc.data.probes)
    assert got == {"unipred": ("offline", True, 9, 3, 7, "table_clean", 0),
                   "no-derived-aware": ("offline", False, 9, 3, 7, "table_clean", 0),
                   "ivntr": ("enumerate", False, 4, 3, 7, "table_clean", 0),
                   "unipred-probes": ("offline", True, 9, 3, 7, "table_clean", 10)}


def test_the_paper_config_holds_the_paper_grid_and_flags_override_it() -> None:
    cfg = ExperimentConfig.from_tree(read_config(REPO / "examples" / "experiments" / "paper.toml"))
    assert cfg.domains == ("satellites", "blocks", "tools", "packing", "table_clean")
    assert cfg.seeds == (0, 1, 2, 3, 4) and cfg.tasks == 50 and cfg.out == "runs/paper"
    assert set(cfg.methods) == {"unipred", "no-derived-aware", "ivntr", "unipred-llm", "gnn-bc", "transformer-bc",
                                "random", "oracle"}
    assert {d: cfg.demos_for(d) for d in cfg.domains} == {"satellites": 500, "blocks": 500, "tools": 500,
                                                          "packing": 50, "table_clean": 50}
    assert len(cfg.cells()) == 5 * 5 * 8
    assert cfg.cells()[0].folder == Path("runs/paper/satellites/unipred/seed0")
    with pytest.raises(ExperimentError, match="seed: unknown option"):
        ExperimentConfig.from_tree({"seed": 1})


def test_the_command_reads_the_file_and_its_flags_override_it(tmp_path: Path) -> None:
    from unipred_pddl.cli import get_app

    (tmp_path / "grid.toml").write_text(f'domains = ["blocks"]\nseeds = [5]\nmethods = ["oracle"]\ntasks = 3\n'
                                        f'out = "{tmp_path / "from_file"}"\n')
    res = CliRunner().invoke(get_app(), ["experiment", "--config", str(tmp_path / "grid.toml"), "--tasks", "1",
                                         "--domains", "table_clean", "--no-ray"])
    assert res.exit_code == 0, res.output
    rows = read_csv(tmp_path / "from_file" / "results.csv")
    assert [(r["domain"], r["seed"], r["method"], r["tasks"]) for r in rows] == [("table_clean", "5", "oracle", "1")]
    bad = CliRunner().invoke(get_app(), ["experiment", "--methods", "nope", "--no-ray", "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "unknown method nope" in bad.output


def test_an_address_without_ray_names_the_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails
    with pytest.raises(ExperimentError, match=r"unipred-pddl\[dist\]"):
        run_grid(toy(tmp_path, ray=None, address="127.0.0.1:6379"))
    rows = run_grid(toy(tmp_path, ray=None, methods=("oracle",)))  # without ray: in this process
    assert rows[0]["status"] == "done"


def test_the_cli_start_up_does_not_import_the_experiment_code() -> None:
    code = ("import sys, unipred_pddl.cli as c; c.get_app(); "
            "print(sorted(m for m in ('unipred_pddl.experiment', 'ray', 'torch', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO).stdout
    assert out.strip() == "[]"


def test_a_bad_grid_is_refused_before_any_cell_runs(tmp_path: Path) -> None:
    from unipred_pddl.errors import InputError

    with pytest.raises(InputError, match="unknown environment 'nowhere'"):
        run_grid(toy(tmp_path, domains=("table_clean", "nowhere")))
    with pytest.raises(ExperimentError, match="at least 1"):
        run_grid(toy(tmp_path, tasks=0))
    assert not (tmp_path / "table_clean").exists()


def test_the_budget_is_a_learned_methods_overall_deadline_per_task() -> None:
    from unipred_pddl.experiment.methods import LearnedMethod, failure_cause

    cfg = LearnedMethod.bilevel_config(7.5)
    assert cfg.time_limit == 7.5 and cfg.planner_time_limit == 7.5
    assert failure_cause("timeout: time limit 7.5 s reached during refinement") == "timeout"
    assert failure_cause("timeout: time limit 7.5 s reached during skeleton planning") == "timeout"
    assert failure_cause("could not refine step 0 (pick)") == "refinement"
