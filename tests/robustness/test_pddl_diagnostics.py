"""Every bad PDDL input is named and located: ``unipred plan`` and ``unipred validate`` exit 2 with
``file:line:col: error: ...`` saying what was found and what was expected; leniencies that Fast
Downward shares stay warnings; nothing takes super-linear time; a bug of the reader is an internal
error (exit 1), never the user's bad input; ``--json`` output is strict JSON."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from unipred_pddl import cli
from unipred_pddl.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK

REPO = Path(__file__).resolve().parents[2]

DOMAIN = """\
(define (domain rooms)
  (:requirements :strips :typing :negative-preconditions :existential-preconditions :derived-predicates)
  (:types robot loc)
  (:predicates (at ?r - robot ?l - loc) (clear ?l - loc) (visited ?l - loc))
  (:derived (clear ?l - loc) (not (exists (?r - robot) (at ?r ?l))))
  (:action move
    :parameters (?r - robot ?from ?to - loc)
    :precondition (and (at ?r ?from) (clear ?to))
    :effect (and (not (at ?r ?from)) (at ?r ?to) (visited ?to))))
"""

PROBLEM = """\
(define (problem two-rooms)
  (:domain rooms)
  (:objects r1 - robot l1 l2 - loc)
  (:init (at r1 l1))
  (:goal (visited l2)))
"""

PLAN = "(move r1 l1 l2)\n"


def _files(tmp_path: Path, domain: str = DOMAIN, problem: str = PROBLEM) -> tuple[str, str, str]:
    d, p, plan = tmp_path / "domain.pddl", tmp_path / "problem.pddl", tmp_path / "plan.txt"
    d.write_text(domain)
    p.write_text(problem)
    plan.write_text(PLAN)
    return str(d), str(p), str(plan)


def _plan(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    code = cli.main(["plan", *args])
    out = capsys.readouterr()
    return code, out.out + out.err


def _validate(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    code = cli.main(["validate", *args])
    out = capsys.readouterr()
    return code, out.out + out.err


def _expect_bad_input(capsys: pytest.CaptureFixture[str], files: tuple[str, str, str], where: str,
                      *words: str) -> str:
    """Both commands exit 2 and print the message at ``where`` (``domain.pddl:6:5``) with ``words``."""
    d, p, plan = files
    for code, text in (_plan(capsys, d, p), _validate(capsys, d, p, plan)):
        assert code == EXIT_BAD_INPUT, text
        line = next(ln for ln in text.splitlines() if ": error: " in ln)
        assert line.split(": error: ")[0].endswith(where), line
        for w in words:
            assert w in line, line
    return line


def test_the_valid_task_solves_and_validates(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d, p, plan = _files(tmp_path)
    code, text = _plan(capsys, d, p)
    assert code == EXIT_OK and "(move r1 l1 l2)" in text and "warning" not in text
    assert _validate(capsys, d, p, plan)[0] == EXIT_OK


def test_undeclared_parameter_type_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = _files(tmp_path, DOMAIN.replace("(?r - robot ?from", "(?r - robott ?from"))
    _expect_bad_input(capsys, files, "domain.pddl:7:23", "unknown type 'robott'", "not declared in ':types'",
                      "did you mean 'robot'?")


def test_undeclared_object_type_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = _files(tmp_path, problem=PROBLEM.replace("r1 - robot", "r1 - robto"))
    _expect_bad_input(capsys, files, "problem.pddl:3:18", "unknown type 'robto'", "did you mean 'robot'?")


def test_undeclared_quantifier_type_stays_a_warning(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Fast Downward and VAL accept it (the quantifier ranges over no object); IPC's spider does it."""
    d, p, _ = _files(tmp_path, DOMAIN.replace("(exists (?r - robot)", "(exists (?r - droid)"))
    code, text = _plan(capsys, d, p)
    assert code == EXIT_OK, text
    assert "domain.pddl:5:49: warning: type 'droid' is not declared in ':types'" in text


def test_misspelt_derived_head_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = _files(tmp_path, DOMAIN.replace("(:derived (clear ?l", "(:derived (claer ?l"))
    _expect_bad_input(capsys, files, "domain.pddl:5:14", "derived predicate 'claer' is not declared in "
                      "':predicates'", "did you mean 'clear'?")


