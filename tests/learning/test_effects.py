"""Effect hypotheses, grounding indices and ground effect vectors on the toy holding world."""

from __future__ import annotations

import numpy as np
import pytest
from toyworld import CONTROLLERS, make_dataset

from unipred_pddl.learning import (
    ControllerEffect,
    DatasetIndex,
    EffectHypothesis,
    EffectKind,
    History,
    HistoryEntry,
    arg_maps,
    build_context,
    check_hypothesis,
    ground_effect_vectors,
)
from unipred_pddl.logic import PredicateKind, TypeHierarchy

ADD, DEL = EffectKind.ADD, EffectKind.DELETE
HOLDING = EffectHypothesis(("robot", "ball"), (ControllerEffect("pick", ADD, (0, 1)),
                                               ControllerEffect("place", DEL, (0, 1))))


def test_hypothesis_rules_follow_the_footnote() -> None:
    with pytest.raises(ValueError, match="at most once"):
        EffectHypothesis(("ball",), (ControllerEffect("pick", ADD, (1,)), ControllerEffect("pick", DEL, (1,))))
    with pytest.raises(ValueError, match="parameters"):
        EffectHypothesis(("ball",), (ControllerEffect("pick", ADD, (0, 1)),))
    with pytest.raises(ValueError, match="distinct"):
        ControllerEffect("pick", ADD, (1, 1))
    with pytest.raises(ValueError, match="scope"):
        EffectHypothesis(("ball",), (ControllerEffect("pick", ADD, (1,)),), scope=("place",))
    hier = TypeHierarchy([t for t in make_dataset(1).types])
    check_hypothesis(HOLDING, CONTROLLERS, hier)
    bad = EffectHypothesis(("ball", "robot"), (ControllerEffect("pick", ADD, (0, 1)),))
    with pytest.raises(ValueError, match="maps to"):
        check_hypothesis(bad, CONTROLLERS, hier)
    assert arg_maps(("robot", "ball"), CONTROLLERS[0], hier) == [(0, 1)]
    assert arg_maps(("ball",), CONTROLLERS[2], hier) == []


def test_json_roundtrip_vector_negation_canonical() -> None:
    h = EffectHypothesis.from_json(HOLDING.to_json())
    assert h == HOLDING and h.key == HOLDING.key
    assert HOLDING.vector(("pick", "place", "move")) == (1, -1, 0)
    assert HOLDING.negated().vector(("pick", "place", "move")) == (-1, 1, 0)
    swapped = HOLDING.permuted((1, 0))
    assert swapped.types == ("ball", "robot") and swapped.canonical() == HOLDING.canonical()
    p = HOLDING.predicate()
    assert p.kind is PredicateKind.BASIC and p.arity == 2 and p.name == HOLDING.default_name()
    entry = HistoryEntry(HOLDING, 0.001, 97.0, True, 0.002, 3, "holding")
    assert History.from_json(History([entry]).to_json()).entries == (entry,)


def test_ground_effect_vectors_match_a_direct_loop() -> None:
    ds = make_dataset(n_traj=3, n_balls=3, steps=8, seed=1)
    index = DatasetIndex(ds)
    g = index.groundings(("robot", "ball"))
    assert g.rows == ds.num_transitions * 3  # one robot, three balls
    per = ground_effect_vectors(index, HOLDING)
    n = 0
    for tr in ds.trajectories:
        balls = [o.name for o in tr.objects if o.type == "ball"]
        for _, a, _ in tr.transitions():
            want = np.zeros(3, np.int8)
            if a.controller in ("pick", "place"):
                want[balls.index(a.objects[1])] = 1 if a.controller == "pick" else -1
            assert per[n].tolist() == want.tolist()
            n += 1
    # table rows point at the right objects in the right states
    tr0 = ds.trajectories[0]
    tab = index.tables["ball"]
    for r in range(6):
        step = int(index.step[g.transition[r]])
        name = index.obj_name[g.objects[r, 1]]
        assert np.array_equal(tab.features[g.before[r, 1]], tr0.states[step].features[name])
        assert np.array_equal(tab.features[g.after[r, 1]], tr0.states[step + 1].features[name])


def test_groundings_use_distinct_objects_and_scope_masks() -> None:
    ds = make_dataset(n_traj=2, n_balls=3, steps=4)
    index = DatasetIndex(ds)
    g = index.groundings(("ball", "ball"))
    assert g.rows == ds.num_transitions * 6
    assert np.all(g.objects[:, 0] != g.objects[:, 1])
    part = HOLDING.with_scope(("pick", "place"))
    mask = index.scope_mask(part)
    assert mask.tolist() == (index.ctrl != index.controller_id("move")).tolist()
    tr, va = index.split(0.5, seed=0)
    assert len(set(index.traj[tr]) & set(index.traj[va])) == 0 and len(tr) + len(va) == ds.num_transitions


def test_context_statistics_come_from_data() -> None:
    ds = make_dataset(n_traj=4)
    ctx = build_context(ds)
    move = ctx.stats.controllers["move"]
    assert move.changes((0,))  # the robot moves
    pick = ctx.stats.controllers["pick"]
    assert pick.changes((1,)) and pick.change_fraction[(0, 1)] == 1.0
    assert ctx.stats.transitions == ds.num_transitions


def test_importing_the_learning_package_does_not_load_torch() -> None:
    import subprocess
    import sys

    code = ("import sys, unipred_pddl.learning as L; "
            "from unipred_pddl.learning import EffectHypothesis, DatasetIndex, build_context; "
            "assert 'torch' not in sys.modules, 'torch imported'; "
            "L.EnumerateProposer; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_every_advertised_name_resolves() -> None:
    import unipred_pddl.learning as learning

    for name in learning.__all__:
        assert getattr(learning, name) is not None, name
