"""Operators by the intersection rule and derived-aware selection, on Table Clean demonstrations
with a hand-made threshold pool (tc_pool) standing in for the invention loop."""

from __future__ import annotations

import itertools
from dataclasses import replace

import pytest
from tc_pool import learned_pool, mixed_demos

from unipred_pddl.learning.derived_forms import derived_form, derived_forms
from unipred_pddl.learning.domain_builder import assemble
from unipred_pddl.learning.learned_predicate import LearnedPredicate
from unipred_pddl.learning.pipeline import ground_demos
from unipred_pddl.learning.selection import SelectionConfig, Selector
from unipred_pddl.logic import Atom, PredicateKind


@pytest.fixture(scope="module")
def setting():
    env, ds = mixed_demos(12, seed=0)
    pool = learned_pool()
    demos = ground_demos(ds, env.given_domain(), pool)
    cands = [LearnedPredicate(b.predicate, b.hypothesis) for b in pool]
    return env, ds, demos, cands


def _ops(model):
    return {o.name: o for o in model.domain.operators}


def _atoms(f):
    return {(a.predicate.name, *(t.name for t in a.terms)) for a in (f.parts if hasattr(f, "parts") else (f,))
            if isinstance(a, Atom)}


def test_intersection_rule_preconditions_and_hypothesis_effects(setting) -> None:
    env, ds, demos, cands = setting
    by = {c.name: c for c in cands}
    m = assemble("tc", ds.types, ds.controllers, demos, env.given_predicates,
                 [by["q-free"], by["q-held"], by["q-ontable"]], [], True)
    ops = _ops(m)
    pick = ops["pick-toy-from-table"]
    assert {p.name for p in pick.parameters} == {"?r", "?t", "?tab"}
    pre = _atoms(pick.precondition)
    # held before every demonstrated pick, over the controller's arguments only
    assert ("q-free", "?r") in pre and ("q-ontable", "?t", "?tab") in pre
    assert not any(a[0] == "q-held" for a in pre)  # never true before a pick (not an argument atom)
    eff = pick.effects[0]
    assert {(a.predicate.name, *(t.name for t in a.terms)) for a in eff.add} == {("q-held", "?r", "?t")}
    assert {(a.predicate.name, *(t.name for t in a.terms)) for a in eff.delete} == {
        ("q-free", "?r"), ("q-ontable", "?t", "?tab")}
    # the given goal predicate's effect is read off the data
    place_add = {(a.predicate.name, *(t.name for t in a.terms)) for a in ops["place-toy-in-box"].effects[0].add}
    assert ("in-box", "?t", "?b") in place_add
    assert ("clean", "?tab") in {(a.predicate.name, *(t.name for t in a.terms))
                                 for a in ops["wipe-table"].effects[0].add}


def test_derived_predicates_only_in_preconditions(setting) -> None:
    env, ds, demos, cands = setting
    by = {c.name: c for c in cands}
    clear = derived_form(by["q-ontable"].predicate, "forall-not", 0)
    m = assemble("tc", ds.types, ds.controllers, demos, env.given_predicates,
                 [by["q-ontable"]], [clear], True)
    wipe = _ops(m)["wipe-table"]
    assert ("not-any-toy-q-ontable", "?tab") in _atoms(wipe.precondition)
    for op in m.domain.operators:
        for e in op.effects:
            assert all(a.predicate.kind is not PredicateKind.DERIVED for a in (*e.add, *e.delete))
    assert [ax.predicate.name for ax in m.domain.axioms] == ["not-any-toy-q-ontable"]
    # the ablation: the same concept as a plain predicate gets no consistent effect from the data
    ab = assemble("tc", ds.types, ds.controllers, demos, env.given_predicates, [by["q-ontable"]], [clear], False)
    assert not ab.domain.axioms
    assert ("not-any-toy-q-ontable", "?tab") in _atoms(_ops(ab)["wipe-table"].precondition)
    for op in ab.domain.operators:
        for e in op.effects:
            assert "not-any-toy-q-ontable" not in {a.predicate.name for a in (*e.add, *e.delete)}


