"""``unipred plan`` and ``unipred validate``: plan PDDL tasks with any of our planners.

Exit codes (``unipred_pddl.errors``): 0 solved (or plan valid); 1 not solved / timeout (or plan
invalid), a planner that is not installed, or an internal error; 2 bad input (``InputError``: a
PDDL file, an unknown planner, engine or heuristic, a ``--timeout`` that is not a positive number
of seconds). One table per command (:data:`PLAN`, :data:`VALIDATE`) generates both its argparse
parser, which runs it from the shell (this is the path users time against Fast Downward: nothing
here imports typer, click, rich, torch, numpy or unified-planning unless the chosen planner needs
it), and its typer command, which lists it, renders its ``--help`` and runs it inside the app.

``--timeout`` is one deadline for the whole command (Fast Downward's ``--overall-time-limit``):
it starts before the files are read, the reader is checked before and after it runs, and the
same :class:`~unipred_pddl.planning.deadline.Deadline` goes down into grounding, heuristic set-up
and search (built-in planners), into Fast Downward's driver as its remaining time, with a kill
of its process group if it overruns (``fd``), and around a child process that runs the
unified-planning engine and is killed at the deadline (``up:<engine>``). On expiry the status is
``timeout`` with the phase in the message, exit 1.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from ..errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, InputError, ToolMissingError
from .spec import Command, Param, add_typer_command, parse_args

if TYPE_CHECKING:
    from ..planning.deadline import Deadline


class _Exit(Exception):
    def __init__(self, code: int) -> None:
        self.code = code


def _fail(message: str, as_json: bool, code: int = EXIT_BAD_INPUT, status: str = "bad-input") -> _Exit:
    """Report ``message`` (a JSON object on stdout with ``--json``, else a line on stderr); the
    ``_Exit`` to raise ends the command with ``code``."""
    if as_json:
        print(json.dumps({"status": status, "error": message}))
    else:
        print(message, file=sys.stderr)
    return _Exit(code)


def _input_message(err: InputError) -> str:
    """A PDDL error reads ``file:line:col: error: ...`` already; other input errors get the prefix."""
    from ..pddl_io import PDDLError

    return str(err) if isinstance(err, PDDLError) else f"error: {err}"


def parse_timeout(text: str) -> float | None:
    """``--timeout``: a positive number of seconds, or ``inf``/``none`` for no limit (``None``).
    Zero, negative, NaN and non-numbers are bad input (``InputError`` naming the flag)."""
    word = text.strip().lower()
    if word in ("inf", "infinity", "none"):
        return None
    try:
        value = float(word)
    except ValueError:
        value = math.nan
        if word not in ("nan", "-nan", "+nan"):
            raise InputError(f"--timeout: expected a positive number of seconds (or inf), got {text!r}") from None
    if math.isnan(value) or value <= 0:
        raise InputError(f"--timeout: expected a positive number of seconds (or inf), got {text!r}")
    return None if math.isinf(value) else value


def _check_planner(planner: str, heuristic: str, fd_search: str | None = None, fd_alias: str | None = None) -> None:
    """Reject an unknown planner, heuristic, unified-planning engine or Fast Downward alias (and
    Fast Downward flags with another planner) before reading the files."""
    if (fd_search is not None or fd_alias is not None) and planner != "fd":
        raise InputError("--fd-search and --fd-alias are for --planner fd")
    if fd_search is not None and fd_alias is not None:
        raise InputError("give --fd-search or --fd-alias, not both (an alias sets the search)")
    if fd_search is not None and not fd_search.strip():
        raise InputError("--fd-search: expected a Fast Downward search, e.g. 'astar(lmcut())'")
    if planner in ("gbfs", "astar"):
        from ..planning.heuristics import HEURISTICS

        if heuristic not in HEURISTICS:
            raise InputError(f"unknown heuristic {heuristic!r}: use {', '.join(HEURISTICS)}")
    elif planner.startswith("up:"):
        from ..planning.up_bridge import check_engine

        check_engine(planner[3:])
    elif planner == "fd":
        if fd_alias is not None:
            from ..planning.fd import check_alias

            check_alias(fd_alias)
    else:
        raise InputError(f"unknown planner {planner!r}: use gbfs, astar, fd or up:<engine>")


def _read(domain: Path, problem: Path, as_json: bool) -> Any:
    import warnings

    from ..pddl_io import PDDLWarning, read_task

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PDDLWarning)
        try:
            task = read_task(domain, problem)
        except InputError as e:  # PDDLError, UnstratifiableAxiomsError
            raise _fail(_input_message(e), as_json) from None
        except OSError as e:
            raise _fail(f"error: {e}", as_json) from None
    if not as_json:
        for w in caught:
            print(str(w.message), file=sys.stderr)
    return task


def _run_planner(task: Any, domain: Path, problem: Path, planner: str, heuristic: str,
                 deadline: Deadline, fd_search: str | None = None, fd_alias: str | None = None) -> dict[str, Any]:
    """One result shape for every planner: status, plan (list of steps), cost, stats."""
    if planner in ("gbfs", "astar"):
        from ..planning.search import plan

        search: Literal["gbfs", "astar"] = "astar" if planner == "astar" else "gbfs"
        res = plan(task, search=search, heuristic=heuristic, deadline=deadline)
        steps = [(s.operator, tuple(s.objects)) for s in (res.plan or ())]
        return {"status": res.status, "planner": planner, "heuristic": heuristic, "plan": steps,
                "cost": res.cost, "stats": res.stats.as_dict(), "message": res.reason}
    if planner == "fd":
        from ..planning.fd import DEFAULT_SEARCH, solve_files

        ext = solve_files(domain, problem, deadline=deadline, search=fd_search or DEFAULT_SEARCH, alias=fd_alias)
    else:  # up:<engine>, checked by _check_planner
        from ..planning.up_bridge import solve_with_up_bounded

        ext = solve_with_up_bounded(task, planner[3:], deadline)
    return {"status": ext.status, "planner": ext.planner, "plan": list(ext.plan), "cost": ext.cost,
            "stats": {**ext.stats, "total_seconds": ext.seconds}, "message": ext.message}


def _fmt_step(step: tuple[str, tuple[str, ...]]) -> str:
    return "(" + " ".join((step[0], *step[1])) + ")"


def plan_cmd(domain: Path, problem: Path, planner: str = "gbfs", heuristic: str = "hadd+hff",
             timeout: float | str | None = 60.0, validate: bool = False, as_json: bool = False,
             fd_search: str | None = None, fd_alias: str | None = None) -> int:
    """Plan a PDDL task and print the plan and statistics; ``timeout`` (seconds, ``None`` = no
    limit) covers the whole command. ``fd_search`` / ``fd_alias`` go to Fast Downward's driver
    (``--search`` / ``--alias``) with ``planner="fd"``."""
    from ..planning.deadline import Deadline

    try:
        limit = parse_timeout(timeout) if isinstance(timeout, str) else timeout
        if limit is not None:
            limit = parse_timeout(repr(float(limit)))
        deadline = Deadline(limit)
        _check_planner(planner, heuristic, fd_search, fd_alias)
    except InputError as e:
        raise _fail(_input_message(e), as_json) from None
    except ToolMissingError as e:  # e.g. unified-planning not installed: not the user's input
        raise _fail(f"error: {e}", as_json, EXIT_FAILED, "error") from None
    phase = "planner start-up" if deadline.expired() else "reading"  # e.g. importing unified-planning
    task = _read(domain, problem, as_json)
    if deadline.expired():
        out: dict[str, Any] = {"status": "timeout", "planner": planner, "plan": [], "cost": None, "stats": {},
                               "message": str(deadline.exceeded(phase))}
    else:
        out = _plan_read_task(task, domain, problem, planner, heuristic, deadline, as_json, fd_search, fd_alias)
    if validate and out["status"] == "solved":
        from ..planning.validate import validate_plan

        report = validate_plan(task, out["plan"])
        out["validation"] = {"valid": report.valid, "message": str(report)}
    if as_json:
        out = {**out, "plan": [_fmt_step(s) for s in out["plan"]], "length": len(out["plan"])}
        print(json.dumps(_finite(out), default=lambda v: _finite(float(v)), allow_nan=False))
    else:
        _print_human(out)
    solved = out["status"] == "solved" and out.get("validation", {}).get("valid", True)
    return EXIT_OK if solved else EXIT_FAILED


def _finite(x: Any) -> Any:
    """``x`` made JSON: NaN and infinities (which ``json.dumps`` would print as the non-JSON
    ``NaN``/``Infinity``) become ``null``, in nested dicts and lists too."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _plan_read_task(task: Any, domain: Path, problem: Path, planner: str, heuristic: str, deadline: Deadline,
                    as_json: bool, fd_search: str | None = None, fd_alias: str | None = None) -> dict[str, Any]:
    try:
        return _run_planner(task, domain, problem, planner, heuristic, deadline, fd_search, fd_alias)
    except InputError as e:  # a flag, or e.g. unstratifiable axioms or a cost found while grounding
        raise _fail(_input_message(e), as_json) from None
    except ToolMissingError as e:  # e.g. Fast Downward not installed: not the user's input
        raise _fail(f"error: {e}", as_json, EXIT_FAILED, "error") from None


