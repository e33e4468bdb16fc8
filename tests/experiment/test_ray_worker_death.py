"""A Ray worker killed mid-cell: the run reports that cell failed without hanging, the other cells
finish, and a rerun computes only the killed cell, from its unfinished stage."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from unipred_pddl.experiment.results import read_csv
from unipred_pddl.experiment.runner import ray_available

# A method with two stages: the first writes stage1.json (kept across runs, as a learning method's
# finished stages are), the second writes the worker's pid and then blocks while OUT/block exists.
PLUGIN = textwrap.dedent('''
    import os
    import time

    from unipred_pddl.experiment import Method, TaskResult, register_method


    @register_method
    class Stall(Method):
        name = "stall"

        def train(self, cell):
            stage = cell.folder / "stage1.json"
            if not stage.is_file():
                stage.write_text("{}")
            block = cell.folder.parents[2] / "block"
            (cell.folder / "worker.pid").write_text(str(os.getpid()))
            end = time.monotonic() + 120
            while block.exists() and time.monotonic() < end:
                time.sleep(0.05)
            return {}

        def solve(self, cell, env, task, rng, budget):
            return TaskResult(False, reason="no abstract plan from the current state")
''')

RUN = ("import sys; from pathlib import Path; from unipred_pddl.experiment.runner import ExperimentConfig, run_grid; "
       "run_grid(ExperimentConfig(domains=('table_clean',), seeds=(0,), methods=('stall', 'random', 'oracle'), "
       "tasks=1, budget=10.0, max_steps=10, out=sys.argv[1], ray=True, ray_cpus=2, plugins=('stall_method',)))")


def _grid(out: Path, env: dict[str, str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-c", RUN, str(out)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)


def _finish(proc: subprocess.Popen[bytes], timeout: float) -> str:
    """Wait for the grid process (it must not hang); its stderr."""
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"the grid did not finish within {timeout:g} s after the worker was killed")
    return err.decode(errors="replace")


def test_a_ray_worker_killed_mid_cell_fails_only_that_cell_and_a_rerun_resumes_it(tmp_path: Path) -> None:
    if not ray_available():
        pytest.skip("ray is not installed (the 'dist' extra)")
    (tmp_path / "plugin").mkdir()
    (tmp_path / "plugin" / "stall_method.py").write_text(PLUGIN)
    repo = str(Path(__file__).resolve().parents[2])
    path = os.pathsep.join([str(tmp_path / "plugin"), repo, os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path, "OMP_NUM_THREADS": "1"}  # the local cluster's workers inherit it
    out = tmp_path / "grid"
    out.mkdir()
    (out / "block").touch()
    cell = out / "table_clean" / "stall" / "seed0"

    proc = _grid(out, env)
    deadline = time.monotonic() + 60
    while not (cell / "worker.pid").is_file() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert (cell / "worker.pid").is_file(), _finish(proc, 10)
    assert json.loads((cell / "cell.json").read_text())["status"] == "running"
    os.kill(int((cell / "worker.pid").read_text()), signal.SIGKILL)
    err = _finish(proc, 60)
    assert proc.returncode == 0, err

    rows = {r["method"]: r for r in read_csv(out / "results.csv")}
    assert rows["stall"]["status"] == "failed" and "Ray task failed" in rows["stall"]["reason"], rows["stall"]
    assert rows["random"]["status"] == "done" and rows["oracle"]["status"] == "done"
    doc = json.loads((cell / "cell.json").read_text())
    assert doc["status"] == "failed" and doc["computed"] == 1 and doc["reason"] == rows["stall"]["reason"]
    done = {m: (out / "table_clean" / m / "seed0" / "cell.json").stat().st_mtime_ns for m in ("random", "oracle")}
    stage1 = (cell / "stage1.json").stat().st_mtime_ns

    (out / "block").unlink()
    proc = _grid(out, env)
    err = _finish(proc, 60)
    assert proc.returncode == 0, err
    rows = {r["method"]: r for r in read_csv(out / "results.csv")}
    assert {m: r["status"] for m, r in rows.items()} == {"stall": "done", "random": "done", "oracle": "done"}
    doc = json.loads((cell / "cell.json").read_text())
    assert doc["status"] == "done" and doc["computed"] == 2  # the killed attempt and this one
    assert (cell / "stage1.json").stat().st_mtime_ns == stage1  # its finished stage was not redone
    assert {m: (out / "table_clean" / m / "seed0" / "cell.json").stat().st_mtime_ns for m in done} == done