def test_derived_aware_selection_finds_the_quantified_precondition(setting) -> None:
    env, ds, demos, cands = setting
    # the pool's own forms only (the given predicates' forms are tested below)
    res = Selector("tc", ds.types, ds.controllers, demos, env.given_predicates, cands,
                   SelectionConfig(derived_aware=True, given_forms=())).run()
    assert "not-any-toy-q-ontable" in [d.name for d in res.derived]
    assert {"q-free", "q-held", "q-ontable"} <= set(res.basic)
    js = [s.J for s in res.curve]
    assert js == sorted(js, reverse=True) and len(set(js)) == len(js)  # strictly decreasing
    assert res.empty_J > js[0] and res.J == js[-1]
    # the paper's stop rule: no remaining candidate improved on J*
    last = res.curve[-1]
    assert res.stopped_because.startswith("no candidate lowers J")
    assert last.candidates[last.added] == res.J
    assert res.last_round and min(res.last_round.values()) >= res.J


def test_ablation_treats_derived_candidates_like_basic_ones(setting) -> None:
    env, ds, demos, cands = setting
    res = Selector("tc", ds.types, ds.controllers, demos, env.given_predicates, cands,
                   SelectionConfig(derived_aware=False, given_forms=())).run()
    names = [d.name for d in res.derived]
    assert "not-any-toy-q-ontable" not in names
    # it was a candidate and scored as a failure: the demonstrations' wipes cannot be replayed
    scored = {k: v for s in res.curve for k, v in s.candidates.items()} | res.last_round
    assert scored["not-any-toy-q-ontable"] >= SelectionConfig().score.fail_penalty


def test_given_goal_predicates_offer_their_forall_not_forms(setting) -> None:
    env, ds, demos, cands = setting
    goal = [p for p in env.given_predicates if p.kind is not PredicateKind.STATIC]
    forall_not = {p.name: {f.name for f in derived_forms(p) if f.form == "forall-not"} for p in goal}
    everything = Selector("tc", ds.types, ds.controllers, demos, env.given_predicates, cands,
                          SelectionConfig(max_selected=1, given_forms_reversible_only=False)).run()
    first = set(everything.curve[0].candidates)
    # "nothing stands in this relation to x" for every argument of every goal predicate ...
    want = set().union(*forall_not.values())
    assert want and want <= first
    # ... and no other form of them (their other forms mostly restate the demonstrations' order)
    assert not any(f.name in first for p in goal for f in derived_forms(p) if f.form != "forall-not")
    off = Selector("tc", ds.types, ds.controllers, demos, env.given_predicates, cands,
                   SelectionConfig(max_selected=1, given_forms=())).run()
    assert set(off.curve[0].candidates) == first - want
    # by default only of the goal predicates the demonstrations make false again: the towel leaves
    # the box (pick-towel-from-box), while no toy ever leaves it and the table never gets dirty again
    default = set(Selector("tc", ds.types, ds.controllers, demos, env.given_predicates, cands,
                           SelectionConfig(max_selected=1)).run().curve[0].candidates)
    assert default & want == forall_not["towel-in-box"]


def test_operators_read_the_absence_of_a_learned_predicate(setting) -> None:
    """Derived-aware: "the hand holds nothing" before every pick becomes (not (q-held ?r ?t)) — over
    the operator's own arguments only; the ablation keeps positive preconditions."""
    from unipred_pddl.logic import Not

    env, ds, demos, cands = setting
    by = {c.name: c for c in cands}
    aware = assemble("tc", ds.types, ds.controllers, demos, env.given_predicates,
                     [by["q-held"], by["q-ontable"]], [], True)
    pick = _ops(aware)["pick-toy-from-table"]
    negated = {(n.body.predicate.name, *(t.name for t in n.body.terms))
               for n in pick.precondition.parts if isinstance(n, Not)}
    assert ("q-held", "?r", "?t") in negated  # the toy about to be picked is not held yet
    assert not any(a[0] == "q-ontable" for a in negated)  # it lies on the table before every pick
    place = _ops(aware)["place-toy-in-box"]
    assert not any(isinstance(n, Not) and n.body.predicate.name == "q-held"
                   for n in getattr(place.precondition, "parts", ()))  # held before every place
    ablation = assemble("tc", ds.types, ds.controllers, demos, env.given_predicates,
                        [by["q-held"], by["q-ontable"]], [], False)
    assert not any(isinstance(n, Not) for op in ablation.domain.operators
                   for n in getattr(op.precondition, "parts", ()))


