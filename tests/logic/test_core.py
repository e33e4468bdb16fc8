import pytest

from unipred_pddl.logic import (
    And,
    Axiom,
    Exists,
    Forall,
    Not,
    Object,
    Predicate,
    PredicateKind,
    Type,
    TypeHierarchy,
    Universe,
    UnstratifiableAxiomsError,
    Variable,
    derived_closure,
    evaluate,
    stratify,
)

toy_t, table_t = Type("toy"), Type("table")
T, X = Variable("?t", ("toy",)), Variable("?x", ("table",))
on = Predicate("on", (T, X), PredicateKind.BASIC)
clear = Predicate("table-clear", (X,), PredicateKind.DERIVED)
toy1, toy2, tab = Object("toy1", ("toy",)), Object("toy2", ("toy",)), Object("tab", ("table",))
uni = Universe([toy1, toy2, tab], TypeHierarchy([toy_t, table_t]))
clear_axiom = Axiom(clear(X), Forall((T,), Not(on(T, X))))


def test_either_parameter_is_disjunctive_and_hierarchy_is_transitive() -> None:
    h = TypeHierarchy([Type("vehicle"), Type("truck", ("vehicle",)), Type("c", ("truck", "toy"))])
    assert h.is_subtype("c", "vehicle") and h.is_subtype("c", "toy")
    assert not h.is_subtype("truck", "toy")
    assert h.object_has_type(Object("o", ("truck",)), ("toy", "vehicle"))
    assert not h.object_has_type(Object("o", ("truck",)), ("toy",))


def test_closure_is_recomputed_not_accumulated() -> None:
    with_toy = derived_closure({on(toy1, tab)}, [clear_axiom], uni)
    assert clear(tab) not in with_toy
    empty = derived_closure(set(), [clear_axiom], uni)
    assert clear(tab) in empty
    # a stale derived atom in the input is dropped when the body no longer holds
    stale = derived_closure({clear(tab), on(toy2, tab)}, [clear_axiom], uni)
    assert clear(tab) not in stale and on(toy2, tab) in stale


def test_recursive_positive_axioms_reach_fixpoint() -> None:
    a, b = Variable("?a", ("toy",)), Variable("?b", ("toy",))
    c = Variable("?c", ("toy",))
    edge = Predicate("edge", (a, b), PredicateKind.STATIC)
    reach = Predicate("reach", (a, b), PredicateKind.DERIVED)
    toys = [Object(f"n{i}", ("toy",)) for i in range(4)]
    u = Universe(toys, TypeHierarchy([toy_t]))
    axs = [Axiom(reach(a, b), edge(a, b)), Axiom(reach(a, b), And((edge(a, c), reach(c, b))))]
    out = derived_closure({edge(toys[i], toys[i + 1]) for i in range(3)}, axs, u)
    assert reach(toys[0], toys[3]) in out and reach(toys[3], toys[0]) not in out


def test_negation_through_derived_predicates_is_stratified() -> None:
    some = Predicate("some-on", (X,), PredicateKind.DERIVED)
    none_ = Predicate("none-on", (X,), PredicateKind.DERIVED)
    axs = [Axiom(some(X), Exists((T,), on(T, X))), Axiom(none_(X), Not(some(X)))]
    assert [[p.name for p in s] for s in stratify(axs)] == [["some-on"], ["none-on"]]
    out = derived_closure({on(toy1, tab)}, axs, uni)
    assert some(tab) in out and none_(tab) not in out


def test_negative_cycle_is_rejected_with_the_cycle() -> None:
    p = Predicate("p", (), PredicateKind.DERIVED)
    q = Predicate("q", (), PredicateKind.DERIVED)
    with pytest.raises(UnstratifiableAxiomsError) as err:
        stratify([Axiom(p(), Not(q())), Axiom(q(), p())])
    assert "p" in err.value.cycle and "q" in err.value.cycle


def test_evaluate_quantifiers() -> None:
    state = {on(toy1, tab), on(toy2, tab)}
    assert evaluate(Forall((T,), on(T, X)), state, uni, {X: tab})
    assert not evaluate(Forall((T,), Not(on(T, X))), state, uni, {X: tab})
