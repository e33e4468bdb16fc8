"""Probes (``Dataset.probes``): controller tries recorded whatever they did, and the one thing
learning reads them for, dropping a precondition that tries which had the operator's effects show
unneeded. A small lamp world: ``switch-on(r, l)`` lights a plugged lamp (plugged is needed); the
demonstrator only ever switches with the robot standing at the wall (true before every
demonstrated use, not needed)."""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from unipred_pddl.data import Action, ControllerSpec, Dataset, State, Trajectory, load_dataset, validate_dataset
from unipred_pddl.data.dataset import DatasetFormatError
from unipred_pddl.data.validate import DatasetValidationError, dataset_hash
from unipred_pddl.learning.effects import ControllerEffect, EffectHypothesis, EffectKind
from unipred_pddl.learning.operators import AbstractDemos, classifier_grounder, learn_operators
from unipred_pddl.logic import And, Atom, Formula, Not, Object, Predicate, PredicateKind, Type, TypeHierarchy, Variable

ROBOT = Type("robot", ("object",), ("at_wall",))
LAMP = Type("lamp", ("object",), ("lit", "plugged"))
TYPES = (ROBOT, LAMP)
FN = {t.name: t.feature_names for t in TYPES}
SWITCH = ControllerSpec("switch-on", ("robot", "lamp"))
WALK = ControllerSpec("walk", ("robot",))
CONTROLLERS = (SWITCH, WALK)
LIT_HYP = EffectHypothesis(("lamp",), (ControllerEffect("switch-on", EffectKind.ADD, (1,)),))
R, L0, L1 = Object("r", ("robot",)), Object("l0", ("lamp",)), Object("l1", ("lamp",))
OBJS = (R, L0, L1)

LIT = Predicate("lit", (Variable("?l", ("lamp",)),))
PLUGGED = Predicate("plugged", (Variable("?l", ("lamp",)),), PredicateKind.STATIC)
AT_WALL = Predicate("at-wall", (Variable("?r", ("robot",)),))


def _state(at_wall: float, lamps: dict[str, tuple[float, float]]) -> State:
    return State(OBJS, {"r": np.array([at_wall], np.float32),
                        **{n: np.array(v, np.float32) for n, v in lamps.items()}}, FN)


def _switch(state: State, lamp: str) -> State:
    """The world's switch: lights the lamp if it is plugged, wherever the robot stands."""
    vals = {o.name: state.features[o.name].copy() for o in OBJS}
    if vals[lamp][1] > 0.5:
        vals[lamp][0] = 1.0
    return State(OBJS, vals, FN)


def lamp_world(n_traj: int = 4, probes: Sequence[tuple[float, str, float] | tuple[float, str, float, bool]] = ()
               ) -> Dataset:
    """Demonstrations: walk to the wall, switch on both (plugged) lamps. ``probes``: (robot at the
    wall?, lamp, is it plugged?[, did the switch jam?]) tries of switch-on from a state with both
    lamps off."""
    trajs = []
    for _ in range(n_traj):
        s0 = _state(0.0, {"l0": (0.0, 1.0), "l1": (0.0, 1.0)})
        s1 = _state(1.0, {"l0": (0.0, 1.0), "l1": (0.0, 1.0)})
        s2 = _switch(s1, "l0")
        s3 = _switch(s2, "l1")
        trajs.append(Trajectory(OBJS, (s0, s1, s2, s3), (Action("walk", ("r",)), Action("switch-on", ("r", "l0")),
                                                         Action("switch-on", ("r", "l1"))), ()))
    tries = []
    for wall, lamp, plugged, *jammed in probes:
        other = "l1" if lamp == "l0" else "l0"
        s = _state(wall, {lamp: (0.0, plugged), other: (0.0, 1.0)})
        after = s if jammed and jammed[0] else _switch(s, lamp)
        tries.append(Trajectory(OBJS, (s, after), (Action("switch-on", ("r", lamp)),), ()))
    return Dataset("lamps", TYPES, trajs, CONTROLLERS, probes=tries)


def _switch_precondition(ds: Dataset, evidence: int, share: float = 0.5) -> frozenset[Formula]:
    demos = AbstractDemos(ds, TypeHierarchy(TYPES), ())
    demos.add_grounded(LIT, classifier_grounder(LIT, lambda s, o: s.get(o[0], "lit") > 0.5))
    demos.add_grounded(PLUGGED, classifier_grounder(PLUGGED, lambda s, o: s.get(o[0], "plugged") > 0.5))
    demos.add_grounded(AT_WALL, classifier_grounder(AT_WALL, lambda s, o: s.get(o[0], "at_wall") > 0.5))
    ops = learn_operators(CONTROLLERS, demos, ["lit", "plugged", "at-wall"], {"lit": LIT_HYP},
                          probe_evidence=evidence, negated=["lit"], probe_share=share)
    op = next(o for o in ops if o.name == "switch-on")
    pre = op.precondition
    return frozenset(pre.parts if isinstance(pre, And) else (pre,))


