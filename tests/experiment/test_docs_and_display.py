"""docs/experiments.md's config example reads, its method example runs; the progress display."""

from __future__ import annotations

import io
import re
import tomllib
from pathlib import Path

from grid_helpers import toy

from unipred_pddl.cli.experiment import _display
from unipred_pddl.experiment.runner import ExperimentConfig, GridState, run_grid

DOC = Path(__file__).resolve().parents[2] / "docs" / "experiments.md"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", DOC.read_text(), re.S)


def test_the_documented_config_file_reads() -> None:
    (toml,) = _blocks("toml")
    cfg = ExperimentConfig.from_tree(tomllib.loads(toml))
    assert cfg.methods == ("unipred", "ivntr", "random", "oracle") and cfg.demos_for("blocks") == 100
    assert cfg.learn["invention"]["train"]["epochs"] == 100
    cells = {c.method: c for c in cfg.cells()}
    assert cells["unipred"].method_learn == {}
    assert ExperimentConfig.from_tree(tomllib.loads(toml)).method_learn["unipred-llm"]["proposer"]["endpoint"]


def test_the_documented_method_runs(tmp_path: Path) -> None:
    (code,) = _blocks("python")
    exec(compile(code, str(DOC), "exec"), {})
    rows = run_grid(toy(tmp_path, methods=("do-nothing",)))
    assert rows[0]["status"] == "done" and rows[0]["failures"] == "no-plan:4"


def test_the_display_writes_plain_lines_with_counts_and_eta_when_not_a_terminal() -> None:
    stream = io.StringIO()
    with _display(stream) as show:
        s = GridState(4, done=1, skipped=1, running=1, durations=[10.0])
        show(s, "table_clean/unipred/seed0: done (train 50%, test 50%)")
        show(s, "")  # a tick without news: no line
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1
    assert "2/4 cells: 1 done, 1 running, 0 failed, 1 skipped, eta 0:00:20 | table_clean/unipred/seed0" in lines[0]