def _print_human(out: dict[str, Any]) -> None:
    for s in out["plan"]:
        print(_fmt_step(s))
    stats = out["stats"]
    keys = ("expanded", "generated", "evaluated", "ground_seconds", "search_seconds", "total_seconds")
    shown = ", ".join(f"{k}={_num(stats[k])}" for k in keys if k in stats)
    cost = out["cost"]
    print(f"; {out['planner']}: {out['status']}"
          + (f", length {len(out['plan'])}, cost {_num(cost)}" if out["status"] == "solved" else "")
          + (f"; {shown}" if shown else ""))
    if out.get("message") and out["status"] != "solved":
        print(f"; {out['message']}")
    if "validation" in out:
        print(f"; validation: {out['validation']['message']}")


def _num(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.4g}" if not x.is_integer() else str(int(x))
    return str(x)


def validate_cmd(domain: Path, problem: Path, plan: Path, as_json: bool = False) -> int:
    """Check a plan: simulate it with the derived closure; report the first failing step."""
    from ..pddl_io import read_plan
    from ..planning.validate import validate_plan

    task = _read(domain, problem, as_json)
    try:
        steps = read_plan(plan, task)
    except InputError as e:
        raise _fail(_input_message(e), as_json) from None
    except OSError as e:
        raise _fail(f"error: {e}", as_json) from None
    report = validate_plan(task, [(op.name, tuple(o.name for o in objs)) for op, objs in steps])
    if as_json:
        print(json.dumps({"valid": report.valid, "message": str(report)}))
    else:
        print(str(report))
    return EXIT_OK if report.valid else EXIT_FAILED


