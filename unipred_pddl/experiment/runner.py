"""The experiment grid: every (domain, seed, method) cell in its own resumable folder, run one after
another in this process or as Ray tasks.

Cell folder ``OUT/<domain>/<method>/seed<k>/``: ``cell.json`` (status ``running | done | failed |
skipped``, the cell's settings, start and end times, how often it was computed, and its results
row once done; written atomically), the method's training (a learning method's run folder:
``config.json``, ``stages/``, ``model/``, ``metrics.json``), and ``eval_<split>.json``. A ``done``
cell is never computed again; any other (never started, interrupted while ``running``, ``failed``,
``skipped``, an unreadable ``cell.json``) is run again and resumes where it stopped: a finished
training is loaded and a finished evaluation with the same settings is read back.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import sys
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from unipred_pddl.errors import InputError
from unipred_pddl.outputs import check_writable, write_text

from .methods import Cell, failure_cause, get_method, method_folder, method_names

log = logging.getLogger("unipred.experiment")

DEFAULT_METHODS = ("unipred", "no-derived-aware", "ivntr", "unipred-llm", "gnn-bc", "transformer-bc", "random",
                   "oracle")
DEFAULT_DOMAINS = ("satellites", "blocks", "tools", "packing", "table_clean")
SPLITS = ("train", "test")
STATUSES = ("done", "skipped", "failed")
COLUMNS = ("domain", "seed", "method", "status", "demos", "tasks", "train_success", "test_success", "tau_s",
           "tau_predinv_s", "tau_predsel_s", "tau_skill_s", "classifier_trainings", "mean_planning_s",
           "failures", "reason")
TIMING_COLUMNS = ("tau_s", "tau_predinv_s", "tau_predsel_s", "tau_skill_s", "mean_planning_s")


class ExperimentError(InputError, ValueError):
    """A grid that cannot run as given (an unknown method, a bad config key, ray missing)."""


@dataclass(frozen=True)
class ExperimentConfig:
    """A grid (the keys of an experiment TOML file; docs/experiments.md)."""

    domains: tuple[str, ...] = DEFAULT_DOMAINS
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    methods: tuple[str, ...] = DEFAULT_METHODS
    demos: int | None = None  # demonstrations per learning cell; None: the paper's count per domain
    demos_per_domain: dict[str, int] = field(default_factory=dict)  # per-domain counts over the paper's
    tasks: int = 50  # evaluation tasks per split (train and test)
    budget: float = 20.0  # seconds per task: a learned method's overall planning deadline, the oracle's
    # task-planning limit, a random rollout's time limit
    max_steps: int = 100  # actions of a random rollout
    out: str = "runs/experiment"
    ray: bool | None = None  # None: on Ray when it is installed; False: in this process, one cell at a time
    address: str | None = None  # an existing Ray cluster (ray://... or host:port); None: a local one
    ray_cpus: int | None = None  # CPUs of the local Ray cluster (None: every core)
    cpus_per_cell: float = 1.0  # CPUs one cell reserves on Ray
    plugins: tuple[str, ...] = ()  # modules imported first (and in every Ray worker): they register methods
    learn: dict[str, Any] = field(default_factory=dict)  # LearnConfig overrides for every learning method
    method_learn: dict[str, dict[str, Any]] = field(default_factory=dict)  # per method, laid over `learn`

    def demos_for(self, domain: str) -> int:
        from unipred_pddl.eval.bench_learn import DEMOS

        if self.demos is not None:
            return self.demos
        return int(self.demos_per_domain.get(domain, DEMOS.get(domain, 50)))

    def cells(self) -> list[Cell]:
        out = Path(self.out)
        return [Cell(d, m, s, self.demos_for(d), self.tasks, self.budget, method_folder(out, d, m, s),
                     dict(self.learn), dict(self.method_learn.get(m, {})), self.max_steps)
                for d in self.domains for m in self.methods for s in self.seeds]

    @staticmethod
    def from_tree(tree: Mapping[str, Any], source: str = "config") -> ExperimentConfig:
        import re

        from unipred_pddl.learning.config_io import ConfigError, config_from_json

        try:
            return config_from_json(ExperimentConfig, dict(tree), "ExperimentConfig")
        except ConfigError as e:  # "ExperimentConfig: unknown option seed (..)" -> "SOURCE: seed: unknown option (..)"
            msg = re.sub(r"^(\S+): unknown option (\S+) \(", r"\1.\2: unknown option (", str(e))
            msg = re.sub(r"^ExperimentConfig[.:]\s*", "", msg)
            raise ExperimentError(f"{source}: {msg}") from None


def read_config(path: Path) -> dict[str, Any]:
    """An experiment TOML file as a table (its keys are ``ExperimentConfig``'s)."""
    import tomllib

    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ExperimentError(f"{path}: cannot read the config file ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise ExperimentError(f"{path}: not valid TOML: {e}") from None
    return doc


def import_plugins(modules: Sequence[str]) -> None:
    import importlib

    for m in modules:
        try:
            importlib.import_module(m)
        except ImportError as e:
            raise ExperimentError(f"plugin {m}: cannot import it ({e})") from None


def check_methods(config: ExperimentConfig) -> None:
    """Every method registered, every domain buildable, sizes that make sense: before any cell runs."""
    known = set(method_names())
    unknown = [m for m in config.methods if m not in known]
    if unknown:
        raise ExperimentError(f"unknown method{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} "
                              f"(known: {', '.join(method_names())})")
    if not config.domains or not config.seeds or not config.methods:
        raise ExperimentError("the grid is empty: give at least one domain, seed and method")
    if (config.demos is not None and config.demos < 1) or config.tasks < 1 or config.budget <= 0 \
            or config.max_steps < 1 or config.cpus_per_cell <= 0:
        raise ExperimentError("demos, tasks and max_steps must be at least 1, budget and cpus_per_cell above 0")
    from envs2d.registry import env_factory

    for d in config.domains:
        env_factory(d)  # UnknownEnvError (bad input) names the known ones


# -- one cell ---------------------------------------------------------------------------------------------

def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="microseconds")


def read_cell(folder: Path) -> dict[str, Any] | None:
    """A cell's ``cell.json``, or None when it is missing or unreadable (then the cell is run again)."""
    try:
        doc = json.loads((folder / "cell.json").read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("status") in (*STATUSES, "running") else None


def _write_cell(folder: Path, doc: Mapping[str, Any]) -> None:
    write_text(folder / "cell.json", json.dumps(doc, indent=1, sort_keys=True) + "\n")


def finished_row(cell: Cell) -> dict[str, Any] | None:
    """The results row of a cell that is done with these settings, and evaluated with the method's
    current evaluation settings (``Method.evaluation_settings``), else None."""
    doc = read_cell(cell.folder)
    if doc is None or doc.get("status") != "done" or doc.get("spec") != cell.spec():
        return None
    if doc.get("evaluation", {}) != get_method(cell.method).evaluation_settings(cell):
        return None  # evaluated otherwise (a changed planner): evaluated again, nothing relearned
    row = doc.get("row")
    return row if isinstance(row, dict) else None


def pin_threads() -> None:
    """One thread per cell: torch and the BLAS libraries."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"
    try:
        import torch
    except ModuleNotFoundError:
        return
    torch.set_num_threads(1)


def run_cell(cell: Cell) -> dict[str, Any]:
    """Run (or resume) one cell; returns its results row (``COLUMNS``). A done cell is read back."""
    row = finished_row(cell)
    if row is not None:
        return {**row, "computed": False}
    check_writable(cell.folder)
    old = read_cell(cell.folder) or {}
    doc: dict[str, Any] = {"spec": cell.spec(), "status": "running", "started": _now(),
                           "computed": int(old.get("computed", 0)) + 1, "pid": os.getpid()}
    if old.get("spec") not in (None, cell.spec()) and old.get("status") == "done":
        doc["previous_spec"] = old.get("spec")
    method = get_method(cell.method)
    reason = method.skip_reason(cell)
    if reason is not None:
        row = _row(cell, "skipped", reason=reason)
        _write_cell(cell.folder, {**doc, "status": "skipped", "finished": _now(), "reason": reason, "row": row})
        return {**row, "computed": True}
    _write_cell(cell.folder, doc)
    t0 = time.perf_counter()
    try:
        metrics = method.train(cell)
        evals = {s: _evaluation(method, cell, s) for s in SPLITS}
    except Exception as e:  # a row, not a crash of the grid: say what failed
        reason = f"{type(e).__name__}: {e}".replace("\n", " ")
        (cell.folder / "error.txt").write_text("".join(traceback.format_exception(e)))
        row = _row(cell, "failed", reason=reason)
        seconds = time.perf_counter() - t0
        _write_cell(cell.folder, {**doc, "status": "failed", "finished": _now(), "reason": reason, "row": row,
                                  "seconds": seconds})
        return {**row, "computed": True, "seconds": seconds}
    row = _row(cell, "done", metrics, evals)
    seconds = time.perf_counter() - t0
    _write_cell(cell.folder, {**doc, "status": "done", "finished": _now(), "row": row, "seconds": seconds,
                              "evaluation": method.evaluation_settings(cell)})
    return {**row, "computed": True, "seconds": seconds}


def _evaluation(method: Any, cell: Cell, split: str) -> dict[str, Any]:
    """``eval_<split>.json`` when it was made with these settings, else a new evaluation (written)."""
    path = cell.folder / f"eval_{split}.json"
    key = {"tasks": cell.tasks, "seed": cell.seed, "budget": cell.budget, "max_steps": cell.max_steps,
           **method.evaluation_settings(cell)}
    try:
        old = json.loads(path.read_text())
        if isinstance(old, dict) and old.get("settings") == key:
            return old
    except (OSError, ValueError):
        pass
    res = dict(method.evaluate(cell, split, cell.tasks, cell.seed, cell.budget))
    res["settings"] = key
    write_text(path, json.dumps(res, indent=1) + "\n")
    return res


def _row(cell: Cell, status: str, metrics: Mapping[str, Any] | None = None,
         evals: Mapping[str, Mapping[str, Any]] | None = None, reason: str = "") -> dict[str, Any]:
    m = metrics or {}
    ev = evals or {}

    def num(key: str) -> float | str:
        v = m.get(key)
        return float(v) if isinstance(v, (int, float)) else ""

    causes: dict[str, int] = {}
    for e in ev.values():
        for r in e.get("per_task", []):
            if not r.get("solved"):
                c = failure_cause(str(r.get("reason", "")))
                causes[c] = causes.get(c, 0) + 1
    test = ev.get("test", {})
    return {"domain": cell.domain, "seed": cell.seed, "method": cell.method, "status": status,
            "demos": cell.demos, "tasks": cell.tasks,
            "train_success": ev["train"]["success_rate"] if "train" in ev else "",
            "test_success": ev["test"]["success_rate"] if "test" in ev else "",
            "tau_s": num("tau_total_s"), "tau_predinv_s": num("tau_predinv_s"), "tau_predsel_s": num("tau_predsel_s"),
            "tau_skill_s": num("tau_skill_s"),
            "classifier_trainings": int(m["classifier_trainings"]) if "classifier_trainings" in m else "",
            "mean_planning_s": test.get("mean_planning_s", ""),
            "failures": ";".join(f"{k}:{v}" for k, v in sorted(causes.items())), "reason": reason}


def _lost_cell(cell: Cell, error: Exception) -> dict[str, Any]:
    """The row of a cell whose Ray task returned no row (its worker died, or the task did not start).

    A worker that died mid-cell left ``cell.json`` saying ``running``: it is rewritten as ``failed``
    with the reason, so the folder does not claim a run that no longer exists (the next run resumes
    it, as any cell that is not done). A cell that the worker finished before the result was lost
    is read back."""
    row = finished_row(cell)
    if row is not None:
        return {**row, "computed": True}
    reason = f"Ray task failed: {type(error).__name__}: {error}".replace("\n", " ")
    row = _row(cell, "failed", reason=reason)
    old = read_cell(cell.folder) or {}
    doc = {**old, "spec": cell.spec(), "status": "failed", "finished": _now(), "reason": reason, "row": row}
    doc.setdefault("computed", int(old.get("computed", 0)))
    try:
        _write_cell(cell.folder, doc)
    except OSError as e:  # the row still says why; the cell runs again next time either way
        log.warning("%s: cannot record the failure in cell.json (%s)", _name(cell), e)
    return {**row, "computed": True}


def _ray_cell(cell: dict[str, Any], plugins: list[str]) -> dict[str, Any]:
    """A cell as a Ray task: threads pinned, the plugins imported, then ``run_cell``."""
    pin_threads()
    import_plugins(plugins)
    return run_cell(Cell.from_json(cell))


# -- the grid ---------------------------------------------------------------------------------------------

@dataclass
class GridState:
    """What the display shows: counts per status and the cells' durations (for the ETA)."""

    total: int
    slots: int = 1
    done: int = 0
    failed: int = 0
    skipped: int = 0
    running: int = 0
    durations: list[float] = field(default_factory=list)

    @property
    def finished(self) -> int:
        return self.done + self.failed + self.skipped

    def eta(self) -> float | None:
        if not self.durations:
            return None
        left = self.total - self.finished
        return sum(self.durations) / len(self.durations) * left / max(1, self.slots)

    def add(self, row: Mapping[str, Any], seconds: float | None) -> None:
        """Count a finished cell; a computed one's own time (``row["seconds"]``, else ``seconds``) feeds the ETA."""
        status = row["status"]
        setattr(self, status, getattr(self, status) + 1)
        took = row.get("seconds", seconds)
        if isinstance(took, (int, float)) and row.get("computed") and status == "done":
            self.durations.append(float(took))


Display = Callable[[GridState, str], None]


def run_grid(config: ExperimentConfig, display: Display | None = None) -> list[dict[str, Any]]:
    """Run every cell of the grid (skipping the finished ones), then write ``OUT/results.csv``,
    ``OUT/results.md`` and the plots. Returns the rows, each with ``computed`` (whether this call
    computed the cell)."""
    import_plugins(config.plugins)
    check_methods(config)
    out = check_writable(Path(config.out))
    write_text(out / "experiment.json", json.dumps(_config_json(config), indent=1, sort_keys=True) + "\n")
    cells = config.cells()
    use_ray = _use_ray(config)
    state = GridState(len(cells))
    show = display or (lambda s, msg: None)
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for i, c in enumerate(cells):  # a finished cell is not even sent to a worker
        row = finished_row(c)
        if row is None:
            todo.append(i)
        else:
            rows[i] = {**row, "computed": False}
            state.add(rows[i], None)
    show(state, f"{len(cells)} cells, {len(cells) - len(todo)} already finished"
                f"{', on Ray' if use_ray and todo else ''}")
    if use_ray and todo:
        _run_on_ray(config, cells, todo, rows, state, show)
    else:
        pin_threads()
        for i in todo:
            c = cells[i]
            state.running = 1
            show(state, f"{_name(c)}: running")
            t0 = time.perf_counter()
            rows[i] = run_cell(c)
            state.running = 0
            state.add(rows[i], time.perf_counter() - t0)
            show(state, f"{_name(c)}: {_outcome(rows[i])}")
    ordered = [rows[i] for i in range(len(cells))]
    from .results import write_results

    write_results(out, ordered)
    return ordered


def report_grid(config: ExperimentConfig) -> tuple[list[dict[str, Any]], list[Cell]]:
    """``OUT/results.csv``, ``results.md`` and the plots from the cells of the grid that are
    finished (done with these settings and evaluation settings, skipped or failed), computing
    nothing: the results so far of a grid that is still running elsewhere or will resume later.
    Returns the rows and the cells left out (never started, running, or to be evaluated again)."""
    import_plugins(config.plugins)
    check_methods(config)
    out = Path(config.out)
    rows: list[dict[str, Any]] = []
    left: list[Cell] = []
    for c in config.cells():
        row = finished_row(c)
        if row is None:
            doc = read_cell(c.folder)
            ended = doc is not None and doc.get("status") in ("skipped", "failed") \
                and doc.get("spec") == c.spec() and isinstance(doc.get("row"), dict)
            row = doc["row"] if ended and doc is not None else None
        if row is None:
            left.append(c)
        else:
            rows.append({**row, "computed": False})
    if rows:
        from .results import write_results

        write_results(check_writable(out), rows)
    return rows, left


def _name(c: Cell) -> str:
    return f"{c.domain}/{c.method}/seed{c.seed}"


def _outcome(row: Mapping[str, Any]) -> str:
    if row["status"] == "done":
        return f"done (train {100 * float(row['train_success']):.0f}%, test {100 * float(row['test_success']):.0f}%)"
    return f"{row['status']}: {row['reason']}"


def _config_json(config: ExperimentConfig) -> dict[str, Any]:
    from unipred_pddl.learning.config_io import config_to_json

    data: dict[str, Any] = config_to_json(config)
    return data


def ray_available() -> bool:
    try:
        import ray  # noqa: F401
    except ModuleNotFoundError:
        return False
    return True


def _use_ray(config: ExperimentConfig) -> bool:
    if config.ray is False:
        if config.address:
            raise ExperimentError("--address names a Ray cluster, but --no-ray runs the cells in this process")
        return False
    if ray_available():
        return True
    if config.address or config.ray:
        raise ExperimentError("Ray is not installed: the distributed runner needs the 'dist' extra: "
                              "pip install 'unipred-pddl[dist]' (or run without --address, in this process)")
    return False


def _run_on_ray(config: ExperimentConfig, cells: list[Cell], todo: list[int], rows: dict[int, dict[str, Any]],
                state: GridState, show: Display) -> None:
    import ray

    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"  # inherited by the workers of a local cluster
    started = False
    if not ray.is_initialized():
        env_vars = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        if config.address:
            path = os.pathsep.join(p for p in sys.path if p)
            ray.init(address=config.address, runtime_env={"env_vars": {**env_vars, "PYTHONPATH": path}},
                     log_to_driver=False)
        else:
            ray.init(num_cpus=config.ray_cpus, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        total_cpus = float(ray.cluster_resources().get("CPU", 1.0))
        state.slots = max(1, int(total_cpus // max(config.cpus_per_cell, 1e-9)))
        # max_retries=0: Ray would otherwise rerun a cell whose worker died (up to 3 times by default),
        # repeating a crash such as running out of memory and hiding it; instead the cell is reported
        # failed now and the next run resumes it from its finished stages. retry_exceptions stays off:
        # run_cell turns a method's exception into a failed row itself.
        remote = ray.remote(num_cpus=config.cpus_per_cell, max_retries=0, retry_exceptions=False)(_ray_cell)
        pending = {remote.remote(cells[i].to_json(), list(config.plugins)): (i, time.perf_counter()) for i in todo}
        state.running = min(len(pending), state.slots)
        show(state, f"{len(pending)} cells sent to Ray ({state.slots} at a time)")
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=2.0)
            for ref in ready:
                i, t0 = pending.pop(ref)
                try:
                    rows[i] = ray.get(ref)
                except Exception as e:  # the worker died (killed, out of memory) or the task could not start
                    rows[i] = _lost_cell(cells[i], e)
                state.running = min(len(pending), state.slots)
                state.add(rows[i], time.perf_counter() - t0)
                show(state, f"{_name(cells[i])}: {_outcome(rows[i])}")
            if not ready:
                show(state, "")
    finally:
        if started:
            ray.shutdown()


def with_overrides(config: ExperimentConfig, **flags: Any) -> ExperimentConfig:
    """``config`` with every flag that is not None set (flags override the file)."""
    given = {k: v for k, v in flags.items() if v is not None}
    return replace(config, **given)