def test_wrongly_typed_init_atom_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = _files(tmp_path, problem=PROBLEM.replace("(:init (at r1 l1))", "(:init (at l1 r1))"))
    _expect_bad_input(capsys, files, "problem.pddl:4:14", "wrong type: 'l1' is 'loc'",
                      "argument 1 of 'at' must be 'robot'")


def test_wrongly_typed_goal_atom_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = _files(tmp_path, problem=PROBLEM.replace("(:goal (visited l2))", "(:goal (visited r1))"))
    _expect_bad_input(capsys, files, "problem.pddl:5:19", "wrong type: 'r1' is 'robot'",
                      "argument 1 of 'visited' must be 'loc'")


def test_object_declared_as_a_subtype_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = _files(tmp_path, DOMAIN.replace("(:types robot loc)", "(:types robot loc object - robot)"))
    _expect_bad_input(capsys, files, "domain.pddl:3:21", "'object' is the root type",
                      "cannot be declared as a subtype of 'robot'")


def test_duplicate_type_is_a_located_warning(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Fast Downward and VAL accept a type listed twice; it is reported, and the task still solves."""
    d, p, _ = _files(tmp_path, DOMAIN.replace("(:types robot loc)", "(:types robot loc robot)"))
    code, text = _plan(capsys, d, p)
    assert code == EXIT_OK, text
    assert "domain.pddl:3:21: warning: type 'robot' is declared twice (first at 3:11)" in text


def test_duplicate_predicates_section_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = _files(tmp_path, DOMAIN.replace("(:derived", "(:predicates (seen ?l - loc))\n  (:derived", 1))
    _expect_bad_input(capsys, files, "domain.pddl:5:4", "':predicates' given twice (first at 4:3)")


def test_duplicate_parameter_names_the_repeated_one(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = _files(tmp_path, DOMAIN.replace("(?r - robot ?from ?to - loc)", "(?r - robot ?from ?to ?from - loc)"))
    _expect_bad_input(capsys, files, "domain.pddl:7:39", "parameter ?from is declared twice in this list "
                      "(first at 7:29)")


def test_unstratifiable_axioms_name_the_cycle_and_an_axiom(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    domain = DOMAIN.replace("(:derived (clear ?l - loc) (not (exists (?r - robot) (at ?r ?l))))",
                            "(:derived (clear ?l - loc) (or (visited ?l) (not (exists (?r - robot) (at ?r ?l)))))\n"
                            "  (:derived (visited ?l - loc) (not (clear ?l)))").replace(" (visited ?to))))", ")))")
    files = _files(tmp_path, domain, PROBLEM.replace("(:goal (visited l2))", "(:goal (at r1 l2))"))
    _expect_bad_input(capsys, files, "domain.pddl:6:3", "the axioms are not stratifiable: visited -> clear "
                      "-> visited", "this axiom of 'visited' uses 'clear' negatively")


def test_a_megabyte_of_open_parentheses_is_diagnosed_at_once(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    d, p, _ = _files(tmp_path, "(" * 1_000_000)
    start = time.process_time()
    code, text = _plan(capsys, d, p)
    assert time.process_time() - start < 2.0  # quadratic before: about 20 minutes
    assert code == EXIT_BAD_INPUT and "domain.pddl:1:1000000: error: unbalanced parentheses: this '(' is never " \
                                      "closed" in text


def test_a_50_megabyte_token_is_diagnosed_in_seconds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    domain = "(define (domain d) (:predicates (p)) (:action a :effect (" + "x" * 50_000_000 + ")))"
    d, p, _ = _files(tmp_path, domain)
    start = time.process_time()
    code, text = _plan(capsys, d, p)
    assert time.process_time() - start < 6.0  # about 25 s before (a similarity search over the token)
    assert code == EXIT_BAD_INPUT and "domain.pddl:1:58: error: unknown predicate 'xxx" in text


def test_a_reader_bug_is_an_internal_error_not_bad_input(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    from unipred_pddl.pddl_io import PDDLError, parse_domain
    from unipred_pddl.pddl_io.translate_domain import DomainReader

    def broken(self: DomainReader, sections: list[Any]) -> None:
        raise KeyError("a bug")

    monkeypatch.setattr(DomainReader, "_types", broken)
    with pytest.raises(KeyError) as err:
        parse_domain(DOMAIN)
    assert not isinstance(err.value, PDDLError)
    d, p, plan = _files(tmp_path)
    for code, text in (_plan(capsys, d, p), _validate(capsys, d, p, plan)):
        assert code == EXIT_FAILED
        assert "internal error: KeyError: 'a bug'" in text and ": error: " not in text


def test_json_output_is_strict_json(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    from unipred_pddl.cli import plan as plan_module

    def planner(*args: Any) -> dict[str, Any]:
        return {"status": "unsolvable", "planner": "gbfs", "plan": [], "cost": float("nan"),
                "stats": {"h_init": float("inf"), "nested": [float("-inf"), 1.5]}, "message": "none"}

    monkeypatch.setattr(plan_module, "_run_planner", planner)
    d, p, _ = _files(tmp_path)
    code, text = _plan(capsys, d, p, "--json")
    assert code == EXIT_FAILED

    def reject(token: str) -> None:
        raise AssertionError(f"not JSON: {token}")

    got = json.loads(text, parse_constant=reject)
    assert got["cost"] is None and got["stats"] == {"h_init": None, "nested": [None, 1.5]}


def test_json_output_of_a_real_plan_is_strict_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d, p, _ = _files(tmp_path)
    code, text = _plan(capsys, d, p, "--json", "--validate")

    def reject(token: str) -> None:
        raise AssertionError(f"not JSON: {token}")

    got = json.loads(text, parse_constant=reject)
    assert code == EXIT_OK and got["plan"] == ["(move r1 l1 l2)"] and got["validation"]["valid"]


@pytest.mark.parametrize(("domain", "where", "words"), [
    (DOMAIN.replace("(?r - robot ?from", "(?r - robott ?from"), "domain.pddl:7:23", "unknown type 'robott'"),
    ("(" * 1_000_000, "domain.pddl:1:1000000", "unbalanced parentheses"),
], ids=["undeclared-type", "megabyte-of-parens"])
def test_the_console_command_exits_2_with_the_location(tmp_path: Path, domain: str, where: str, words: str) -> None:
    d, p, _ = _files(tmp_path, domain)
    run = subprocess.run([sys.executable, "-m", "unipred_pddl.cli", "plan", d, p], capture_output=True, text=True,
                         timeout=60, cwd=REPO)
    assert run.returncode == EXIT_BAD_INPUT, run.stderr
    assert f"{where}: error: {words}" in run.stderr


HUGE = "x" * 50_000_000
TYPED = "(define (domain d) (:requirements :typing) (:types t) (:predicates (p ?a - t)))"


@pytest.mark.slow
@pytest.mark.parametrize(("domain", "problem"), [
    (f"(define (domain d) (:types t) (:predicates (p)) (:action a :parameters (?y - {HUGE}) :effect (p)))", None),
    (f"(define (domain d) (:requirements :{HUGE}) (:predicates (p)))", None),
    (f"(define (domain {HUGE}) (:predicates (p)))", None),
    (f"(define (domain d) (:predicates ({HUGE})))", None),
    (TYPED, f"(define (problem q) (:domain d) (:objects o - t) (:init (p {HUGE})) (:goal (p o)))"),
    (TYPED, f"(define (problem q) (:domain d) (:objects o - {HUGE}) (:init) (:goal (p o)))"),
    (TYPED, f"(define (problem q) (:domain d) (:objects o - t) (:init (p o)) (:goal (p o)) ({HUGE}))"),
], ids=["parameter-type", "requirement", "domain-name", "predicate-name", "init-object", "object-type", "section"])
def test_a_50_megabyte_token_anywhere_is_read_in_seconds(domain: str, problem: str | None) -> None:
    """Every check on a name is a regex or a bounded comparison: a per-character Python loop, or a
    similarity search over the token, took 5 to 25 s here."""
    import warnings

    from unipred_pddl.pddl_io import PDDLError, parse_domain, parse_problem

    start = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            dom = parse_domain(domain)
            if problem is not None:
                parse_problem(problem, dom)
        except PDDLError as e:
            assert "xxxx..." in e.message or "end of" in e.message or "expected" in e.message
    assert time.process_time() - start < 4.0
