"""The offline proposer: sequence-consistent candidates, the screen, loss feedback, purity, and
fewer trainings than ``enumerate`` for the same accepted predicates (toy world)."""

from __future__ import annotations

import time

import pytest
import torch
from toyworld import make_dataset

from unipred_pddl.learning.classifiers import TrainConfig
from unipred_pddl.learning.effects import ControllerEffect, EffectHypothesis, EffectKind
from unipred_pddl.learning.invention import InventionConfig, invent_predicates, make_proposer
from unipred_pddl.learning.proposers import History, HistoryEntry, build_context
from unipred_pddl.learning.proposers.enumerate import EnumerateProposer
from unipred_pddl.learning.proposers.offline import OfflineConfig, OfflineProposer

A, D = EffectKind.ADD, EffectKind.DELETE
HELD = EffectHypothesis(("ball",), (ControllerEffect("pick", A, (1,)), ControllerEffect("place", D, (1,))))
HOLDING = EffectHypothesis(("ball", "robot"),
                           (ControllerEffect("pick", A, (1, 0)), ControllerEffect("place", D, (1, 0))))
BUSY = EffectHypothesis(("robot",), (ControllerEffect("pick", A, (0,)), ControllerEffect("place", D, (0,))))


def effects(h: EffectHypothesis) -> frozenset:
    return frozenset((e.controller, int(e.kind), e.arg_map) for e in h.effects)


@pytest.fixture(scope="module")
def ctx():
    return build_context(make_dataset(n_traj=16))


def test_candidates_are_sequence_consistent_and_ranked(ctx) -> None:
    cands = OfflineProposer(OfflineConfig(keep_negations=False)).candidates(ctx)
    got = [effects(c.hypothesis) for c in cands]
    assert effects(HELD) in got and effects(BUSY) in got
    assert got.index(effects(HELD)) < 4 and cands[got.index(effects(HELD))].screen == 0.0
    for c in cands:
        # move never toggles anything: the robot moves again and again, two adds in a row
        assert all(e.controller != "move" for e in c.hypothesis.effects), c.hypothesis.describe()
        # one of psi / not psi is kept: the form with more adds
        assert sum(e.kind is A for e in c.hypothesis.effects) >= sum(e.kind is D for e in c.hypothesis.effects)
    # holding(r, b) says nothing held(b) does not (one robot): only one is kept, the one without
    # the robot, which moves under pick and place (its derived forms would be about the robot)
    def has_holding(cs) -> bool:
        return any(c.hypothesis.types == ("ball", "robot") and effects(c.hypothesis) == effects(HOLDING) for c in cs)

    assert not has_holding(cands)
    keep_all = OfflineProposer(OfflineConfig(merge_equivalent=False, keep_negations=False)).candidates(ctx)
    assert len(keep_all) > len(cands)
    both = OfflineProposer().candidates(ctx)  # the default keeps psi and not psi (selection may prefer either)
    assert effects(HELD.negated()) in [effects(c.hypothesis) for c in both] and len(both) == 2 * len(cands)


def test_propose_is_pure_and_uses_loss_feedback(ctx) -> None:
    p = OfflineProposer(OfflineConfig(chunk=1, max_tier=100))
    first = p.propose(ctx, History())
    assert first == OfflineProposer(OfflineConfig(chunk=1, max_tier=100)).propose(ctx, History())
    assert len({h.types for h in first}) == len({c.hypothesis.types for c in p.candidates(ctx)})
    # everything rejected: every signature closes after its first chunk
    hist = History([HistoryEntry(h, 0.5, 10.0, False) for h in first])
    assert p.propose(ctx, hist) == [] and "closed" in p.stop_reason
    # the last of a signature's chunk accepted: that signature continues with its next chunk
    sig = first[0].types
    chunk = [h for h in first if h.types == sig]
    rest = [c.hypothesis for c in p.candidates(ctx) if c.hypothesis.types == sig][len(chunk):]
    hist2 = History([HistoryEntry(h, 0.001 if h == chunk[-1] else 0.5, 90.0, h == chunk[-1]) for h in first])
    nxt = p.propose(ctx, hist2)
    assert rest and [h for h in nxt if h.types == sig] == rest[:2]  # chunks grow: 1, then 2


