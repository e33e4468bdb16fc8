from __future__ import annotations

from unipred_pddl.learning.derived_forms import derived_form, derived_forms
from unipred_pddl.logic import (
    Axiom,
    Forall,
    GroundAtom,
    Object,
    Predicate,
    PredicateKind,
    TypeHierarchy,
    Universe,
    Variable,
    derived_closure,
)

ON = Predicate("on", (Variable("?t", ("toy",)), Variable("?s", ("table",))))
TOYS = [Object(f"toy{i}", ("toy",)) for i in range(3)]
TABLES = [Object("tab1", ("table",)), Object("tab2", ("table",))]
U = Universe([*TOYS, *TABLES], TypeHierarchy(()))


def test_forms_of_a_predicate_over_one_type_name_the_position() -> None:
    same = Predicate("on", (Variable("?a", ("block",)), Variable("?b", ("block",))))
    names = {f.name for f in derived_forms(same)}
    assert {"not-any-block0-on", "not-any-block1-on", "some-block0-on"} <= names and len(names) == 9


def test_forms_of_a_binary_predicate() -> None:
    forms = derived_forms(ON)
    assert len(forms) == 1 + 4 * 2
    names = [f.name for f in forms]
    assert len(set(names)) == len(names)
    assert "not-any-toy-on" in names and "some-table-on" in names and "not-on" in names
    assert "every-toy-on" in names and "not-every-table-on" in names
    for f in forms:
        assert f.predicate.kind is PredicateKind.DERIVED
        assert f.predicate.arity == (2 if f.form == "not" else 1)
    table_clear = derived_form(ON, "forall-not", 0)
    assert table_clear.predicate.types == (("table",),)
    assert isinstance(table_clear.axiom.body, Forall)


def test_form_atoms_match_the_reference_closure() -> None:
    base = {GroundAtom(ON, (TOYS[0], TABLES[0])), GroundAtom(ON, (TOYS[1], TABLES[0]))}
    for f in derived_forms(ON):
        want = {a for a in derived_closure(base, [f.axiom], U) if a.predicate == f.predicate}
        assert f.atoms(base, U) == want
    clear = derived_form(ON, "forall-not", 0).atoms(base, U)
    assert {a.objects[0].name for a in clear} == {"tab2"}  # nothing on tab2, two toys on tab1
    some = derived_form(ON, "exists", 1).atoms(base, U)
    assert {a.objects[0].name for a in some} == {"toy0", "toy1"}


def test_as_basic_keeps_the_definition_under_a_basic_predicate() -> None:
    f = derived_form(ON, "forall-not", 0)
    b = f.as_basic()
    assert b.predicate.kind is PredicateKind.BASIC and b.name == f.name
    assert isinstance(b.axiom, Axiom) and b.axiom.body == f.axiom.body
    base = {GroundAtom(ON, (TOYS[0], TABLES[0]))}
    assert {a.key for a in b.atoms(base, U)} == {a.key for a in f.atoms(base, U)}


def test_a_form_defines_a_given_predicate_over_its_own_parameters() -> None:
    from unipred_pddl.learning.derived_forms import form_from_json

    # the given predicate's parameter has the bound variable's name: it is named apart
    cleared = Predicate("cleared", (Variable("?t", ("table",)),), PredicateKind.GOAL)
    d = derived_form(ON, "forall-not", 0).defining(cleared)
    assert d.name == "cleared" and d.defines == "cleared" and d.predicate.kind is PredicateKind.DERIVED
    assert isinstance(d.axiom.body, Forall) and [v.name for v in d.axiom.body.variables] == ["?q1"]
    assert d.axiom.head.terms == cleared.parameters
    on = [GroundAtom(ON, (TOYS[0], TABLES[0]))]
    assert {a.key for a in d.atoms(on, U)} == {("cleared", "tab2")}
    assert form_from_json(d.to_json(), [ON, cleared]) == d
    try:
        derived_form(ON, "forall-not", 1).defining(cleared)  # a toy argument, not a table
    except ValueError as e:
        assert "parameter types" in str(e)
    else:
        raise AssertionError("a form over other types defined the predicate")
