"""Interop with the ``pddl`` library (``pddl_io.pddl_lib``): round trips both ways on the benchmark set
and on a learned Table Clean domain, what either side cannot express, and lazy loading."""

from __future__ import annotations

import csv
import dataclasses
import subprocess
import sys
import warnings
from functools import cache
from pathlib import Path
from typing import Any

import pytest

try:
    from conftest import BENCH, PAIRS, REPO, BenchPair, read_domain_or_none
except ImportError:  # pragma: no cover - when tests/ is a package
    from tests.conftest import BENCH, PAIRS, REPO, BenchPair, read_domain_or_none

from unipred_pddl.errors import UnipredError
from unipred_pddl.logic import Domain, Object, Problem, Task
from unipred_pddl.pddl_io import (
    PDDLError,
    PDDLLibUnsupported,
    from_pddl_lib,
    parse_domain,
    parse_problem,
    pddl_lib_normal_form,
    problem_from_pddl_lib,
    problem_to_pddl_lib,
    read_domain,
    read_problem,
    to_pddl_lib,
    write_domain,
)

DATA = Path(__file__).parent / "data"
LEARNED, LEARNED_TASK = DATA / "learned_table_clean.pddl", DATA / "learned_table_clean-test-2.pddl"
FEATURES, FEATURES_P1 = (DATA / "features.pddl").read_text(), (DATA / "features-p1.pddl").read_text()

# Measured: of the 110 pairs, our reader reads 104; 101 of them convert to the library and back (the
# other 3 declare numeric functions besides total-cost without :numeric-fluents, which the library
# refuses). The library itself parses 62 pairs (REFERENCE_RESULTS.tsv); all 62 convert to ours and back.
MIN_TO_LIB, MIN_FROM_LIB = 101, 62


def _lib_parses() -> list[BenchPair]:
    with open(BENCH / "REFERENCE_RESULTS.tsv", newline="") as f:
        ok = {(r["dir"], r["problem"]) for r in csv.DictReader(f, delimiter="\t") if r["pddl_0.5.1_parse"] == "ok"}
    return [p for p in PAIRS if (p.dir, p.problem) in ok]


LIB_PAIRS = _lib_parses()




def _ours(pair: BenchPair) -> tuple[Domain, Problem] | None:
    d = read_domain_or_none(pair.domain_path)
    if d is None:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return d, read_problem(pair.problem_path, d)
        except PDDLError:
            return None


@cache
def _lib_domain(path: Path) -> Any:
    import pddl

    return pddl.parse_domain(str(path))


def _effect_facts(effect: Any, variables: frozenset = frozenset(), cond: Any = None) -> set[tuple]:
    """An effect as a set of (forall variables, when condition, literal): the order of a conjunction of
    effects does not matter (the core keeps adds and deletes apart)."""
    from pddl.logic.base import And
    from pddl.logic.effects import Forall, When

    if isinstance(effect, And):
        return set().union(*(_effect_facts(e, variables, cond) for e in effect.operands))
    if isinstance(effect, Forall):
        return _effect_facts(effect.effect, variables | set(effect.variables), cond)
    if isinstance(effect, When):
        inner = effect.condition if cond is None else And(cond, effect.condition)
        return _effect_facts(effect.effect, variables, inner)
    return {(variables, cond, effect)}


def assert_same_library_domain(got: Any, want: Any) -> None:
    """The library's ``==``, with effects compared as sets of literals (see ``_effect_facts``)."""
    for field in ("name", "requirements", "types", "constants", "predicates", "functions", "derived_predicates"):
        assert getattr(got, field) == getattr(want, field), field
    got_actions, want_actions = {a.name: a for a in got.actions}, {a.name: a for a in want.actions}
    assert got_actions.keys() == want_actions.keys()
    for name, a in want_actions.items():
        b = got_actions[name]
        assert list(b.parameters) == list(a.parameters), name
        assert b.precondition == a.precondition, name
        assert _effect_facts(b.effect) == _effect_facts(a.effect), name


# -- ours -> the library -> ours ---------------------------------------------------------------------------

def _converts(pair: BenchPair) -> bool:
    """Ours -> library -> ours gives back the original in the library's normal form; False when the
    library cannot express the pair."""
    got = _ours(pair)
    if got is None:
        return False
    d, p = got
    try:
        lib_d, lib_p = to_pddl_lib(d), problem_to_pddl_lib(p, d)
    except PDDLLibUnsupported as e:
        assert "the pddl library rejects it: numeric-fluents requirement is not specified" in str(e)
        return False
    assert from_pddl_lib(lib_d) == pddl_lib_normal_form(d)
    assert problem_from_pddl_lib(lib_p, d) == pddl_lib_normal_form(p)
    return True


@pytest.mark.parametrize("pair", PAIRS, ids=lambda p: p.id)
def test_ours_to_the_library_and_back(pair: BenchPair) -> None:
    _converts(pair)