def _names(pre: frozenset[Formula]) -> set[str]:
    out = set()
    for p in pre:
        if isinstance(p, Not):
            assert isinstance(p.body, Atom)
            out.add(f"not {p.body.predicate.name}")
        else:
            assert isinstance(p, Atom)
            out.add(p.predicate.name)
    return out


def test_without_probes_every_always_true_atom_is_a_precondition() -> None:
    assert _names(_switch_precondition(lamp_world(), 2)) == {"plugged", "at-wall", "not lit"}


def test_two_tries_that_worked_away_from_the_wall_drop_the_unneeded_precondition() -> None:
    ds = lamp_world(probes=[(0.0, "l0", 1.0), (0.0, "l1", 1.0)])
    assert _names(_switch_precondition(ds, 2)) == {"plugged", "not lit"}
    # one try is not enough evidence at 2, and 0 ignores the probes
    one = lamp_world(probes=[(0.0, "l0", 1.0)])
    assert "at-wall" in _names(_switch_precondition(one, 2))
    assert "at-wall" in _names(_switch_precondition(ds, 0))
    assert _names(_switch_precondition(one, 1)) == {"plugged", "not lit"}
    # a try that jammed away from the wall is no evidence either way
    jammed = lamp_world(probes=[(0.0, "l0", 1.0), (0.0, "l1", 1.0, True)])
    assert "at-wall" in _names(_switch_precondition(jammed, 2))


def test_a_precondition_false_before_few_of_the_tries_that_worked_stays() -> None:
    # 2 of the 5 tries that worked were away from the wall: under half, so "at the wall" may be
    # a misread that the classifier makes on the states tries reach
    at_wall = [(1.0, "l0", 1.0), (1.0, "l1", 1.0), (1.0, "l0", 1.0)]
    ds = lamp_world(probes=[*at_wall, (0.0, "l0", 1.0), (0.0, "l1", 1.0)])
    assert "at-wall" in _names(_switch_precondition(ds, 2))
    assert "at-wall" not in _names(_switch_precondition(ds, 2, share=0.4))


def test_tries_without_the_effect_drop_nothing_so_a_needed_precondition_stays() -> None:
    # unplugged tries fail (nothing lights up): they say nothing against "plugged" or "at the wall"
    ds = lamp_world(probes=[(0.0, "l0", 0.0), (0.0, "l1", 0.0), (1.0, "l0", 0.0), (1.0, "l1", 0.0)])
    assert _names(_switch_precondition(ds, 1)) == {"plugged", "at-wall", "not lit"}


def test_a_try_on_a_lamp_already_lit_is_no_evidence() -> None:
    # the effect holds after it but changed nothing: it did not show that switch-on works there
    s = _state(0.0, {"l0": (1.0, 1.0), "l1": (0.0, 1.0)})
    ds = lamp_world()
    ds.probes = [Trajectory(OBJS, (s, _switch(s, "l0")), (Action("switch-on", ("r", "l0")),), ())] * 3
    assert "at-wall" in _names(_switch_precondition(ds, 1))


def test_probes_round_trip_through_the_dataset_folder_and_its_hash(tmp_path: Path) -> None:
    plain, probed = lamp_world(), lamp_world(probes=[(0.0, "l0", 1.0), (1.0, "l1", 0.0)])
    plain.save(tmp_path / "plain")
    probed.save(tmp_path / "probed")
    back = load_dataset(tmp_path / "probed")
    assert len(back.probes) == 2 and [len(p.states) for p in back.probes] == [2, 2]
    assert back.probes[1].actions[0] == Action("switch-on", ("r", "l1"))
    assert np.array_equal(back.probes[0].states[1].features["l0"], [1.0, 1.0])
    assert load_dataset(tmp_path / "plain").probes == []
    check = validate_dataset(tmp_path / "probed")
    assert check.probes == 2 and check.hash == dataset_hash(tmp_path / "probed")
    assert check.hash != dataset_hash(tmp_path / "plain")
    # the demonstrations alone hash as they did before probes existed
    assert validate_dataset(tmp_path / "plain").hash == dataset_hash(tmp_path / "plain")


def test_a_broken_probe_is_named_with_its_file(tmp_path: Path) -> None:
    lamp_world(probes=[(0.0, "l0", 1.0)]).save(tmp_path / "ds")
    (tmp_path / "ds" / "probes" / "traj_00000.npz").write_bytes(b"")
    with pytest.raises(DatasetValidationError, match=r"probes/traj_00000\.npz.*empty file"):
        validate_dataset(tmp_path / "ds")
    manifest = tmp_path / "ds" / "manifest.json"
    manifest.write_text(manifest.read_text().replace('"probes": "probes"', '"probes": "../elsewhere"'))
    with pytest.raises(DatasetFormatError, match="field 'probes': expected the name of a sub-folder"):
        load_dataset(tmp_path / "ds")
    with pytest.raises(DatasetValidationError, match="field 'probes'"):
        validate_dataset(tmp_path / "ds")


