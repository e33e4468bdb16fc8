"""Learned predicate names: readable, from the effects, deterministic, unique and valid PDDL."""

from __future__ import annotations

from unipred_pddl.learning.effects import ControllerEffect, EffectHypothesis, EffectKind
from unipred_pddl.learning.naming import basic_name, is_valid_name, learned_predicate_name
from unipred_pddl.logic import Domain, Predicate, PredicateKind, Type, Variable
from unipred_pddl.pddl_io import parse_domain, write_domain

ADD, DEL = EffectKind.ADD, EffectKind.DELETE
HOLDING = EffectHypothesis(("robot", "toy"), (ControllerEffect("pick-toy-from-table", ADD, (0, 1)),
                                             ControllerEffect("place-toy-in-box", DEL, (0, 1))))
ON_TABLE = EffectHypothesis(("toy",), (ControllerEffect("pick-toy-from-table", DEL, (1,)),))


def test_a_name_says_which_controllers_make_the_predicate_true_and_false() -> None:
    assert basic_name(HOLDING) == "after-pick-toy-from-table-until-place-toy-in-box"
    assert basic_name(ON_TABLE) == "until-pick-toy-from-table"
    assert basic_name(HOLDING) == basic_name(EffectHypothesis.from_json(HOLDING.to_json()))


def test_clashes_get_the_digest_and_proposed_names_are_used_when_valid() -> None:
    first = learned_predicate_name(HOLDING, set())
    again = learned_predicate_name(HOLDING, {first})
    assert again == f"{first}-{HOLDING.digest}" and again != first
    assert learned_predicate_name(HOLDING, set(), "Holding") == "holding"
    assert learned_predicate_name(HOLDING, {"holding"}, "holding") == first  # taken: the readable one
    for bad in ("2hold", "and", "hold ing", "hold?"):
        assert not is_valid_name(bad.lower())
        assert learned_predicate_name(HOLDING, set(), bad) == first


def test_learned_names_read_back_as_pddl() -> None:
    preds = tuple(Predicate(learned_predicate_name(h, set()), tuple(Variable(f"?x{i}", (t,))
                                                                for i, t in enumerate(h.types)), PredicateKind.BASIC)
                  for h in (HOLDING, ON_TABLE))
    dom = Domain("names", (":strips", ":typing"), types=(Type("robot"), Type("toy")), predicates=preds)
    back = parse_domain(write_domain(dom))
    assert {p.name for p in back.predicates} == {p.name for p in preds}
