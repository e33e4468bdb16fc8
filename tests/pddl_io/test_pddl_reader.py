"""What the reader builds: the core objects for every PDDL feature the benchmarks use."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from unipred_pddl.logic import (
    TRUE,
    And,
    Atom,
    Equals,
    Exists,
    Forall,
    FunctionTerm,
    Imply,
    IsOfType,
    Not,
    Object,
    Or,
    PredicateKind,
    Task,
    Variable,
    derived_closure,
    evaluate,
)
from unipred_pddl.pddl_io import PDDLError, PDDLWarning, parse_domain, parse_problem, write_domain

DATA = Path(__file__).parent / "data"
FEATURES = (DATA / "features.pddl").read_text()  # every feature the reader supports, in one domain
PROBLEM = (DATA / "features-p1.pddl").read_text()


@pytest.fixture(scope="module")
def task() -> Task:
    d = parse_domain(FEATURES, "features.pddl")
    return Task(d, parse_problem(PROBLEM, d, "p1.pddl"))


def test_types_with_either_parents_and_forward_references(task: Task) -> None:
    d = task.domain
    assert d.name == "features"
    assert [(t.name, t.parents) for t in d.types] == [
        ("vehicle", ("object",)), ("place", ("object",)), ("truck", ("vehicle",)),
        ("amphibian", ("vehicle", "boat")), ("boat", ("object",))]
    assert d.hierarchy.is_subtype("amphibian", "boat") and d.hierarchy.is_subtype("amphibian", "vehicle")
    assert d.predicate("busy").parameters == (Variable("?v", ("truck", "boat")),)
    assert d.constants == (Object("depot", ("place",)),)


def test_predicate_kinds_follow_axioms_and_effects(task: Task) -> None:
    kinds = {p.name: p.kind for p in task.domain.predicates}
    assert kinds == {"at": PredicateKind.BASIC, "road": PredicateKind.STATIC,
                     "reachable": PredicateKind.DERIVED, "busy": PredicateKind.BASIC,
                     "moved": PredicateKind.BASIC}


def test_axioms_keep_free_body_variables_existential(task: Task) -> None:
    ax1, ax2 = task.domain.axioms
    assert ax1.predicate is ax2.predicate and ax1.predicate.name == "reachable"
    assert ax2.free_body_variables == (Variable("?c"),)
    state = derived_closure(task.init, task.domain.axioms, task.universe)
    reach = task.domain.predicate("reachable")
    p1, p2, depot = (next(o for o in task.objects if o.name == n) for n in ("p1", "p2", "depot"))
    assert reach(p1, depot) in state and reach(p1, p2) in state and reach(p2, p1) not in state


def test_precondition_structure_is_kept(task: Task) -> None:
    op = task.domain.operator("drive")
    v, f, t = op.parameters
    assert (v.types, f.types, t.types) == (("vehicle",), ("place",), ("place",))
    pre = op.precondition
    assert isinstance(pre, And) and len(pre.parts) == 7
    at, reach, neq, is_truck, imply, disj, univ = pre.parts
    assert at == Atom(task.domain.predicate("at"), (v, f))  # '(at?v' splits like Fast Downward does
    assert reach == Atom(task.domain.predicate("reachable"), (f, t))
    assert neq == Not(Equals(f, t)) and is_truck == IsOfType(v, "truck")
    assert isinstance(imply, Imply) and isinstance(disj, Or) and isinstance(disj.parts[1], Exists)
    assert isinstance(univ, Forall) and univ.variables == (Variable("?w", ("vehicle",)),)


def test_effects_normalise_into_clauses_and_costs(task: Task) -> None:
    d = task.domain
    op = d.operator("drive")
    v, f, t = op.parameters
    at, busy, moved, road = (d.predicate(n) for n in ("at", "busy", "moved", "road"))
    w = Variable("?w", ("truck",))
    plain, per_truck, nested = op.effects
    assert plain.is_unconditional
    assert set(plain.add) == {Atom(at, (v, t)), Atom(moved, ())} and plain.delete == (Atom(at, (v, f)),)
    assert per_truck.variables == (w,) and per_truck.condition == Atom(at, (w, f))
    assert per_truck.add == (Atom(busy, (w,)),)
    depot = d.constants[0]
    assert nested.condition == And((road(t, depot), moved()))
    assert op.cost == FunctionTerm("dist", (f, t))
    assert d.operator("wait").cost == 5 and d.operator("wait").effects == ()
    assert d.uses_action_costs


def test_requirements_are_completed_from_use(task: Task) -> None:
    reqs = set(task.domain.requirements)
    assert {":adl", ":derived-predicates", ":action-costs", ":universal-preconditions",
            ":existential-preconditions", ":conditional-effects", ":equality", ":typing"} <= reqs
    assert list(task.domain.requirements) == sorted(reqs)


def test_problem_objects_init_numbers_goal_metric(task: Task) -> None:
    p = task.problem
    assert p.domain_name == "features" and p.name == "p1"
    assert [o.name for o in task.objects] == ["depot", "p1", "p2", "t1", "a1"]  # depot once
    assert {str(a) for a in p.init} == {"(at t1 p1)", "(road p1 p2)", "(road p2 depot)"}
    assert p.numeric_values[FunctionTerm("dist", (Object("p1", ("place",)), Object("p2", ("place",))))] == 4
    assert p.metric == ("minimize", FunctionTerm("total-cost"))
    assert not evaluate(p.goal, p.init, task.universe)
    t1, depot = Object("t1", ("truck",)), Object("depot", ("place",))
    busy = task.domain.predicate("busy")
    assert evaluate(p.goal, {task.domain.predicate("at")(t1, depot)}, task.universe)
    assert isinstance(p.goal, And) and p.goal.parts[1] == Not(busy(Object("a1", ("amphibian",))))


def test_repeated_axiom_head_variable_becomes_an_equality() -> None:
    text = """(define (domain social) (:requirements :derived-predicates :equality)
      (:predicates (p ?a ?b) (same ?a ?b ?c))
      (:derived (same ?a ?a ?c) (p ?a ?c)))"""
    with pytest.warns(PDDLWarning, match="repeats in the head"):
        d = parse_domain(text)
    (ax,) = d.axioms
    a, a2, c = ax.head_variables
    assert a.name == "?a" and a2.name == "?a_2"
    assert ax.body == And((Equals(a, a2), d.predicate("p")(a, c)))


def test_empty_forms_and_missing_init() -> None:
    d = parse_domain("(define (domain e) (:predicates (p)) (:action a :parameters () :precondition () "
                     ":effect (and)))")
    op = d.operator("a")
    assert op.precondition == TRUE and op.effects == () and op.cost is None
    assert d.predicate("p").kind is PredicateKind.STATIC
    with pytest.warns(PDDLWarning, match="no ':init'"):
        p = parse_problem("(define (problem x) (:domain e) (:goal (p)))", d)
    assert p.init == frozenset() and p.objects == ()


def test_unsupported_features_say_so() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(PDDLError, match="object fluents are not supported") as e:
            parse_domain("(define (domain m) (:types edge block) (:functions (at ?b - block) - edge))", "m.pddl")
        assert (e.value.line, e.value.column) == (1, 70)
        with pytest.raises(PDDLError, match="durative actions are not supported"):
            parse_domain("(define (domain m) (:durative-action a))")
        with pytest.raises(PDDLError, match="inside 'forall' or 'when'"):
            parse_domain("(define (domain m) (:predicates (p)) (:functions (total-cost))"
                         "(:action a :effect (when (p) (increase (total-cost) 1))))")


def test_problem_objects_may_redeclare_constants() -> None:
    d = parse_domain(FEATURES)
    same = parse_problem(PROBLEM, d)
    assert Object("depot", ("place",)) in same.objects  # same type: kept as written, listed once in the task
    text = PROBLEM.replace("(:objects depot p1 p2 - place", "(:objects depot - truck p1 p2 - place")
    with pytest.warns(PDDLWarning, match="redeclares the domain constant of type place as truck"):
        other = parse_problem(text, d)
    assert "depot" not in {o.name for o in other.objects}  # one identity: the domain's constant
    assert d.predicate("road")(Object("p2", ("place",)), d.constants[0]) in other.init


def test_undeclared_total_cost_is_accepted() -> None:
    """Fast Downward accepts '(total-cost)' without a ':functions' declaration; so do we, and the
    domain stays as written (no implicit declaration, so hand-built domains round-trip)."""
    text = "(define (domain c) (:requirements :action-costs) (:predicates (p)) (:action a :effect (and (p) " \
           "(increase (total-cost) 2))))"
    d = parse_domain(text)
    assert d.functions == () and d.operator("a").cost == 2
    p = parse_problem("(define (problem q) (:domain c) (:init (= (total-cost) 0)) (:goal (p)))", d)
    assert p.numeric_init == ((FunctionTerm("total-cost"), 0),)
    assert parse_domain(write_domain(d)) == d


def test_undeclared_derived_predicates_are_declared_from_their_heads() -> None:
    text = """(define (domain u) (:requirements :derived-predicates)
      (:predicates (edge ?a ?b))
      (:derived (path ?a ?b) (or (edge ?a ?b) (exists (?c) (and (edge ?a ?c) (path2 ?c ?b)))))
      (:derived (path2 ?a ?b) (path ?a ?b)))"""
    with pytest.warns(PDDLWarning) as rec:
        d = parse_domain(text)
    assert sorted(str(w.message) for w in rec if "derived predicate" in str(w.message)) == [
        "<string>:3:17: warning: derived predicate 'path' is not declared in ':predicates'",
        "<string>:4:17: warning: derived predicate 'path2' is not declared in ':predicates'"]
    assert [(p.name, p.kind, p.arity) for p in d.predicates] == [
        ("edge", PredicateKind.STATIC, 2), ("path", PredicateKind.DERIVED, 2), ("path2", PredicateKind.DERIVED, 2)]
    assert parse_domain(write_domain(d)) == d