PLAN = Command("plan", "Plan a PDDL task; print the plan and stats.", (
    Param("domain", "PDDL domain file", kind="path"),
    Param("problem", "PDDL problem file", kind="path"),
    Param("planner", "gbfs | astar | fd | up:<engine>", "--planner", default="gbfs", metavar="PLANNER"),
    Param("heuristic", "heuristic of gbfs and astar: hadd+hff | hff | hadd | hmax | goalcount | blind",
          "--heuristic", default="hadd+hff", metavar="HEURISTIC"),
    Param("timeout", "one time limit in seconds for the whole command (reading, grounding, search): a positive "
          "number, or inf for none; 0, negative or nan is an error", "--timeout", default="60", metavar="SECONDS"),
    Param("validate", "check the plan with our validator", "--validate", kind="flag"),
    Param("as_json", "print one JSON object", "--json", kind="flag"),
    Param("fd_search", "with --planner fd: Fast Downward search, passed to its driver as --search, e.g. "
          "'astar(lmcut())' (default 'lazy_greedy([ff()], preferred=[ff()])', which accepts axioms; lmcut and "
          "other heuristics reject domains with :derived)", "--fd-search", metavar="SEARCH"),
    Param("fd_alias", "with --planner fd: a Fast Downward configuration alias, passed as --alias, e.g. lama-first "
          "or seq-opt-lmcut (the driver lists them with --show-aliases; an unknown one is an error listing them)",
          "--fd-alias", metavar="ALIAS"),
))
VALIDATE = Command("validate", "Check a plan; report the first failing step.", (
    Param("domain", "PDDL domain file", kind="path"),
    Param("problem", "PDDL problem file", kind="path"),
    Param("plan", "plan file: one (action args...) per line", kind="path"),
    Param("as_json", "print one JSON object", "--json", kind="flag"),
))
COMMANDS = {c.name: c for c in (PLAN, VALIDATE)}


def run(command: str, argv: list[str]) -> int:
    """Parse ``argv`` for ``plan`` or ``validate`` with argparse and run it; returns the exit code."""
    try:
        values = parse_args(COMMANDS[command], argv)
    except SystemExit as e:  # --help (0) or a usage error (2)
        return int(e.code or 0)
    return execute(command, values)


def execute(command: str, values: dict[str, Any]) -> int:
    """Run ``plan`` or ``validate`` with parsed ``values`` (one per parameter of its table, from
    either parser); returns the exit code. An unexpected exception is an internal error (exit 1)."""
    try:
        if command == "plan":
            return plan_cmd(**values)
        return validate_cmd(**values)
    except _Exit as e:
        return e.code
    except Exception as e:  # a bug, not bad input: say so, with the traceback to report
        import traceback

        traceback.print_exc()
        message = f"internal error: {type(e).__name__}: {e}"
        if values.get("as_json"):
            print(json.dumps({"status": "internal-error", "error": message}))
        print(message, file=sys.stderr)
        return EXIT_FAILED


def register(app: Any) -> None:
    """Add ``plan`` and ``validate`` to the typer app, built from the same tables as their
    argparse parsers."""
    for table in COMMANDS.values():
        add_typer_command(app, table, execute)
