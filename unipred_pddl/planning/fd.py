"""Fast Downward through the driver script shipped inside the ``up-fast-downward`` wheel.

We call FD's own driver on PDDL files rather than going through unified-planning, because
unified-planning 1.3.0 has no derived predicates, while FD's translator handles axioms. The
default search, ``lazy_greedy([ff()])``, accepts axioms; lmcut-based configurations reject them.

A time limit (or a :class:`~.deadline.Deadline` shared with the caller) is passed to the driver
as ``--overall-time-limit`` (whole seconds, rounded up: the driver turns what is left of it into
CPU limits of its components, and a component whose limit rounds to 0 s dies at once), and the
driver runs in its own process group, which is killed when the deadline passes before it exits:
the driver's limit counts CPU time, our deadline wall-clock time of the whole call. A component
killed by its CPU limit (SIGXCPU) is reported as ``timeout``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InputError, ToolMissingError
from .deadline import Deadline

if TYPE_CHECKING:
    from ..logic import Task

DEFAULT_SEARCH = "lazy_greedy([ff()], preferred=[ff()])"

# Exit codes of FD's driver (driver/returncodes.py).
_STATUS_BY_CODE = {
    0: "solved",
    1: "solved",  # plan found, then out of memory (anytime configurations)
    2: "solved",  # plan found, then out of time
    3: "solved",  # plan found, then out of time and memory
    10: "unsolvable",  # translator proved it
    11: "unsolvable",  # search proved it
    12: "unsolved",  # search incomplete: no plan found
    20: "out-of-memory",
    21: "timeout",
    22: "out-of-memory",
    23: "timeout",
    24: "out-of-memory",
    30: "error",  # translate critical error
    31: "error",  # translate input error
    32: "error",  # search critical error
    33: "error",  # search input error
    34: "unsupported",
    35: "error",
    36: "out-of-memory",
    37: "out-of-memory",
}


class FastDownwardNotFound(ToolMissingError, RuntimeError):
    """Fast Downward (the ``up_fast_downward`` package) is not installed."""


@dataclass(frozen=True)
class ExternalPlanResult:
    """What an external planner returned: plan steps by name, and timing."""

    status: str  # solved | unsolvable | unsolved | timeout | out-of-memory | unsupported | error
    plan: tuple[tuple[str, tuple[str, ...]], ...] = ()
    cost: float | None = None
    seconds: float = 0.0
    planner: str = "fd"
    message: str = ""
    stats: dict[str, float] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status == "solved"


class UnknownAliasError(InputError, ValueError):
    """``--fd-alias`` names no configuration alias of Fast Downward's driver."""


def fd_aliases() -> list[str]:
    """The configuration aliases of the installed driver (``fast-downward.py --show-aliases``)."""
    proc = subprocess.run([sys.executable, str(driver_path()), "--show-aliases"], capture_output=True, text=True,
                          timeout=60, check=False)
    return [line.strip() for line in proc.stdout.splitlines() if line.strip()]


def check_alias(alias: str) -> None:
    """Raise ``UnknownAliasError`` listing the driver's aliases unless ``alias`` is one of them."""
    names = fd_aliases()
    if alias not in names:
        raise UnknownAliasError(f"--fd-alias: unknown Fast Downward alias {alias!r}; aliases: {', '.join(names)}")


def driver_path() -> Path:
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise FastDownwardNotFound("Fast Downward not found: install the 'up-fast-downward' package")
    path = Path(next(iter(spec.submodule_search_locations))) / "downward" / "fast-downward.py"
    if not path.exists():
        raise FastDownwardNotFound(f"Fast Downward driver missing at {path}")
    return path


_STEP = re.compile(r"^\s*\(([^()]*)\)\s*$")


def parse_plan_names(text: str) -> tuple[tuple[tuple[str, tuple[str, ...]], ...], float | None]:
    """Plan steps and the cost comment (``; cost = 8 (unit cost)``) of an IPC plan file."""
    steps: list[tuple[str, tuple[str, ...]]] = []
    cost: float | None = None
    for line in text.splitlines():
        if line.lstrip().startswith(";"):
            m = re.search(r"cost\s*=\s*([0-9.]+)", line)
            if m:
                cost = float(m.group(1))
            continue
        m = _STEP.match(line)
        if m:
            words = m.group(1).lower().split()
            if words:
                steps.append((words[0], tuple(words[1:])))
    return tuple(steps), cost


