"""``unipred plan --timeout`` is one deadline for the whole command, bad values are bad input, and
grounding of large disjunctions is polynomial (no DNF)."""

from __future__ import annotations

import importlib.util
import json
import time
from pathlib import Path

import pytest

from unipred_pddl.cli.plan import run
from unipred_pddl.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK
from unipred_pddl.eval.bench_deadlines import and_of_ors, blocksworld, four_ary, or_of_conjunctions, write_pair
from unipred_pddl.logic import Task
from unipred_pddl.pddl_io import parse_domain, parse_problem
from unipred_pddl.planning import Deadline, ground, plan, validate_plan

HAS_UP = importlib.util.find_spec("unified_planning") is not None
HAS_FD = importlib.util.find_spec("up_fast_downward") is not None


def overrun_bound(limit: float) -> float:
    """The promise: at most 10% plus half a second past the limit."""
    return limit * 1.1 + 0.5


def task_of(pair: tuple[str, str]) -> Task:
    domain = parse_domain(pair[0])
    return Task(domain, parse_problem(pair[1], domain))


@pytest.fixture(scope="module")
def small_pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return write_pair(tmp_path_factory.mktemp("small"), "or-of-and", or_of_conjunctions(3, 2))


@pytest.fixture(scope="module")
def slow_pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """2.6M ground instances of one 4-ary action: grounding takes far longer than the limits here."""
    return write_pair(tmp_path_factory.mktemp("slow"), "four-ary", four_ary(40))


# --------------------------------------------------------------------------- bad values


@pytest.mark.parametrize("value", ["-5", "0", "nan", "NaN", "abc", "-inf", ""])
def test_a_timeout_that_is_not_a_positive_number_is_bad_input(
        value: str, small_pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    code = run("plan", [str(small_pair[0]), str(small_pair[1]), f"--timeout={value}", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == EXIT_BAD_INPUT
    assert out["status"] == "bad-input" and "--timeout" in out["error"] and repr(value) in out["error"]


def test_inf_means_no_limit(small_pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert run("plan", [str(small_pair[0]), str(small_pair[1]), "--timeout", "inf", "--json"]) == EXIT_OK
    assert json.loads(capsys.readouterr().out)["status"] == "solved"


def test_help_says_which_timeouts_are_allowed(capsys: pytest.CaptureFixture[str]) -> None:
    assert run("plan", ["--help"]) == 0
    text = " ".join(capsys.readouterr().out.replace("│", " ").split())  # rich help: a panel of rows
    assert "inf for none" in text and "0, negative or nan is an error" in text


def test_the_library_call_rejects_a_nan_limit() -> None:
    with pytest.raises(ValueError, match="non-negative"):
        Deadline(float("nan"))


@pytest.mark.skipif(not HAS_UP, reason="unified-planning not installed")
@pytest.mark.parametrize(("planner", "message"), [("up:", "needs an engine name"),
                                                  ("up:nonexistent", "unknown unified-planning engine 'nonexistent'")])
def test_a_missing_up_engine_is_bad_input_listing_the_installed_ones(
        planner: str, message: str, small_pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    code = run("plan", [str(small_pair[0]), str(small_pair[1]), "--planner", planner])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT
    assert message in err and "installed one-shot planners: up:" in err and "Traceback" not in err


# --------------------------------------------------------------------------- deadlines hold


def test_plan_times_out_during_grounding_within_the_bound(
        slow_pair: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    t0 = time.monotonic()
    code = run("plan", [str(slow_pair[0]), str(slow_pair[1]), "--timeout", "1", "--json"])
    wall = time.monotonic() - t0
    out = json.loads(capsys.readouterr().out)
    assert code == EXIT_FAILED
    assert out["status"] == "timeout" and "time limit 1 s reached during grounding" in out["message"]
    assert wall <= overrun_bound(1.0), wall


def test_the_library_call_times_out_within_the_bound() -> None:
    task = task_of(four_ary(40))
    t0 = time.monotonic()
    res = plan(task, "astar", "hadd", time_limit=1.0)
    wall = time.monotonic() - t0
    assert res.status == "timeout" and "during grounding" in res.reason and res.plan is None
    assert wall <= overrun_bound(1.0), wall


def test_astar_stops_within_the_bound_on_a_large_blocksworld() -> None:
    """One A* expansion here generates hundreds of successors, each evaluated with hAdd: the
    search reads the clock before every evaluation, not every 64 expansions."""
    task = task_of(blocksworld(40, seed=1))
    t0 = time.monotonic()
    res = plan(task, "astar", "hadd", time_limit=1.5)
    wall = time.monotonic() - t0
    assert res.status in ("timeout", "solved"), res.reason
    if res.status == "timeout":
        assert "during search" in res.reason or "during heuristic set-up" in res.reason
    assert wall <= overrun_bound(1.5), wall


@pytest.mark.skipif(not HAS_FD, reason="Fast Downward (up-fast-downward) not installed")
def test_fast_downward_is_stopped_at_the_deadline(slow_pair: tuple[Path, Path]) -> None:
    from unipred_pddl.planning.fd import solve_files

    t0 = time.monotonic()
    res = solve_files(*slow_pair, deadline=Deadline(1.5))
    wall = time.monotonic() - t0
    assert res.status == "timeout" and "time limit 1.5 s" in res.message
    assert wall <= overrun_bound(1.5), wall


@pytest.mark.skipif(not (HAS_UP and HAS_FD), reason="unified-planning with Fast Downward not installed")
def test_a_up_engine_is_killed_at_the_deadline() -> None:
    from unipred_pddl.planning.up_bridge import oneshot_planners, solve_with_up_bounded

    oneshot_planners()  # import unified-planning before the clock starts (the CLI counts it)
    task = task_of(four_ary(40))
    t0 = time.monotonic()
    res = solve_with_up_bounded(task, "fast-downward", Deadline(1.5))
    wall = time.monotonic() - t0
    assert res.status == "timeout" and res.planner == "up:fast-downward"
    assert wall <= overrun_bound(1.5), wall


# --------------------------------------------------------------------------- disjunctions without DNF


@pytest.mark.parametrize(("make", "k", "m", "seconds"), [
    (and_of_ors, 24, 6, 3.0),  # a DNF of 2^24 disjuncts of 144 atoms
    (or_of_conjunctions, 30, 60, 3.0),  # 30 disjuncts of 60 atoms (cubic join planning before)
])
def test_large_disjunctions_ground_in_bounded_time_and_plans_validate(
        make: object, k: int, m: int, seconds: float) -> None:
    assert callable(make)
    task = task_of(make(k, m))
    t0 = time.monotonic()
    gt = ground(task)
    assert time.monotonic() - t0 < seconds
    res = plan(task, time_limit=10.0)
    assert res.solved, res.reason
    assert res.plan is not None and res.plan[-1].operator == "fire"
    report = validate_plan(task, res.plan)
    assert report.valid, str(report)
    assert len(gt.operators) == 1 + (2 if make is and_of_ors else 1) * k * m
