"""Learned predicate names: readable, from the effects, deterministic, unique and valid PDDL."""

from __future__ import annotations

from unipred_pddl.learning.effects import ControllerEffect, EffectHypothesis, EffectKind
from unipred_pddl.learning.naming import basic_name, is_valid_name, learned_predicate_names
from unipred_pddl.logic import Domain, Predicate, PredicateKind, Type, Variable
from unipred_pddl.pddl_io import parse_domain, write_domain

ADD, DEL = EffectKind.ADD, EffectKind.DELETE
HOLDING = EffectHypothesis(("robot", "toy"), (ControllerEffect("pick-toy-from-table", ADD, (0, 1)),
                                             ControllerEffect("place-toy-in-box", DEL, (0, 1))))
ON_TABLE = EffectHypothesis(("toy",), (ControllerEffect("pick-toy-from-table", DEL, (1,)),))


def test_a_name_says_which_controllers_make_the_predicate_true_and_false() -> None:
    assert basic_name(HOLDING) == "after-pick-toy-from-table-until-place-toy-in-box"
    assert basic_name(ON_TABLE) == "until-pick-toy-from-table"
    both = EffectHypothesis(("robot",), (ControllerEffect("pick-toy-from-table", ADD, (0,)),
                                         ControllerEffect("pick-towel-from-box", ADD, (0,)),
                                         ControllerEffect("place-toy-in-box", DEL, (0,))))
    assert basic_name(both) == "after-pick-towel-from-box-or-pick-toy-from-table-until-place-toy-in-box"
    assert [v.name for v in HOLDING.predicate().parameters] == ["?robot", "?toy"]
    assert basic_name(HOLDING) == basic_name(EffectHypothesis.from_json(HOLDING.to_json()))


def test_shared_names_get_the_digest_whatever_the_order_and_proposed_names_are_used_when_valid() -> None:
    twin = EffectHypothesis(HOLDING.types, HOLDING.effects, ("pick-toy-from-table", "place-toy-in-box"))
    assert twin.key != HOLDING.key and basic_name(twin) == basic_name(HOLDING)
    names = learned_predicate_names([HOLDING, twin, ON_TABLE], set())
    assert names[2] == "until-pick-toy-from-table"
    assert names[:2] == [f"{basic_name(HOLDING)}-{HOLDING.digest}", f"{basic_name(twin)}-{twin.digest}"]
    assert learned_predicate_names([ON_TABLE, twin, HOLDING], set()) == names[::-1]  # order does not matter
    assert learned_predicate_names([ON_TABLE], {"until-pick-toy-from-table"}) == \
        [f"until-pick-toy-from-table-{ON_TABLE.digest}"]
    assert learned_predicate_names([HOLDING], set(), {HOLDING.key: "Holding"}) == ["holding"]
    for bad in ("2hold", "and", "hold ing", "hold?"):
        assert not is_valid_name(bad.lower())
        assert learned_predicate_names([HOLDING], set(), {HOLDING.key: bad}) == [basic_name(HOLDING)]


def test_learned_names_read_back_as_pddl() -> None:
    hyps = (HOLDING, ON_TABLE)
    preds = tuple(Predicate(n, tuple(Variable(f"?x{i}", (t,)) for i, t in enumerate(h.types)), PredicateKind.BASIC)
                  for h, n in zip(hyps, learned_predicate_names(hyps, set()), strict=True))
    dom = Domain("names", (":strips", ":typing"), types=(Type("robot"), Type("toy")), predicates=preds)
    back = parse_domain(write_domain(dom))
    assert {p.name for p in back.predicates} == {p.name for p in preds}