def test_the_number_of_pairs_that_convert_does_not_drop() -> None:
    assert sum(_converts(p) for p in PAIRS) >= MIN_TO_LIB


def test_the_normal_form_only_sorts_sets_and_simplifies_and_or() -> None:
    d = read_domain_or_none(BENCH / "strips" / "blocks" / "domain.pddl")
    assert d is not None
    n = pddl_lib_normal_form(d)
    assert isinstance(n, Domain) and n.name == d.name and n.types == d.types
    assert sorted(o.name for o in d.operators) == [o.name for o in n.operators]
    assert set(n.operators) == set(d.operators) and set(n.predicates) == set(d.predicates)
    assert pddl_lib_normal_form(n) == n
    with pytest.raises(TypeError):
        pddl_lib_normal_form("domain.pddl")  # a path is not a domain: the wrong type on purpose


# -- the library -> ours -> the library ---------------------------------------------------------------------

def test_every_pair_the_library_parses_is_checked() -> None:
    assert len(LIB_PAIRS) >= MIN_FROM_LIB


@pytest.mark.parametrize("pair", LIB_PAIRS, ids=lambda p: p.id)
def test_library_parsed_to_ours_and_back(pair: BenchPair) -> None:
    import pddl

    lib_d, lib_p = _lib_domain(pair.domain_path), pddl.parse_problem(str(pair.problem_path))
    d = from_pddl_lib(lib_d)
    p = problem_from_pddl_lib(lib_p, d)
    assert_same_library_domain(to_pddl_lib(d), lib_d)
    assert problem_to_pddl_lib(p) == lib_p
    # and it is what our reader makes of the file, up to declared vs implied requirements
    got = _ours(pair)
    assert got is not None
    od, op = got
    assert dataclasses.replace(pddl_lib_normal_form(d), requirements=()) == \
        dataclasses.replace(pddl_lib_normal_form(od), requirements=())
    assert pddl_lib_normal_form(problem_from_pddl_lib(lib_p, od)) == pddl_lib_normal_form(op)


# -- a learned domain: :derived axioms and a forall-delete effect ---------------------------------------------

def _learned() -> tuple[Domain, Problem]:
    d = read_domain(LEARNED)
    return d, read_problem(LEARNED_TASK, d)


def test_the_learned_domain_has_axioms_and_a_forall_delete() -> None:
    d, _ = _learned()
    assert len(d.axioms) >= 3
    assert any(e.variables and e.delete for op in d.operators for e in op.effects)


def test_learned_domain_round_trips_through_the_library() -> None:
    from pddl.logic.base import ExistsCondition, ForallCondition
    from pddl.logic.effects import Forall

    d, p = _learned()
    lib_d = to_pddl_lib(d)
    assert len(lib_d.derived_predicates) == len(d.axioms)
    bodies = {type(dp.condition) for dp in lib_d.derived_predicates}
    assert bodies == {ForallCondition, ExistsCondition}
    pick = next(a for a in lib_d.actions if a.name == "pick-toy-from-table")
    assert any(isinstance(e, Forall) for e in pick.effect.operands)
    assert from_pddl_lib(lib_d) == pddl_lib_normal_form(d)
    assert problem_from_pddl_lib(problem_to_pddl_lib(p, d), d) == pddl_lib_normal_form(p)


def test_the_library_parses_our_written_learned_domain_as_we_convert_it(tmp_path: Path) -> None:
    import pddl

    d, p = _learned()
    (tmp_path / "domain.pddl").write_text(write_domain(d))
    lib_d = pddl.parse_domain(str(tmp_path / "domain.pddl"))
    assert_same_library_domain(to_pddl_lib(d), lib_d)
    assert pddl_lib_normal_form(from_pddl_lib(lib_d)) == pddl_lib_normal_form(d)
    assert problem_to_pddl_lib(p, d) == pddl.parse_problem(str(LEARNED_TASK))


def test_a_plan_for_the_converted_learned_domain_is_valid_for_the_original() -> None:
    from unipred_pddl.planning import plan, validate_plan

    d, p = _learned()
    d2 = from_pddl_lib(to_pddl_lib(d))
    p2 = problem_from_pddl_lib(problem_to_pddl_lib(p, d), d2)
    res = plan(Task(d2, p2), search="astar", heuristic="hff", time_limit=30)
    assert res.solved and res.plan
    assert validate_plan(Task(d, p), res.plan).valid  # steps by name: checked on the original domain


# -- what one side cannot express -----------------------------------------------------------------------------

def _features_without_library_gaps() -> str:
    """features.pddl with one parent for its type with two (the problem still has an object of that
    type) and without its type used as a predicate; the library wants :numeric-fluents for the dist
    function."""
    return (FEATURES.replace("amphibian - (either vehicle boat) ", "amphibian - boat ").replace(" (truck ?v)", "")
            .replace(":action-costs)", ":action-costs :numeric-fluents)"))