def test_one_misgrounded_state_does_not_drop_a_precondition_below_full_support(setting) -> None:
    import copy

    from unipred_pddl.learning.operators import learn_operators

    env, ds, demos, cands = setting
    by = {c.name: c for c in cands}
    noisy = copy.copy(demos)
    noisy.atoms = dict(demos.atoms)
    free = [list(traj) for traj in demos.atoms["q-free"]]
    # the classifier misses "hand free" in the state before the first demonstration's first pick
    ti, t = next((i, k) for i, task in enumerate(demos.tasks) for k, (c, _) in enumerate(task.steps)
                 if c == "pick-toy-from-table")
    assert free[ti][t]
    free[ti][t] = frozenset()
    noisy.atoms["q-free"] = free
    names = [p.name for p in env.given_predicates] + ["q-free", "q-held"]
    hyps = {n: by[n].hypothesis for n in ("q-free", "q-held")}
    data = [p.name for p in env.given_predicates if p.kind is not PredicateKind.STATIC]

    def pick_pre(support: float) -> set:
        ops = {o.name: o for o in learn_operators(ds.controllers, noisy, names, hyps, data, support)}
        return _atoms(ops["pick-toy-from-table"].precondition)

    picks = sum(c == "pick-toy-from-table" for task in demos.tasks for c, _ in task.steps)
    assert ("q-free", "?r") not in pick_pre(1.0)  # the plain intersection rule loses it
    assert ("q-free", "?r") in pick_pre(1.0 - 1.5 / picks)
    assert ("q-held", "?r", "?t") not in pick_pre(1.0 - 1.5 / picks)  # never true before a pick


def test_given_predicates_a_controller_changes_directly_are_never_defined(setting) -> None:
    """Every given predicate of Table Clean has plain effects that explain each demonstrated change
    (wipe-table makes ``clean``, place-toy-in-box ``in-box``), so none is defined by a form."""
    env, ds, demos, cands = setting
    sel = Selector("tc", ds.types, ds.controllers, demos, env.given_predicates, cands)
    assert sel.definitions([c.name for c in cands]) == []


def test_a_defined_given_predicate_is_an_axiom_without_effects(setting) -> None:
    """Forced here (selection would not define ``clean``): the definition replaces the plain
    effect of wipe-table, since PDDL allows no derived predicate in an effect."""
    env, ds, demos, cands = setting
    by = {c.name: c for c in cands}
    clean = next(p for p in env.given_predicates if p.name == "clean")
    d = derived_form(by["q-ontable"].predicate, "forall-not", 0).defining(clean)
    assert d.defines == "clean" and d.predicate.parameters == clean.parameters
    m = assemble("tc", ds.types, ds.controllers, demos, env.given_predicates, [by["q-ontable"]], [], True,
                 definitions=[d])
    assert [ax.predicate.name for ax in m.domain.axioms] == ["clean"]
    assert {p.name: p.kind for p in m.domain.predicates}["clean"] is PredicateKind.DERIVED
    assert "clean" not in {a.predicate.name for e in _ops(m)["wipe-table"].effects for a in (*e.add, *e.delete)}
    plain = assemble("tc", ds.types, ds.controllers, demos, env.given_predicates, [by["q-ontable"]], [], True)
    assert "clean" in {a.predicate.name for e in _ops(plain)["wipe-table"].effects for a in e.add}


def test_a_step_that_lowers_j_by_less_than_the_margin_is_not_taken(setting) -> None:
    env, ds, demos, cands = setting
    base = SelectionConfig(derived_aware=True, given_forms=(), min_gain=0.0)
    full = Selector("tc", ds.types, ds.controllers, demos, env.given_predicates, cands, base).run()
    gains = [a.J - b.J for a, b in itertools.pairwise(full.curve)]
    assert len(gains) >= 2
    # a margin just above the smallest gain stops hill climbing right before that step
    k = min(range(len(gains)), key=gains.__getitem__)
    cut = Selector("tc", ds.types, ds.controllers, demos, env.given_predicates, cands,
                   replace(base, min_gain=gains[k] + 1e-9)).run()
    assert [s.added for s in cut.curve] == [s.added for s in full.curve[:k + 1]]
    assert "by" in cut.stopped_because and cut.J == full.curve[k].J