def solve_files(
    domain_file: str | os.PathLike[str],
    problem_file: str | os.PathLike[str],
    *,
    search: str | None = DEFAULT_SEARCH,
    alias: str | None = None,
    timeout: float | None = 60.0,
    keep_dir: str | os.PathLike[str] | None = None,
    deadline: Deadline | None = None,
) -> ExternalPlanResult:
    """Run FD's driver on two PDDL files; ``alias`` (e.g. ``lama-first``) overrides ``search``.

    ``deadline`` (else one of ``timeout`` seconds from now) bounds the call: FD gets the time
    that remains, and is killed with its process group if it is still running at the deadline."""
    if deadline is None:
        deadline = Deadline(timeout)
    driver = driver_path()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="unipred-fd-") as tmp:
        work = Path(keep_dir) if keep_dir is not None else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        plan_file = work / "plan.txt"
        cmd = [sys.executable, str(driver)]
        remaining = deadline.remaining()
        if remaining is not None:
            cmd += ["--overall-time-limit", str(max(1, math.ceil(remaining)))]
        cmd += ["--plan-file", str(plan_file), "--sas-file", str(work / "output.sas")]
        if alias:
            cmd += ["--alias", alias]
        cmd += [str(Path(domain_file).resolve()), str(Path(problem_file).resolve())]
        if not alias:
            cmd += ["--search", search or DEFAULT_SEARCH]
        returncode, log = _run_bounded(cmd, work, deadline)
        seconds = time.perf_counter() - start
        if returncode is None:
            return ExternalPlanResult("timeout", seconds=seconds,
                                      message=str(deadline.exceeded("Fast Downward (killed)")))
        plan_file = _best_plan_file(plan_file)
        status = _STATUS_BY_CODE.get(returncode, "error")
        if status == "error" and re.search(rf"exit code: -{signal.SIGXCPU.value}\b", log):
            status = "timeout"  # a component ran out of its share of the CPU limit
        if status == "timeout":
            return ExternalPlanResult(status, seconds=seconds, message=str(deadline.exceeded("Fast Downward")),
                                      stats=_stats_from_log(log))
        stats = _stats_from_log(log)
        if status == "solved" and plan_file.exists():
            steps, cost = parse_plan_names(plan_file.read_text())
            return ExternalPlanResult("solved", steps, cost if cost is not None else float(len(steps)),
                                      seconds, stats=stats)
        message = _last_error(log)
        if status == "unsupported":
            message += (" (the search configuration does not support a feature of the task, e.g. :derived axioms "
                        "or conditional effects with lmcut: try the default search or --fd-alias lama-first)")
        return ExternalPlanResult(status, seconds=seconds, message=message, stats=stats)


def _best_plan_file(plan_file: Path) -> Path:
    """``plan_file``, or for an anytime configuration (e.g. the ``lama`` alias), which writes
    ``plan_file.1``, ``plan_file.2``, ... each better than the one before, the last of those."""
    if plan_file.exists():
        return plan_file
    numbered = [p for p in plan_file.parent.glob(plan_file.name + ".*") if p.suffix[1:].isdigit()]
    return max(numbered, key=lambda p: int(p.suffix[1:])) if numbered else plan_file


def _run_bounded(cmd: list[str], cwd: Path, deadline: Deadline) -> tuple[int | None, str]:
    """Run ``cmd`` in a new process group; its exit code and output, or ``None`` when the deadline
    passed first (then the whole group, the driver's translator and search included, is killed)."""
    with subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          start_new_session=True) as proc:
        try:
            out, _ = proc.communicate(timeout=deadline.remaining())
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            return None, ""
        return proc.returncode, out


def _stats_from_log(log: str) -> dict[str, float]:
    stats: dict[str, float] = {}
    for key, pattern in (
        ("expanded", r"Expanded (\d+) state"),
        ("generated", r"Generated (\d+) state"),
        ("evaluated", r"Evaluated (\d+) state"),
        ("search_seconds", r"Search time: ([0-9.]+)s"),
        ("translate_seconds", r"Done! \[([0-9.]+)s CPU"),
    ):
        found = re.findall(pattern, log)
        if found:
            stats[key] = float(found[-1])
    return stats


def _last_error(log: str) -> str:
    lines = [ln for ln in log.splitlines() if ln.strip()]
    for ln in reversed(lines):
        if any(w in ln.lower() for w in ("error", "not stratifiable", "unsupported", "unsolvable")):
            return ln.strip()
    return lines[-1].strip() if lines else ""


def solve_task(task: Task, *, timeout: float | None = 60.0, search: str | None = DEFAULT_SEARCH,
               alias: str | None = None) -> ExternalPlanResult:
    """Write a core ``Task`` as PDDL and run FD on it."""
    from ..pddl_io import write_domain, write_problem

    with tempfile.TemporaryDirectory(prefix="unipred-fd-task-") as tmp:
        d, p = Path(tmp) / "domain.pddl", Path(tmp) / "problem.pddl"
        d.write_text(write_domain(task.domain))
        p.write_text(write_problem(task.problem, task.domain))
        return solve_files(d, p, timeout=timeout, search=search, alias=alias)
