"""The writer: deterministic, readable, exact round trip, accepted by the `pddl` library."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import pytest

try:
    from conftest import BENCH
except ImportError:  # pragma: no cover - when tests/ is a package
    from tests.conftest import BENCH

from unipred_pddl.logic import (
    Axiom,
    Domain,
    EffectClause,
    Forall,
    FunctionTerm,
    Not,
    Object,
    Operator,
    Predicate,
    PredicateKind,
    Task,
    Type,
    Variable,
)
from unipred_pddl.pddl_io import (
    parse_domain,
    parse_plan,
    parse_problem,
    read_domain,
    read_problem,
    write_domain,
    write_plan,
    write_problem,
)
from unipred_pddl.pddl_io.requirements import domain_needs

DATA = Path(__file__).parent / "data"
FEATURES = (DATA / "features.pddl").read_text()
PROBLEM = (DATA / "features-p1.pddl").read_text()

toy_t, table_t = Type("toy"), Type("table")
T, X = Variable("?t", ("toy",)), Variable("?x", ("table",))
on = Predicate("on", (T, X), PredicateKind.BASIC)
held = Predicate("held", (T,), PredicateKind.BASIC)
clear = Predicate("table-clear", (X,), PredicateKind.DERIVED)
pick = Operator("pick", (T, X), on(T, X), (EffectClause(add=(held(T),), delete=(on(T, X),)),), cost=1)
wipe = Operator("wipe", (X,), clear(X), (EffectClause(add=(), delete=(on(T, X),), variables=(T,)),))


def _hand_built(requirements: tuple[str, ...] | None = None) -> Domain:
    d = Domain("table-clean", (), (toy_t, table_t), (), (on, held, clear), (), (pick, wipe),
               (Axiom(clear(X), Forall((T,), Not(on(T, X)))),))
    reqs = tuple(sorted(domain_needs(d))) if requirements is None else requirements
    return dataclasses.replace(d, requirements=reqs)


def test_hand_built_domain_round_trips_exactly() -> None:
    d = _hand_built()
    text = write_domain(d)
    assert parse_domain(text) == d
    assert "(:derived (table-clear ?x - table)\n    (forall (?t - toy) (not (on ?t ?x))))" in text
    reqs = text.split("(:requirements", 1)[1].split(")", 1)[0].split()
    assert reqs == [":action-costs", ":conditional-effects", ":derived-predicates", ":negative-preconditions",
                    ":strips", ":typing", ":universal-preconditions"]


def test_requirements_are_computed_when_the_domain_has_none() -> None:
    d = _hand_built(requirements=())
    back = parse_domain(write_domain(d))
    assert dataclasses.replace(back, requirements=()) == d
    assert set(back.requirements) == domain_needs(d)


def test_feature_domain_and_problem_round_trip_and_layout_is_stable() -> None:
    d = parse_domain(FEATURES)
    p = parse_problem(PROBLEM, d)
    wd, wp = write_domain(d), write_problem(p, d)
    d2 = parse_domain(wd)
    assert d2 == d and parse_problem(wp, d2) == p
    assert write_domain(d2) == wd and write_problem(parse_problem(wp, d2), d2) == wp
    assert wd.endswith("\n") and all(len(line) <= 110 for line in wd.splitlines())
    assert "\n  (:types vehicle place - object truck - vehicle amphibian - (either vehicle boat) boat)\n" in wd
    assert "\n    :precondition (and\n                    (at ?v ?from)\n" in wd  # long forms are indented
    assert "(increase (total-cost) (dist ?from ?to))" in wd and "(increase (total-cost) 5)" in wd
    assert "(= (dist p1 p2) 4)" in wp and "(:metric minimize (total-cost))" in wp


def test_numbers_and_objects_of_the_problem_are_written_back() -> None:
    d = parse_domain(FEATURES)
    p = dataclasses.replace(parse_problem(PROBLEM, d), numeric_init=(
        (FunctionTerm("dist", (Object("p1", ("place",)), Object("p2", ("place",)))), 2.5),))
    assert parse_problem(write_problem(p), d) == p
    other = dataclasses.replace(p, domain_name="other")
    assert "(:domain features)" in write_problem(other, d) and "(:domain other)" in write_problem(other)


def test_plans_round_trip_with_cost_line() -> None:
    d = parse_domain(FEATURES)
    task = Task(d, parse_problem(PROBLEM, d))
    objs = {o.name: o for o in task.objects}
    steps = [(d.operator("drive"), (objs["t1"], objs["p1"], objs["p2"])), (d.operator("wait"), ())]
    text = write_plan(steps, cost=9)
    assert text == "(drive t1 p1 p2)\n(wait)\n; cost = 9 (general cost)\n"
    assert parse_plan(text, task) == steps
    assert write_plan([]) == "" and parse_plan("; nothing\n", task) == []
    assert parse_plan("0.000: (drive t1 p1 p2) [1.000]\n", task) == steps[:1]


# The `pddl` library as an independent check: where it parses an original file, it must parse ours.
CROSS_CHECK = [
    ("adl/airport-adl", "domain.pddl", "p01-airport1-p1.pddl"),
    ("adl/openstacks", "domain.pddl", "p01.pddl"),
    ("strips/childsnack-opt14-strips", "domain.pddl", "child-snack_pfile01.pddl"),
    ("strips/zenotravel", "domain.pddl", "p01.pddl"),
    ("strips/elevators-opt08-strips", "domain.pddl", "p01.pddl"),
    ("strips/blocks", "domain.pddl", "probBLOCKS-4-0.pddl"),
    ("derived/philosophers", "domain.pddl", "p01-phil2.pddl"),
    ("derived/ipc2004-psr-middle-derived-predicates-simple-adl", "domain-1.pddl", "instance-1.pddl"),
]


def _pddl_lib(domain_path: Path, problem_path: Path) -> tuple[object, object] | None:
    import pddl

    try:
        return pddl.parse_domain(str(domain_path)), pddl.parse_problem(str(problem_path))
    except Exception:  # the library's own verdict; any failure means "does not parse"
        return None


@pytest.mark.parametrize(("folder", "domain", "problem"), CROSS_CHECK, ids=[c[0] for c in CROSS_CHECK])
def test_pddl_library_parses_what_we_write(folder: str, domain: str, problem: str, tmp_path: Path) -> None:
    dpath, ppath = BENCH / folder / domain, BENCH / folder / problem
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = read_domain(dpath)
        p = read_problem(ppath, d)
    (tmp_path / "d.pddl").write_text(write_domain(d))
    (tmp_path / "p.pddl").write_text(write_problem(p, d))
    original = _pddl_lib(dpath, ppath)
    ours = _pddl_lib(tmp_path / "d.pddl", tmp_path / "p.pddl")
    if original is None:
        return  # nothing to compare with (our output may still parse: the library rejects many originals)
    assert ours is not None, "the pddl library parses the original but not what we wrote"
    (od, op), (wd, wp) = original, ours
    assert {a.name.lower() for a in od.actions} == {a.name for a in wd.actions} == {o.name for o in d.operators}
    assert {x.name.lower() for x in od.predicates} == {x.name for x in wd.predicates}
    assert len(op.objects) == len(wp.objects) and len(op.init) == len(wp.init)


def test_names_that_cannot_be_one_symbol_are_refused() -> None:
    bad = dataclasses.replace(_hand_built(), predicates=(on, held, clear, Predicate("is held", (T,))))
    with pytest.raises(ValueError, match="cannot write 'is held' as a PDDL name"):
        write_domain(bad)
    with pytest.raises(ValueError, match="as a PDDL name"):
        write_domain(dataclasses.replace(_hand_built(), constants=(Object("a(b)", ("toy",)),)))


def test_an_action_with_a_quantified_effect_and_no_precondition_is_accepted_by_val(tmp_path: Path) -> None:
    from unipred_pddl.planning import run_val

    text = """(define (domain looking) (:requirements :strips :typing)
      (:types sat tgt) (:predicates (sees ?s - sat ?t - tgt))
      (:action look :parameters (?s - sat ?t - tgt)
        :effect (and (forall (?o - tgt) (not (sees ?s ?o))) (sees ?s ?t))))"""
    written = write_domain(parse_domain(text))
    assert ":precondition (and)" in written  # without it VAL says "Problem in domain definition"
    assert parse_domain(written) == parse_domain(text)
    (tmp_path / "d.pddl").write_text(written)
    (tmp_path / "p.pddl").write_text("(define (problem p) (:domain looking) (:objects a - sat b c - tgt)"
                                     " (:init (sees a c)) (:goal (and (sees a b) (not (sees a c)))))")
    (tmp_path / "plan").write_text("(look a b)\n")
    assert run_val(tmp_path / "d.pddl", tmp_path / "p.pddl", tmp_path / "plan").valid is True
