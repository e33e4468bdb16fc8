"""Resuming a grid: a finished cell is never recomputed, a lost status recomputes only its cell, and
a cell killed during training resumes at its unfinished stage."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from grid_helpers import toy

from unipred_pddl.experiment.runner import run_grid


def _cell(out: Path, method: str, seed: int, domain: str = "table_clean") -> Path:
    return out / domain / method / f"seed{seed}" / "cell.json"


def test_a_rerun_recomputes_only_the_cells_whose_status_was_deleted_or_corrupted(tmp_path: Path) -> None:
    cfg = toy(tmp_path, seeds=(0, 1))
    first = run_grid(cfg)
    assert all(r["computed"] for r in first) and len(first) == 4
    stamps = {p: json.loads(p.read_text())["finished"] for p in tmp_path.rglob("cell.json")}
    again = run_grid(cfg)
    assert not any(r["computed"] for r in again)
    assert {p: json.loads(p.read_text())["finished"] for p in tmp_path.rglob("cell.json")} == stamps
    _cell(tmp_path, "random", 1).unlink()
    _cell(tmp_path, "oracle", 0).write_text('{"status": "do')  # a half-written file
    third = run_grid(cfg)
    computed = {(r["method"], r["seed"]) for r in third if r["computed"]}
    assert computed == {("random", 1), ("oracle", 0)}
    for p, stamp in stamps.items():
        doc = json.loads(p.read_text())
        assert doc["status"] == "done"
        assert (doc["finished"] == stamp) == (p not in (_cell(tmp_path, "random", 1), _cell(tmp_path, "oracle", 0)))
    assert [r["test_success"] for r in third] == [r["test_success"] for r in first]


def test_a_cell_killed_during_training_resumes_at_its_unfinished_stage(tmp_path: Path) -> None:
    out = tmp_path / "grid"
    code = ("import sys; sys.path.insert(0, sys.argv[2]); from pathlib import Path; from grid_helpers import toy; "
            "from unipred_pddl.experiment.runner import run_grid; "
            "run_grid(toy(Path(sys.argv[1]), methods=('unipred',)))")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-c", code, str(out), str(Path(__file__).parent)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    folder = out / "table_clean" / "unipred" / "seed0"
    data_stage = folder / "stages" / "data.json"
    deadline = time.monotonic() + 120
    while not data_stage.is_file() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert data_stage.is_file(), proc.stderr.read().decode() if proc.stderr else ""
    os.killpg(proc.pid, signal.SIGKILL)  # during the invention stage
    proc.wait()
    assert json.loads((folder / "cell.json").read_text())["status"] == "running"
    assert not (folder / "stages" / "invention.json").is_file()
    data_written = data_stage.stat().st_mtime_ns
    manifest = (folder / "data" / "manifest.json").stat().st_mtime_ns

    rows = run_grid(toy(out, methods=("unipred",)))
    assert rows[0]["status"] == "done" and rows[0]["computed"], rows[0]["reason"]
    doc = json.loads((folder / "cell.json").read_text())
    assert doc["computed"] == 2  # the killed attempt and this one
    assert data_stage.stat().st_mtime_ns == data_written  # the demonstrations were not collected again
    assert (folder / "data" / "manifest.json").stat().st_mtime_ns == manifest
    assert all((folder / "stages" / f"{s}.json").is_file() for s in ("invention", "selection", "skills"))
    # a finished cell: a rerun reads it back
    again = run_grid(toy(out, methods=("unipred",)))
    assert not again[0]["computed"] and json.loads((folder / "cell.json").read_text())["computed"] == 2


def test_a_report_writes_the_finished_cells_and_computes_nothing(tmp_path: Path) -> None:
    from dataclasses import replace

    from typer.testing import CliRunner

    from unipred_pddl.cli import get_app
    from unipred_pddl.experiment.results import read_csv
    from unipred_pddl.experiment.runner import report_grid

    cfg = toy(tmp_path)
    run_grid(cfg)
    done = read_csv(tmp_path / "results.csv")
    (tmp_path / "results.csv").unlink()
    rows, left = report_grid(replace(cfg, seeds=(0, 1)))
    assert [(r["method"], r["seed"]) for r in rows] == [("random", 0), ("oracle", 0)]
    assert sorted((c.method, c.seed) for c in left) == [("oracle", 1), ("random", 1)]
    assert read_csv(tmp_path / "results.csv") == done
    assert not (tmp_path / "table_clean" / "random" / "seed1").exists()
    empty = tmp_path / "elsewhere"
    res = CliRunner().invoke(get_app(), ["experiment", "--report", "--methods", "random,unipred", "--domains",
                                         "table_clean", "--seeds", "0", "--out", str(empty)])
    assert res.exit_code == 0, res.output
    assert "0 of 2 cells finished; not finished: table_clean/random/seed0, table_clean/unipred/seed0" in res.output
    assert not empty.exists()
