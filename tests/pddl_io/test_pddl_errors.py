"""Bad input gets a located PDDLError (file, line, column, what was expected) — nothing else."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from unipred_pddl.logic import Task
from unipred_pddl.pddl_io import (
    PDDLError,
    PDDLWarning,
    parse_domain,
    parse_plan,
    parse_problem,
    read_domain,
    read_task,
)

DOMAIN = """\
(define (domain toys)
  (:requirements :strips :typing :negative-preconditions)
  (:types toy table - object)
  (:constants home - table)
  (:predicates (on ?t - toy ?x - table) (clear ?x - table) (held ?t - toy))
  (:action pick
    :parameters (?t - toy ?x - table)
    :precondition (and (on ?t ?x) (not (held ?t)))
    :effect (and (held ?t) (not (on ?t ?x)))))
"""

PROBLEM = """\
(define (problem two)
  (:domain toys)
  (:objects ball - toy desk - table)
  (:init (on ball desk) (clear home))
  (:goal (and (held ball))))
"""


def _error(fn, *args) -> PDDLError:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(PDDLError) as info:
            fn(*args)
    return info.value


def test_the_base_files_are_fine() -> None:
    d = parse_domain(DOMAIN, "domain.pddl")
    p = parse_problem(PROBLEM, d, "problem.pddl")
    assert d.operator("pick").parameters[0].types == ("toy",)
    assert {str(a) for a in p.init} == {"(on ball desk)", "(clear home)"}


DOMAIN_CASES = [
    # (what, original text, replacement, line, column, message part)
    ("mistyped action key", ":parameters (?t", ":parametrs (?t", 7, 5,
     "expected ':parameters', ':precondition' or ':effect', got ':parametrs'"),
    ("mistyped key after parameters", ":precondition (and", ":precondtion (and", 8, 5,
     "expected ':precondition' or ':effect', got ':precondtion'"),
    ("mistyped section", "(:predicates", "(:predicate", 5, 4,
     "expected ':requirements', ':types', ':constants', ':predicates', ':functions', ':derived' or "
     "':action', got ':predicate'"),
    ("unknown predicate", "(and (on ?t ?x)", "(and (onn ?t ?x)", 8, 25,
     "unknown predicate 'onn': not declared in ':predicates' (did you mean 'on'?)"),
    ("wrong arity", "(not (held ?t)))\n", "(not (held ?t ?x)))\n", 8, 41,
     "predicate 'held' takes 1 argument, got 2"),
    ("undeclared variable", "(and (held ?t)", "(and (held ?z)", 9, 24, "undeclared variable '?z'"),
    ("unknown constant", "(and (held ?t)", "(and (on ?t nowhere)", 9, 25, "unknown object 'nowhere'"),
    ("missing type after dash", "(?t - toy ?x - table)", "(?t - toy ?x -)", 7, 31,
     "expected a type name or '(either ...)' after '-', got end of list ')'"),
    ("numeric comparison", "(and (on ?t ?x)", "(and (> (fuel) 0)", 8, 25, "numeric fluents are not supported"),
    ("numeric effect", "(and (held ?t)", "(and (decrease (fuel) 1)", 9, 19, "numeric fluents are not supported"),
    ("derived predicate in an effect", "(and (held ?t)", "(and (held ?t)", 9, 1, None),
    ("duplicate key", ":effect (and", ":precondition (and", 9, 5, "':precondition' given twice"),
    ("problem header in a domain", "(domain toys)", "(problem toys)", 1, 10,
     "expected '(domain NAME)', got '(problem ...)': is this a problem file?"),
    ("not a define", "(define (domain toys)", "(defin (domain toys)", 1, 2,
     "expected '(define (domain NAME) ...)', got 'defin'"),
    ("missing close paren", "(held ?t - toy))", "(held ?t - toy)", 5, 3,
     "this '(' is never closed (a ')' is probably missing before line 6)"),
    ("extra close paren", "(clear ?x - table)", "(clear ?x - table))", 5, 76,
     "the first top-level list ends at this ')' but more follows"),
    ("control bytes", "(held ?t)", "(he\x00ld ?t)", 8, 41, "got 'he\\x00ld'"),
]


@pytest.mark.parametrize(("what", "old", "new", "line", "col", "msg"), DOMAIN_CASES, ids=[c[0] for c in DOMAIN_CASES])
def test_bad_domain_is_located(what: str, old: str, new: str, line: int, col: int, msg: str | None) -> None:
    assert old in DOMAIN
    if msg is None:  # derived predicates may not be changed by effects
        text = DOMAIN.replace(
            "(:action pick", "(:derived (clear ?x - table) (not (exists (?t - toy) (on ?t ?x))))\n  (:action pick"
        ).replace("(and (held ?t)", "(and (clear ?x)")
        line, col, msg = 10, 19, "derived predicate 'clear' cannot be changed by an action effect"
    else:
        text = DOMAIN.replace(old, new, 1)
    e = _error(parse_domain, text, "domain.pddl")
    assert (e.file, e.line, e.column) == ("domain.pddl", line, col), str(e)
    assert msg in e.message
    assert str(e) == f"domain.pddl:{line}:{col}: error: {e.message}"
    assert isinstance(e, ValueError)


def test_expected_alternatives_are_listed() -> None:
    e = _error(parse_domain, DOMAIN.replace(":precondition (and", ":precondtion (and"), "domain.pddl")
    assert e.expected == (":precondition", ":effect")
    assert str(e) == "domain.pddl:8:5: error: expected ':precondition' or ':effect', got ':precondtion'"


@pytest.mark.parametrize("cut", [0, 1, 10, 40, 120, 200, 300, len(DOMAIN) - 2])
def test_truncated_domain_is_located(cut: int) -> None:
    e = _error(parse_domain, DOMAIN[:cut], "domain.pddl")
    if cut == 0:
        assert (e.line, e.column) == (1, 1) and "got end of file" in e.message
    else:
        assert "never closed" in e.message or "expected" in e.message
        assert 1 <= e.line <= DOMAIN[:cut].count("\n") + 1


def test_missing_paren_is_blamed_on_the_list_that_lacks_it() -> None:
    text = DOMAIN.replace("(not (held ?t)))\n", "(not (held ?t))\n")  # precondition's 'and' unclosed
    text = text.replace("    :effect", "  )\n  (:action drop :parameters (?t - toy)\n    :effect", 1)
    e = _error(parse_domain, text, "domain.pddl")
    assert "never closed" in e.message and e.line == 6 and "before line 10" in e.message


@pytest.mark.parametrize("text", ["", "   \n ; only a comment\n", "\x00\x01\x02", "))((", "(", "foo bar",
                                  "(define)", "(define (domain))", "(define (domain a b))", "(()())"])
def test_nonsense_is_a_located_error(text: str) -> None:
    e = _error(parse_domain, text, "x.pddl")
    assert e.file == "x.pddl" and e.line >= 1 and e.column >= 1 and e.message


def test_deep_nesting_is_an_error_not_a_recursion_crash() -> None:
    n = 3000
    text = "(define (domain d) (:predicates (p)) (:action a :precondition " + "(not " * n + "(p)" + ")" * n + "))"
    e = _error(parse_domain, text, "deep.pddl")
    assert "nested deeper" in e.message and e.line == 1


def test_undecodable_bytes_are_located(tmp_path: Path) -> None:
    f = tmp_path / "domain.pddl"
    f.write_bytes(DOMAIN.encode().replace(b"(held ?t - toy)", b"(held ?t - t\xffoy)"))
    e = _error(read_domain, f)
    assert (e.file, e.line, e.column) == (str(f), 5, 72) and "UTF-8" in e.message


def test_missing_file_is_a_pddl_error(tmp_path: Path) -> None:
    e = _error(read_domain, tmp_path / "nope.pddl")
    assert e.file.endswith("nope.pddl") and "cannot read file" in e.message


PROBLEM_CASES = [
    ("unknown object", "(clear home)", "(clear tabel)", 4, 32, "unknown object 'tabel'"),
    ("unknown predicate in init", "(clear home)", "(clean home)", 4, 26, "unknown predicate 'clean'"),
    ("wrong arity in goal", "(held ball))))", "(held ball desk))))", 5, 16, "takes 1 argument, got 2"),
    ("mistyped section", "(:init", "(:inti", 4, 4, "expected ':domain', ':requirements', ':objects', ':init', "
                                                   "':goal' or ':metric', got ':inti'"),
    ("no goal", "  (:goal (and (held ball))))", "  )", 1, 1, "the problem has no '(:goal ...)'"),
    ("domain header in a problem", "(problem two)", "(domain two)", 1, 10, "is this a domain file?"),
    ("variable in init", "(on ball desk)", "(on ?b desk)", 4, 14, "undeclared variable '?b'"),
]


@pytest.mark.parametrize(("what", "old", "new", "line", "col", "msg"), PROBLEM_CASES,
                         ids=[c[0] for c in PROBLEM_CASES])
def test_bad_problem_is_located(what: str, old: str, new: str, line: int, col: int, msg: str) -> None:
    assert old in PROBLEM
    d = parse_domain(DOMAIN, "domain.pddl")
    e = _error(parse_problem, PROBLEM.replace(old, new, 1), d, "problem.pddl")
    assert (e.file, e.line, e.column) == ("problem.pddl", line, col), str(e)
    assert msg in e.message


def test_plan_errors_are_located() -> None:
    d = parse_domain(DOMAIN, "domain.pddl")
    task = Task(d, parse_problem(PROBLEM, d, "problem.pddl"))
    assert [(op.name, tuple(o.name for o in objs)) for op, objs in parse_plan("(PICK ball desk)\n", task)] == [
        ("pick", ("ball", "desk"))]
    for text, line, col, msg in [
        ("; a plan\n(pick ball)\n", 2, 2, "operator 'pick' takes 2 arguments, got 1"),
        ("(pick ball desk)\n(drop ball)\n", 2, 2, "unknown operator 'drop'"),
        ("(pick ball dessk)", 1, 12, "unknown object 'dessk': not an object or constant of the task (did you mean "
                                     "'desk'?)"),
        ("(pick ball sofa)", 1, 12, "unknown object 'sofa'"),
        ("(pick ball desk", 1, 1, "never closed"),
        ("pick ball desk", 1, 1, "expected a plan step"),
        ("(pick (ball) desk)", 1, 7, "names only"),
    ]:
        e = _error(parse_plan, text, task, "p.plan")
        assert (e.file, e.line, e.column) == ("p.plan", line, col), str(e)
        assert msg in e.message


def test_lenient_readings_warn_with_a_location(tmp_path: Path) -> None:
    text = DOMAIN.replace("(:requirements :strips :typing :negative-preconditions)", "(:REQUIREMENTS :STRIPS)")
    text = text.replace("(held ?t - toy))", "(held ?t - plaything))").replace("DEFINE", "define")
    with pytest.warns(PDDLWarning) as rec:
        d = parse_domain(text.upper().replace("?T", "?t"), "domain.pddl")
    messages = [str(w.message) for w in rec]
    assert any("domain.pddl:5:71: warning: type 'plaything' is not declared" in m for m in messages), messages
    assert any("does not declare :negative-preconditions :typing" in m for m in messages), messages
    assert ":typing" in d.requirements and d.hierarchy.is_subtype("plaything", "object")
    df, pf = tmp_path / "d.pddl", tmp_path / "p.pddl"
    df.write_text(DOMAIN)
    pf.write_text(PROBLEM.replace("(:domain toys)", "(:domain other)"))
    with pytest.warns(PDDLWarning, match="is for domain 'other'"):
        read_task(df, pf)


def test_bytes_are_decoded_and_bad_bytes_located() -> None:
    assert parse_domain(DOMAIN.encode(), "domain.pddl") == parse_domain(DOMAIN, "domain.pddl")
    e = _error(parse_domain, b"(define (domain \xc3(x))\n", "b.pddl")
    assert (e.line, e.column) == (1, 17) and "UTF-8" in e.message


@pytest.mark.parametrize("cut", [1, 25, 60, 100, len(PROBLEM) - 3])
def test_truncated_problem_is_located(cut: int) -> None:
    d = parse_domain(DOMAIN, "domain.pddl")
    e = _error(parse_problem, PROBLEM[:cut], d, "problem.pddl")
    assert e.file == "problem.pddl" and "never closed" in e.message
    assert 1 <= e.line <= PROBLEM[:cut].count("\n") + 1


@pytest.mark.parametrize("text", ["", "(define (problem))", "(define (problem p) (:domain))",
                                  "(define (problem p) (:domain toys) (:goal))",
                                  "(define (problem p) (:domain toys) (:init (on)) (:goal (held ball)))",
                                  "(define (problem p) (:domain toys) (:init (= (f) 1)) (:goal (and)))",
                                  "(define (problem p) (:domain toys) (:goal (and)) (:metric sideways (c)))",
                                  "(define (problem p) (:domain toys) (:objects a - ) (:goal (and)))"])
def test_nonsense_problem_is_a_located_error(text: str) -> None:
    d = parse_domain(DOMAIN, "domain.pddl")
    e = _error(parse_problem, text, d, "problem.pddl")
    assert e.file == "problem.pddl" and e.line == 1 and e.column >= 1 and "cannot read this file (" not in e.message