@pytest.mark.filterwarnings("ignore::unipred_pddl.pddl_io.PDDLWarning")  # amphibian is gone
def test_every_construct_both_sides_share_round_trips() -> None:
    """Recursive axioms, imply/or/exists/forall/= preconditions, forall-when and nested when effects,
    a function-term cost and two summed costs, either-typed parameters, constants, a metric."""
    d = parse_domain(_features_without_library_gaps())
    p = parse_problem(FEATURES_P1, d)
    assert from_pddl_lib(to_pddl_lib(d)) == pddl_lib_normal_form(d)
    assert problem_from_pddl_lib(problem_to_pddl_lib(p, d), d) == pddl_lib_normal_form(p)
    assert from_pddl_lib(to_pddl_lib(d)).operator("wait").cost == 5


@pytest.mark.filterwarnings("ignore::unipred_pddl.pddl_io.PDDLWarning")  # amphibian is gone
def test_what_the_library_cannot_express_is_named() -> None:
    d = parse_domain(FEATURES)
    with pytest.raises(PDDLLibUnsupported, match="type 'amphibian' has several parents") as e:
        to_pddl_lib(d)
    assert isinstance(e.value, UnipredError) and isinstance(e.value, ValueError)
    no_either = parse_domain(FEATURES.replace("amphibian - (either vehicle boat) ", "")
                             .replace(":action-costs)", ":action-costs :numeric-fluents)"))
    with pytest.raises(PDDLLibUnsupported, match=r"action 'drive'.*type 'truck' used as a predicate"):
        to_pddl_lib(no_either)
    ok = parse_domain(_features_without_library_gaps())
    with pytest.raises(PDDLLibUnsupported, match="constant 'depot' has type \\(either place vehicle\\)"):
        to_pddl_lib(dataclasses.replace(ok, constants=(Object("depot", ("place", "vehicle")),)))
    with pytest.raises(PDDLLibUnsupported, match="requirement :timed-initial-literals"):
        to_pddl_lib(dataclasses.replace(ok, requirements=(*ok.requirements, ":timed-initial-literals")))
    with pytest.raises(PDDLLibUnsupported, match="numeric-fluents requirement is not specified"):
        to_pddl_lib(parse_domain(FEATURES.replace("amphibian - (either vehicle boat) ", "")
                                 .replace(" (truck ?v)", "")))
    p = parse_problem(FEATURES_P1, ok)
    with pytest.raises(PDDLLibUnsupported, match="object 't1' has type \\(either truck boat\\)"):
        problem_to_pddl_lib(dataclasses.replace(p, objects=(Object("t1", ("truck", "boat")),)))


NUMERIC = """(define (domain fuel) (:requirements :strips :typing :numeric-fluents {extra})
  (:types car) (:predicates (moved ?c - car) (p) (q)) (:functions (fuel ?c - car) - number)
  (:action drive :parameters (?c - car) :precondition {pre} :effect {eff}))"""


@pytest.mark.parametrize(("extra", "pre", "eff", "message"), [
    ("", "(> (fuel ?c) 0)", "(moved ?c)", "numeric fluents are not supported"),
    ("", "(moved ?c)", "(and (moved ?c) (decrease (fuel ?c) 1))", "numeric fluents are not supported"),
    (":non-deterministic", "(moved ?c)", "(oneof (p) (q))", "'oneof'"),
])
def test_what_the_core_cannot_express_from_the_library_is_named(extra: str, pre: str, eff: str,
                                                               message: str) -> None:
    from pddl.parser.domain import DomainParser

    lib_d = DomainParser()(NUMERIC.format(extra=extra, pre=pre, eff=eff))
    with pytest.raises(PDDLLibUnsupported, match=rf"domain 'fuel', action 'drive': .*{message}"):
        from_pddl_lib(lib_d)


def test_names_from_the_library_are_lowercased_as_our_reader_reads_them() -> None:
    from pddl.parser.domain import DomainParser

    lib_d = DomainParser()("""(define (domain Moves) (:requirements :strips)
      (:predicates (At ?X) (Done)) (:action Go :parameters (?X) :precondition (At ?X) :effect (Done)))""")
    d = from_pddl_lib(lib_d)
    assert d.name == "moves" and d.operators[0].name == "go" and d.operators[0].parameters[0].name == "?x"
    assert [p.name for p in d.predicates] == ["at", "done"]


def test_unipred_plan_does_not_import_the_pddl_library() -> None:
    tc = REPO / "domains_pddl" / "table_clean"
    code = (
        "import sys\nfrom unipred_pddl.cli import main\n"
        f"assert main(['plan', {str(tc / 'oracle.pddl')!r}, {str(tc / 'problems' / 'train-2toys.pddl')!r}]) == 0\n"
        "import unipred_pddl.pddl_io\n"
        "print('LOADED', 'pddl' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "LOADED False" in out
