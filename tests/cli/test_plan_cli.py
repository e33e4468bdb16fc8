"""``unipred plan`` / ``unipred validate``: output, exit codes, located errors, light start-up."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from unipred_pddl.cli import app
from unipred_pddl.pddl_io.bench import find_benchmarks

REPO = Path(__file__).resolve().parents[2]
TC = REPO / "domains_pddl" / "table_clean"
DOMAIN, TRAIN = str(TC / "oracle.pddl"), str(TC / "problems" / "train-2toys.pddl")
AXIOMS = find_benchmarks() / "validation" / "inval-axioms"
runner = CliRunner()


@pytest.mark.parametrize("planner", ["gbfs", "astar", "fd"])
def test_plan_json_is_solved_and_validated(planner: str) -> None:
    res = runner.invoke(app, ["plan", DOMAIN, TRAIN, "--planner", planner, "--validate", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["status"] == "solved" and out["validation"]["valid"]
    # 2 toys (4), pull, pick towel, push, wipe, pull, store towel: optimal is 10
    assert out["length"] == len(out["plan"]) == 10
    assert out["plan"][-1] == "(place-towel-in-box robby towel1 box1)"


def test_plan_human_output_lists_steps_and_stats() -> None:
    res = runner.invoke(app, ["plan", DOMAIN, TRAIN, "--heuristic", "hadd"])
    assert res.exit_code == 0
    lines = res.output.strip().splitlines()
    assert lines[0].startswith("(") and "expanded=" in lines[-1] and "solved" in lines[-1]


def test_unsolvable_task_exits_1() -> None:
    res = runner.invoke(app, ["plan", str(AXIOMS / "disjunction.pddl"), str(AXIOMS / "disjunction1.pddl"), "--json"])
    assert res.exit_code == 1
    assert json.loads(res.output)["status"] == "unsolvable"


def test_bad_pddl_exits_2_with_file_line_column(tmp_path: Path) -> None:
    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (domain d)\n  (:predicates (p ?x))\n  (:action a :parameters (?x) :effekt (p ?x)))\n")
    res = runner.invoke(app, ["plan", str(bad), TRAIN])
    assert res.exit_code == 2
    assert f"{bad}:3:" in res.output and "error" in res.output
    assert "Traceback" not in res.output


def test_missing_file_exits_2(tmp_path: Path) -> None:
    res = runner.invoke(app, ["plan", str(tmp_path / "nope.pddl"), TRAIN])
    assert res.exit_code == 2


def test_validate_reports_first_failing_step(tmp_path: Path) -> None:
    plan = tmp_path / "plan.txt"
    plan.write_text("(pick-toy-from-table robby toy1 table1)\n(wipe-table robby towel1 table1)\n")
    res = runner.invoke(app, ["validate", DOMAIN, TRAIN, str(plan)])
    assert res.exit_code == 1
    assert "step 2" in res.output and "wipe-table" in res.output
    good = runner.invoke(app, ["plan", DOMAIN, TRAIN])
    plan.write_text("\n".join(ln for ln in good.output.splitlines() if ln.startswith("(")))
    res = runner.invoke(app, ["validate", DOMAIN, TRAIN, str(plan)])
    assert res.exit_code == 0 and "valid plan: 10 steps" in res.output


def test_console_script_fast_path_matches_the_typer_app() -> None:
    exe = Path(sys.executable).with_name("unipred")
    proc = subprocess.run([str(exe), "plan", DOMAIN, TRAIN, "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    via_app = runner.invoke(app, ["plan", DOMAIN, TRAIN, "--json"])
    assert json.loads(proc.stdout)["plan"] == json.loads(via_app.output)["plan"]
    usage = subprocess.run([str(exe), "plan", DOMAIN], capture_output=True, text=True)
    assert usage.returncode == 2 and "usage: unipred plan" in usage.stderr
    listing = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
    assert listing.returncode == 0 and "plan" in listing.stdout and "validate" in listing.stdout


def test_plan_process_does_not_import_torch() -> None:
    code = (
        "import sys\nfrom unipred_pddl.cli import main\n"
        f"assert main(['plan', {DOMAIN!r}, {TRAIN!r}]) == 0\n"
        "heavy = [m for m in ('torch', 'pymunk', 'matplotlib', 'unified_planning', 'typer', 'click', 'rich',\n"
        "                     'numpy')\n"
        "         if m in sys.modules]\n"
        "print('HEAVY', heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "HEAVY []" in out


@pytest.mark.parametrize(("flags", "message"), [
    (["--heuristic", "hbogus"], "unknown heuristic 'hbogus'"),
    (["--planner", "bogus"], "unknown planner 'bogus'"),
])
def test_unknown_heuristic_or_planner_exits_2_naming_it(flags: list[str], message: str) -> None:
    res = runner.invoke(app, ["plan", DOMAIN, TRAIN, *flags, "--json"])
    assert res.exit_code == 2
    out = json.loads(res.output)
    assert out["status"] == "bad-input" and message in out["error"]


def test_grounding_error_is_bad_input(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from unipred_pddl.cli.plan import run
    from unipred_pddl.planning import search
    from unipred_pddl.planning.grounding import GroundingError

    def fail(*args: object, **kwargs: object) -> None:
        raise GroundingError("action cost (c ?x) has no value for (c a)")

    monkeypatch.setattr(search, "plan", fail)
    assert run("plan", [DOMAIN, TRAIN]) == 2
    assert "error: action cost (c ?x) has no value" in capsys.readouterr().err


@pytest.mark.parametrize("exc", [ValueError("boom"), KeyError("boom")])
def test_an_unexpected_exception_is_an_internal_error_not_bad_input(
        exc: Exception, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from unipred_pddl.cli.plan import run
    from unipred_pddl.planning import search

    def fail(*args: object, **kwargs: object) -> None:
        raise exc

    monkeypatch.setattr(search, "plan", fail)
    assert run("plan", [DOMAIN, TRAIN, "--json"]) == 1
    captured = capsys.readouterr()
    assert json.loads(captured.out)["status"] == "internal-error"
    assert f"internal error: {type(exc).__name__}" in captured.err.splitlines()[-1]


def test_a_missing_planner_exits_1_with_its_message(monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from unipred_pddl.cli.plan import run
    from unipred_pddl.planning import fd

    def missing(*args: object, **kwargs: object) -> None:
        raise fd.FastDownwardNotFound("Fast Downward not found: install the 'up-fast-downward' package")

    monkeypatch.setattr(fd, "solve_files", missing)
    assert run("plan", [DOMAIN, TRAIN, "--planner", "fd"]) == 1
    err = capsys.readouterr().err
    assert "error: Fast Downward not found" in err and "internal error" not in err


def _installed(package: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(package) is not None


@pytest.mark.skipif(not _installed("up_pyperplan"), reason="the unified-planning engine pyperplan is not installed")
def test_up_pyperplan_solves_table_clean_after_compiling() -> None:
    res = runner.invoke(app, ["plan", DOMAIN, TRAIN, "--planner", "up:pyperplan", "--validate", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["status"] == "solved" and out["validation"]["valid"]
    assert "QUANTIFIERS_REMOVING" in out["message"] and "NEGATIVE_CONDITIONS_REMOVING" in out["message"]


@pytest.mark.skipif(not _installed("up_pyperplan"), reason="the unified-planning engine pyperplan is not installed")
def test_an_engine_lacking_a_feature_exits_1_naming_it(capsys: pytest.CaptureFixture[str]) -> None:
    from unipred_pddl.cli.plan import run

    base = find_benchmarks() / "strips" / "sokoban-opt08-strips"
    assert run("plan", [str(base / "domain.pddl"), str(base / "p01.pddl"), "--planner", "up:pyperplan"]) == 1
    captured = capsys.readouterr()
    assert "unsupported" in captured.out and "lacks ACTIONS_COST" in captured.out
    assert "Traceback" not in captured.out + captured.err


@pytest.mark.parametrize("flags", [["--fd-alias", "lama-first"], ["--fd-search", "astar(blind())"]])
def test_fd_search_and_alias_reach_the_driver(flags: list[str]) -> None:
    res = runner.invoke(app, ["plan", DOMAIN, TRAIN, "--planner", "fd", *flags, "--validate", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["status"] == "solved" and out["validation"]["valid"]
    if flags[0] == "--fd-search":  # blind A* is optimal: 10 steps (see test_plan_json_is_solved_and_validated)
        assert out["length"] == 10


def test_fd_alias_is_passed_and_search_is_not(monkeypatch: pytest.MonkeyPatch) -> None:
    from unipred_pddl.cli.plan import run
    from unipred_pddl.planning import fd

    seen: list[list[str]] = []

    def record(cmd: list[str], cwd: Path, deadline: object) -> tuple[int, str]:
        seen.append(cmd)
        return 12, "search incomplete"

    monkeypatch.setattr(fd, "_run_bounded", record)
    assert run("plan", [DOMAIN, TRAIN, "--planner", "fd", "--fd-alias", "seq-opt-lmcut"]) == 1
    cmd = seen[0]
    assert cmd[cmd.index("--alias") + 1] == "seq-opt-lmcut" and "--search" not in cmd
    run("plan", [DOMAIN, TRAIN, "--planner", "fd", "--fd-search", "astar(lmcut())"])
    assert seen[1][-2:] == ["--search", "astar(lmcut())"] and "--alias" not in seen[1]


@pytest.mark.parametrize("flags,message", [
    (["--planner", "fd", "--fd-alias", "no-such-alias"], "unknown Fast Downward alias 'no-such-alias'; aliases: lama"),
    (["--planner", "gbfs", "--fd-alias", "lama-first"], "--fd-search and --fd-alias are for --planner fd"),
    (["--planner", "fd", "--fd-alias", "lama-first", "--fd-search", "astar(blind())"], "not both"),
])
def test_bad_fd_flags_exit_2_naming_them(flags: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    from unipred_pddl.cli.plan import run

    assert run("plan", [DOMAIN, TRAIN, *flags]) == 2
    err = capsys.readouterr().err
    assert message in err


def test_plan_help_documents_the_fd_flags(capsys: pytest.CaptureFixture[str]) -> None:
    from unipred_pddl.cli.plan import run

    assert run("plan", ["--help"]) == 0
    text = _words(capsys.readouterr().out)
    assert "--fd-search SEARCH" in text and "--fd-alias ALIAS" in text and "--show-aliases" in text


# --------------------------------------------------------------------------- one table, two parsers


def _words(text: str) -> str:
    """Help text with rich's panel borders removed and whitespace collapsed, so a help text that
    wraps over several rows reads as one phrase."""
    return " ".join(text.translate({ord(c): " " for c in "│╭╮╰╯─"}).split())


# name, flags, kind (argument, flag, value, help), value type, default, metavar, help text, required
Row = tuple[str, tuple[str, ...], str, str, object, str | tuple[str, ...] | None, str | None, bool]


def _argparse_rows(command: str) -> list[Row]:
    """Every parameter of the argparse parser."""
    import argparse

    from unipred_pddl.cli.plan import COMMANDS
    from unipred_pddl.cli.spec import argparse_parser

    rows: list[Row] = []
    for a in argparse_parser(COMMANDS[command])._actions:
        type_name = getattr(a.type, "__name__", repr(a.type))
        if not a.option_strings:
            rows.append((a.dest, (), "argument", type_name, None, a.metavar, a.help, True))
        elif isinstance(a, argparse._StoreTrueAction):
            rows.append((a.dest, tuple(a.option_strings), "flag", "bool", False, None, a.help, False))
        elif a.dest == "help":
            rows.append((a.dest, tuple(a.option_strings), "help", "bool", False, None, a.help, False))
        else:
            rows.append((a.dest, tuple(a.option_strings), "value", type_name, a.default, a.metavar, a.help,
                         a.required))
    return rows


def _typer_rows(command: str) -> list[Row]:
    """The same rows read from the click command that the typer app runs and documents."""
    import click
    import typer
    from rich.text import Text

    group = typer.main.get_command(app)
    cmd = group.commands[command]  # type: ignore[attr-defined]
    ctx = cmd.make_context(command, [], parent=group.make_context("unipred", [command]), resilient_parsing=True)
    rows: list[Row] = []
    for p in cmd.get_params(ctx):
        help_text = Text.from_markup(p.help).plain if p.help else p.help  # as rich renders it
        kind_of_type = "Path" if isinstance(p.type, click.Path) else "str"
        if isinstance(p, click.Argument):
            rows.append((p.name, (), "argument", kind_of_type, None, p.human_readable_name, help_text, p.required))
        elif "--help" in p.opts:
            rows.append(("help", tuple(p.opts), "help", "bool", False, None, help_text, False))
        elif p.is_flag:
            rows.append((p.name, tuple(p.opts), "flag", "bool", p.default, None, help_text, p.required))
        else:
            rows.append((p.name, tuple(p.opts), "value", kind_of_type, p.default, p.metavar, help_text, p.required))
    return rows


@pytest.mark.parametrize("command", ["plan", "validate"])
def test_argparse_and_typer_expose_the_same_parameters(command: str) -> None:
    ours, theirs = _argparse_rows(command), _typer_rows(command)
    assert sorted(ours, key=str) == sorted(theirs, key=str)
    assert [r[0] for r in ours if r[2] == "argument"] == [r[0] for r in theirs if r[2] == "argument"]


def test_both_parsers_hand_the_same_values_to_the_command(monkeypatch: pytest.MonkeyPatch) -> None:
    from unipred_pddl.cli import plan as plan_module

    seen: list[dict[str, object]] = []

    def record(**values: object) -> int:
        seen.append(values)
        return 0

    monkeypatch.setattr(plan_module, "plan_cmd", record)
    for argv in ([DOMAIN, TRAIN], [DOMAIN, TRAIN, "--timeout", "-5", "--json"], ["--timeout=inf", DOMAIN, TRAIN],
                 [DOMAIN, "--planner", "fd", TRAIN, "--fd-search", "astar(blind())", "--validate"],
                 ["--fd-alias", "--json", "--heuristic", "hff", "--", DOMAIN, TRAIN]):
        seen.clear()
        assert plan_module.run("plan", list(argv)) == 0
        res = runner.invoke(app, ["plan", *argv])
        assert res.exit_code == 0, res.output
        assert len(seen) == 2 and seen[0] == seen[1], argv


@pytest.mark.parametrize("argv", [[DOMAIN], [DOMAIN, TRAIN, "--bogus"], [DOMAIN, TRAIN, "--timeout"],
                                  [DOMAIN, TRAIN, "--json=yes"], [DOMAIN, TRAIN, "--plan", "fd"],
                                  [DOMAIN, TRAIN, "extra"]])
def test_both_parsers_reject_the_same_usage_with_exit_2(argv: list[str]) -> None:
    from unipred_pddl.cli.plan import run

    assert run("plan", argv) == 2
    assert runner.invoke(app, ["plan", *argv]).exit_code == 2


@pytest.mark.parametrize(("command", "help_flag"), [("plan", "--help"), ("validate", "-h")])
def test_help_lists_every_option_with_its_help_text(command: str, help_flag: str) -> None:
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("FORCE_COLOR", "TERMINAL_WIDTH")}
    proc = subprocess.run([sys.executable, "-m", "unipred_pddl.cli", command, help_flag], capture_output=True,
                          text=True, env={**env, "COLUMNS": "100", "NO_COLOR": "1"}, timeout=60)
    assert proc.returncode == 0, proc.stderr
    text = _words(proc.stdout)
    positional = " ".join(str(r[5]) for r in _argparse_rows(command) if r[2] == "argument")
    assert f"Usage: unipred {command} [OPTIONS] {positional}" in text  # the typer style of every command
    for name, flags, kind, _, default, metavar, help_text, _ in _argparse_rows(command):
        if kind == "argument":
            assert f"{name} PATH {help_text} [required]" in text
        else:
            shown = f"{' '.join(flags)} {metavar} {help_text}" if kind == "value" else f"{' '.join(flags)} {help_text}"
            assert shown in text
            if kind == "value" and default is not None:
                assert f"{shown} [default: {default}]" in text


@pytest.mark.parametrize("command", ["plan", "validate"])
def test_the_run_path_imports_neither_typer_click_rich_nor_torch(command: str, tmp_path: Path) -> None:
    plan = tmp_path / "plan.txt"
    plan.write_text("(pick-toy-from-table robby toy1 table1)\n")
    argv = [DOMAIN, TRAIN] + ([str(plan)] if command == "validate" else [])
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "unipred_pddl.cli", command, *argv],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == (0 if command == "plan" else 1), proc.stdout + proc.stderr
    imported = {ln.split("|")[-1].strip().split(".")[0] for ln in proc.stderr.splitlines()
                if ln.startswith("import time:")}
    assert "unipred_pddl" in imported
    assert not imported & {"typer", "click", "rich", "torch"}