def test_needs_fewer_trainings_than_enumerate_for_the_same_predicates() -> None:
    torch.set_num_threads(1)
    ds = make_dataset(n_traj=16)
    cfg = InventionConfig(accept_threshold=0.02, train=TrainConfig(epochs=40, seed=0))
    t0 = time.perf_counter()
    off = invent_predicates(ds, make_proposer("offline"), (), cfg)
    t_off = time.perf_counter() - t0
    enum = invent_predicates(ds, EnumerateProposer(), (), cfg)
    n_off, n_enum = off.metrics["classifier_trainings"], enum.metrics["classifier_trainings"]
    assert n_off * 2 <= n_enum, (n_off, n_enum)
    assert t_off < enum.metrics["tau_predinv_s"]

    def canon(pool) -> set:
        # up to negation and the robot argument (one robot): what the predicates say about the data
        out = set()
        for e in pool.entries:
            h = e.hypothesis
            f = {(x.controller, int(x.kind)) for x in h.effects}
            out.add(min(frozenset(f), frozenset((c, -k) for c, k in f), key=sorted))
        return out

    assert canon(off) and canon(off) <= canon(enum)
    assert {("pick", 1), ("place", -1)} in {frozenset(x) for x in canon(off)} or \
        {("pick", -1), ("place", 1)} in {frozenset(x) for x in canon(off)}


def test_candidates_far_down_the_screen_are_never_trained(ctx) -> None:
    p = OfflineProposer(OfflineConfig(chunk=8))
    far = [c.hypothesis for c in p.candidates(ctx) if c.tier > 1]
    assert far  # the add-only hypotheses: their labels are not a function of the observations
    assert not set(h.key for h in p.propose(ctx, History())) & {h.key for h in far}


def test_of_equivalent_relations_the_one_to_the_object_the_controller_leaves_alone_is_kept() -> None:
    from tc_pool import mixed_demos

    env, ds = mixed_demos(6, seed=0)
    cands = OfflineProposer(OfflineConfig(keep_negations=False)).candidates(build_context(ds, env.given_predicates))
    # "the toy is on the table": pick-toy-from-table(r, t, tab) deletes it and nothing adds it; over
    # (toy, table) or (robot, toy) the events fall on atoms alike, but the robot moves while the
    # table stays where it is, so only (table, toy) is kept
    picked = [c.hypothesis for c in cands
              if {(e.controller, e.kind) for e in c.hypothesis.effects} == {("pick-toy-from-table", A)}]
    assert picked and {h.types for h in picked} == {("table", "toy")}, [h.describe() for h in picked]


def test_an_argument_a_given_static_predicate_pins_is_left_out() -> None:
    from envs2d.oracle import collect_demos
    from envs2d.registry import make_env

    env = make_env("satellites")
    ds, _ = collect_demos(env, "train", 12, 0)

    def calibrated(ctx) -> set:
        return {c.hypothesis.types for c in OfflineProposer().candidates(ctx)
                if {(e.controller, e.kind) for e in c.hypothesis.effects} == {("calibrate", A)}}

    # calibrate(s, t) marks s calibrated, always with t = s's calibration target: the static
    # calibration-target(s, t) pins t, so the satellite-only predicate is kept ...
    with_static = build_context(ds, env.given_predicates, env.classifiers())
    assert with_static.static_atoms and calibrated(with_static) == {("satellite",)}
    # ... while without the static atoms the relation to the unchanged target is kept
    assert calibrated(build_context(ds, env.given_predicates)) == {("satellite", "target")}


def test_a_relation_to_an_object_seen_changing_only_in_its_crop_is_kept() -> None:
    """Putting an item into a box changes the box's crop, not the box: the item-box relation
    ("in the left region") stays a candidate beside "something was put left into this box"."""
    from envs2d import make_env
    from envs2d.oracle import collect_demos

    env = make_env("packing")
    ds, _ = collect_demos(env, "train", 12, 0)
    ctx = build_context(ds, env.given_predicates)
    st = ctx.stats.controllers["place-left"]
    assert st.change_fraction[(2,)] == 1.0 and st.acted_fraction[(2,)] == 0.0 and st.acted_fraction[(1,)] == 1.0
    keys = {(c.hypothesis.types, tuple((e.controller, e.kind, e.arg_map) for e in c.hypothesis.effects))
            for c in OfflineProposer().candidates(ctx)}
    assert (("box", "item"), (("place-left", EffectKind.ADD, (2, 1)),)) in keys