def test_the_oracle_records_probes_beside_the_same_demonstrations() -> None:
    from envs2d.oracle import collect_demos
    from envs2d.registry import make_env

    env = make_env("table_clean")
    plain, _ = collect_demos(env, "train", 3, seed=5)
    probed, info = collect_demos(env, "train", 3, seed=5, probes=4)
    assert info["probes"] == 12 == len(probed.probes) and plain.probes == []
    for a, b in zip(plain.trajectories, probed.trajectories, strict=True):
        assert a.actions == b.actions
        assert all(np.array_equal(a.states[-1].features[n], b.states[-1].features[n]) for n in a.states[-1].features)
    specs = {c.name: c for c in env.controllers}
    for p in probed.probes:
        (act,) = p.actions
        assert len(p.states) == 2 and p.goal == () and len(set(act.objects)) == len(act.objects)
        assert specs[act.controller].params.contains(act.params)
        assert p.meta["demonstration"] in range(3)
    # what the tries did is the simulator's: some of them change the world, some do nothing
    changed = [any(not np.array_equal(p.states[0].features[n], p.states[1].features[n]) for n in p.states[0].features)
               for p in probed.probes]
    assert any(changed) and not all(changed)


def test_the_pipeline_asks_the_demo_source_for_probes_and_the_operators_read_them(tmp_path: Path) -> None:
    from tc_pool import learned_pool

    from envs2d.oracle import demo_source
    from envs2d.registry import make_env
    from unipred_pddl.learning.config import DataConfig, LearnConfig
    from unipred_pddl.learning.pipeline import ground_demos, run_pipeline
    from unipred_pddl.learning.samplers import SamplerConfig

    env = make_env("table_clean")
    asked: list[int] = []
    source = demo_source(env)

    def demos(split: str, n: int, seed: int, probes: int = 0) -> tuple[Dataset, dict[str, object]]:
        asked.append(probes)
        return source(split, n, seed, probes=probes)

    def invent(*_: object) -> tuple[list, dict[str, int]]:
        return learned_pool(), {"classifier_trainings": 0}

    models = {}
    for k in (0, 10):
        cfg = LearnConfig(seed=0, data=DataConfig(domain="table_clean", demos=12, probes=k),
                          samplers=SamplerConfig(epochs=5))
        models[k] = run_pipeline(tmp_path / f"run{k}", cfg, env.given_domain(), demos, invent=invent)
    assert asked == [0, 10]
    stage = json.loads((tmp_path / "run10" / "stages" / "data.json").read_text())
    probed = load_dataset(tmp_path / "run10" / "data")
    assert stage["probes"] == 120 == len(probed.probes)
    # every predicate is grounded on both states of every probe
    given = env.given_domain()
    demos_ = ground_demos(probed, given, learned_pool())
    assert set(demos_.probe_atoms) == set(demos_.atoms)
    assert all(len(v) == 120 and all(len(pair) == 2 for pair in v) for v in demos_.probe_atoms.values())
    # selection never reads the probes; the final operators can only lose preconditions to them
    selected = [json.loads((tmp_path / f"run{k}" / "stages" / "selection.json").read_text()) for k in (0, 10)]
    assert selected[0]["basic"] == selected[1]["basic"] and selected[0]["derived"] == selected[1]["derived"]
    for op0 in models[0].domain.operators:
        op1 = models[10].domain.operator(op0.name)
        assert op0.effects == op1.effects
        pre0, pre1 = (set(o.precondition.parts) if isinstance(o.precondition, And) else {o.precondition}
                      for o in (op0, op1))
        assert pre1 <= pre0


def test_probes_in_walks_start_where_the_last_try_left() -> None:
    from envs2d.oracle import collect_demos
    from envs2d.registry import make_env
    from unipred_pddl.learning.config import ConfigError, DataConfig

    env = make_env("table_clean")
    single, _ = collect_demos(env, "train", 2, seed=3, probes=6)
    walked, _ = collect_demos(env, "train", 2, seed=3, probes=6, probe_walk=3)
    assert [p.meta["step"] for p in walked.probes] == [0, 1, 2] * 4
    for a, b in itertools.pairwise(walked.probes):
        if b.meta["step"]:
            assert b.meta["state"] == a.meta["state"] and b.meta["demonstration"] == a.meta["demonstration"]
            assert all(np.array_equal(b.states[0].features[n], a.states[1].features[n]) for n in a.states[1].features)
    # walks of one are the independent tries, draw for draw
    assert [p.actions for p in single.probes] == [p.actions for p in collect_demos(
        env, "train", 2, seed=3, probes=6, probe_walk=1)[0].probes]
    with pytest.raises(ConfigError, match="probe_walk"):
        DataConfig(probes=4, probe_walk=0)
    with pytest.raises(ConfigError, match="brings its own"):
        DataConfig(data="somewhere", probes=4)
