"""Exclusive adds (the functional-predicate pattern ``sees(s, t)`` / ``at(robot, loc)``): the effect
type, ground effect vectors, the operator's forall-delete and its PDDL (built-in planner, Fast
Downward, VAL), the proposers and the LLM extraction — on a small "looking" world where a robot
looks at one ball at a time."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import torch

from unipred_pddl.data import Action, ControllerSpec, Dataset, State, Trajectory
from unipred_pddl.learning.classifiers import TrainConfig, Trainer, train_hypotheses
from unipred_pddl.learning.domain_builder import build_domain
from unipred_pddl.learning.effects import FALSE_AFTER, ControllerEffect, EffectHypothesis, EffectKind
from unipred_pddl.learning.grounding_index import DatasetIndex, ground_effect_vectors
from unipred_pddl.learning.invention import InventionConfig, invent_predicates
from unipred_pddl.learning.operators import AbstractDemos, classifier_grounder, learn_operators
from unipred_pddl.learning.proposers import History, build_context
from unipred_pddl.learning.proposers.enumerate import EnumerateConfig, EnumerateProposer
from unipred_pddl.learning.proposers.offline import OfflineConfig, OfflineProposer
from unipred_pddl.logic import (
    And,
    GroundAtom,
    Not,
    Object,
    Predicate,
    PredicateKind,
    Problem,
    Type,
    TypeHierarchy,
    Variable,
)

A, D = EffectKind.ADD, EffectKind.DELETE
ROBOT = Type("robot", ("object",), ("x", "busy"))
BALL = Type("ball", ("object",), ("x", "poked"))
TYPES = (ROBOT, BALL)
FN = {t.name: t.feature_names for t in TYPES}
CONTROLLERS = (ControllerSpec("look", ("robot", "ball")), ControllerSpec("poke", ("robot", "ball")))
LOOKING = EffectHypothesis(("robot", "ball"), (ControllerEffect("look", A, (0, 1), exclusive=1),))
PLAIN = EffectHypothesis(("robot", "ball"), (ControllerEffect("look", A, (0, 1)),))


def _state(objs: tuple[Object, ...], vals: dict[str, list[float]]) -> State:
    return State(objs, {k: np.asarray(v, np.float32) for k, v in vals.items()}, FN)


def looking_world(n_traj: int = 32, n_balls: int = 3, steps: int = 10, seed: int = 0) -> Dataset:
    """``look(r, b)`` turns the robot to ball b (its x becomes b's x); ``poke(r, b)`` marks the ball
    the robot looks at. The robot looks at another ball each time, and comes back to earlier ones."""
    rng = np.random.default_rng(seed)
    trajs = []
    for _ in range(n_traj):
        robot = Object("r", ("robot",))
        balls = tuple(Object(f"b{i}", ("ball",)) for i in range(n_balls))
        objs = (robot, *balls)
        xs = rng.permutation(np.linspace(0.1, 0.9, n_balls)) + rng.uniform(-0.05, 0.05)
        vals = {"r": [float(rng.uniform(0.0, 1.0)), 0.0],
                **{b.name: [float(x), 0.0] for b, x in zip(balls, xs, strict=True)}}
        states, actions = [_state(objs, vals)], []
        seen: str | None = None
        for _ in range(steps):
            if seen is not None and rng.random() < 0.3 and vals[seen][1] < 0.5:
                a = Action("poke", ("r", seen))
                vals[seen] = [vals[seen][0], 1.0]
            else:
                b = str(rng.choice([x.name for x in balls if x.name != seen]))
                a = Action("look", ("r", b))
                vals["r"] = [vals[b][0], 0.0]
                seen = b
            actions.append(a)
            states.append(_state(objs, {k: list(v) for k, v in vals.items()}))
        trajs.append(Trajectory(objs, tuple(states), tuple(actions), ()))
    return Dataset("looking", TYPES, trajs, CONTROLLERS)


def truth_looking(state: State, objs: tuple[Object, ...]) -> bool:
    return abs(state.get(objs[0], "x") - state.get(objs[1], "x")) < 1e-6


# -- the effect type ---------------------------------------------------------------------------------

def test_exclusive_effect_rules_json_and_parameter_orders() -> None:
    with pytest.raises(ValueError, match="only an add"):
        ControllerEffect("look", D, (0, 1), exclusive=1)
    with pytest.raises(ValueError, match="not a parameter position"):
        ControllerEffect("look", A, (0, 1), exclusive=2)
    with pytest.raises(ValueError, match="not a bool"):
        ControllerEffect("look", A, (0, 1), exclusive=True)
    # plain effects keep the JSON (and so keys, digests, names) of earlier versions
    assert PLAIN.key == '{"effects":[["look",1,[0,1]]],"scope":null,"types":["robot","ball"]}'
    assert LOOKING.to_json()["effects"] == [["look", 1, [0, 1], 1]]
    assert EffectHypothesis.from_json(json.loads(LOOKING.key)) == LOOKING
    assert EffectHypothesis.from_json(json.loads(PLAIN.key)) == PLAIN != LOOKING
    assert LOOKING.key != PLAIN.key and LOOKING.digest != PLAIN.digest
    assert LOOKING.describe() == "(robot ball): look+[0, 1]!x1" and LOOKING.has_exclusive
    # reordering the parameters moves the free position with them
    swapped = LOOKING.permuted((1, 0))
    assert swapped.effects[0].exclusive == 0 and swapped.effects[0].arg_map == (1, 0)
    assert swapped.canonical() == LOOKING.canonical() != PLAIN.canonical()
    # the negation (delete here, add for every other ball) is not an effect of this method
    with pytest.raises(ValueError, match="exclusive"):
        LOOKING.negated()
    assert pickle.loads(pickle.dumps(LOOKING)) == LOOKING
    # a pickled effect of the earlier three-field form still loads
    old = ControllerEffect.__new__(ControllerEffect)
    old.__setstate__(["look", A, (0, 1)])
    assert old == ControllerEffect("look", A, (0, 1)) and old.exclusive is None
    # sorting mixes plain and exclusive effects without comparing None to an int
    h = EffectHypothesis(("robot", "ball"), (ControllerEffect("poke", D, (0, 1)), LOOKING.effects[0]))
    assert [e.controller for e in h.effects] == ["look", "poke"]


def test_ground_effect_vectors_of_an_exclusive_add_match_a_direct_loop() -> None:
    ds = looking_world(n_traj=3)
    index = DatasetIndex(ds)
    per = ground_effect_vectors(index, LOOKING)
    g = index.groundings(("robot", "ball"))
    n = 0
    for tr in ds.trajectories:
        balls = [o.name for o in tr.objects if o.type == "ball"]
        for _, a, _ in tr.transitions():
            want = np.zeros(len(balls), np.int8)
            if a.controller == "look":
                want[:] = FALSE_AFTER
                want[balls.index(a.objects[1])] = 1
            assert per[n].tolist() == want.tolist()
            assert [index.obj_name[o] for o in g.objects[g.ptr[n]:g.ptr[n + 1], 1]] == balls
            n += 1


def test_only_the_exclusive_hypothesis_trains_to_a_low_loss() -> None:
    torch.set_num_threads(1)
    trainer = Trainer(DatasetIndex(looking_world()), TrainConfig(epochs=60, seed=0))
    excl, plain = train_hypotheses(trainer, [LOOKING, PLAIN])
    assert excl.val_loss < 0.005, excl.val_loss
    # the plain add asks the ball looked at before to stay looked at: no classifier does that
    assert plain.val_loss > 0.1, plain.val_loss


# -- operators and PDDL --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def looking_domain():
    ds = looking_world(n_traj=6)
    pred = LOOKING.predicate("looking")
    # a static predicate true of every ball gives look a precondition: VAL (the version we call)
    # rejects a domain whose action has a forall effect and no :precondition
    present = Predicate("present", (Variable("?b", ("ball",)),), PredicateKind.STATIC)
    demos = AbstractDemos(ds, TypeHierarchy(TYPES), ())
    demos.add_grounded(pred, classifier_grounder(pred, truth_looking))
    demos.add_grounded(present, classifier_grounder(present, lambda s, o: True))
    names = ["looking", "present"]
    ops = learn_operators(CONTROLLERS, demos, names, {"looking": LOOKING})
    plain_ops = learn_operators(CONTROLLERS, demos, names, {"looking": PLAIN})
    return (pred, build_domain("looking", TYPES, [pred, present], ops, ()),
            build_domain("looking", TYPES, [pred, present], plain_ops, ()))


def test_the_operator_deletes_every_other_atom_before_adding(looking_domain) -> None:
    from unipred_pddl.pddl_io import write_domain

    pred, dom, plain = looking_domain
    look = next(o for o in dom.operators if o.name == "look")
    quantified = [e for e in look.effects if e.variables]
    assert len(quantified) == 1 and quantified[0].variables[0].types == ("ball",)
    (deleted,) = quantified[0].delete
    assert deleted.predicate == pred and deleted.terms == (look.parameters[0], quantified[0].variables[0])
    assert [a.terms for a in look.add_atoms] == [look.parameters]
    text = write_domain(dom)
    assert "(forall (?o - ball) (not (looking ?robot0 ?o)))" in text and ":conditional-effects" in text
    assert "forall" not in write_domain(plain)


def test_exported_domain_is_solved_by_fd_and_builtin_and_val_accepts(looking_domain, tmp_path) -> None:
    from unipred_pddl.pddl_io import read_task, write_domain, write_problem
    from unipred_pddl.planning import plan, run_val, validate_plan
    from unipred_pddl.planning.fd import solve_files

    pred, dom, plain = looking_domain
    present = next(p for p in dom.predicates if p.name == "present")
    r, b0, b1 = Object("r", ("robot",)), Object("b0", ("ball",)), Object("b1", ("ball",))
    # only the exclusive delete can make the robot stop looking at b0
    goal = And((Not(GroundAtom(pred, (r, b0))),))
    init = frozenset({GroundAtom(pred, (r, b0)), GroundAtom(present, (b0,)), GroundAtom(present, (b1,))})
    for name, d, solvable in (("excl", dom, True), ("plain", plain, False)):
        prob = Problem("p", d.name, (r, b0, b1), init, goal)
        dp, pp = tmp_path / f"{name}-domain.pddl", tmp_path / f"{name}-problem.pddl"
        dp.write_text(write_domain(d))
        pp.write_text(write_problem(prob, d))
        task = read_task(dp, pp)
        ours = plan(task, search="astar", heuristic="hff", time_limit=30)
        fd = solve_files(dp, pp, timeout=60)
        assert ours.solved is solvable and fd.solved is solvable, (name, fd.status, fd.message)
        if not solvable:
            continue
        for k, steps in enumerate(([(st.operator, st.objects) for st in ours.plan], list(fd.plan))):
            assert steps == [("look", ("r", "b1"))]
            assert validate_plan(task, steps).valid
            pf = tmp_path / f"{name}.{k}.plan"
            pf.write_text("".join("(" + " ".join((n, *objs)) + ")\n" for n, objs in steps))
            assert run_val(dp, pp, pf).valid


# -- proposers ----------------------------------------------------------------------------------------

def effects(h: EffectHypothesis) -> frozenset:
    """The effects of the canonical parameter order (proposers return canonical hypotheses)."""
    return frozenset((e.controller, int(e.kind), e.arg_map, e.exclusive) for e in h.canonical().effects)


def test_offline_offers_the_exclusive_add_where_the_sequences_reject_the_plain_one() -> None:
    ctx = build_context(looking_world())
    cands = OfflineProposer().candidates(ctx)
    got = [effects(c.hypothesis) for c in cands]
    assert effects(LOOKING) in got
    assert effects(PLAIN) not in got  # looking at b0 again after b1: two adds with nothing between
    # exclusive variants only where the plain add is rejected: poke's add of (r, b) is consistent
    assert all(e.exclusive is None for c in cands for e in c.hypothesis.effects if e.controller == "poke")
    first = OfflineProposer().propose(ctx, History())
    assert effects(LOOKING) in [effects(h) for h in first]  # trained whatever its screen
    assert not any(c.hypothesis.has_exclusive for c in OfflineProposer(OfflineConfig(exclusive=False)).candidates(ctx))


def test_enumerate_offers_exclusive_adds_when_asked() -> None:
    ctx = build_context(looking_world())

    def look_sig(cfg: EnumerateConfig):
        (sig,) = [s for s in EnumerateProposer(cfg).signatures(ctx) if s.types == ("ball", "robot")]
        return sig

    sig = look_sig(EnumerateConfig())
    with_excl = set(sig.options[sig.branching.index("look")])
    without = set(look_sig(EnumerateConfig(exclusive=False)).options[sig.branching.index("look")])
    # (ball, robot): look maps the ball to argument 1 and the robot to 0; exclusive in the ball
    # parameter only (the ball does not change under look, so "one robot per ball" is pruned)
    assert with_excl - without == {(A, (1, 0), 0)}
    h = EnumerateProposer.hypothesis(sig, [(A, (1, 0), 0) if c == "look" else None for c in sig.branching])
    assert effects(h) == effects(LOOKING) and h.is_complete


def test_offline_invention_accepts_the_exclusive_predicate() -> None:
    torch.set_num_threads(1)
    ds = looking_world()
    cfg = InventionConfig(accept_threshold=0.005, train=TrainConfig(epochs=60, seed=0))
    pool = invent_predicates(ds, OfflineProposer(), (), cfg)
    accepted = [e.hypothesis for e in pool.entries]
    assert effects(LOOKING) in [effects(h) for h in accepted], [h.describe() for h in accepted]
    assert pool.metrics["classifier_trainings"] <= 12


# -- LLM completions ------------------------------------------------------------------------------------

SAT_COMPLETION = """(define (domain satellites)
  (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types satellite target - object)
  (:predicates (camera-reading ?t - target) (infrared-reading ?t - target) (geiger-reading ?t - target)
    (has-camera ?s - satellite) (has-infrared ?s - satellite) (has-geiger ?s - satellite)
    (shoots-chem-x ?s - satellite) (shoots-chem-y ?s - satellite)
    (calibration-target ?s - satellite ?t - target)
    (sees ?s - satellite ?t - target) (calibrated ?s - satellite))
  (:action move-to :parameters (?s - satellite ?t - target)
    :precondition (not (sees ?s ?t))
    :effect (and (forall (?o - target) (not (sees ?s ?o))) (sees ?s ?t)))
  (:action calibrate :parameters (?s - satellite ?t - target)
    :precondition (sees ?s ?t)
    :effect (and (calibrated ?s) (forall (?o - target) (not (sees ?o ?t))))))"""


def test_llm_completion_forall_delete_next_to_its_add_is_an_exclusive_add() -> None:
    from pathlib import Path

    from unipred_pddl.learning.proposers.llm import prompt_domain_of_partial
    from unipred_pddl.learning.proposers.pddl_extract import parse_completion, parse_patterns, render_pattern
    from unipred_pddl.pddl_io import read_domain

    root = Path(__file__).resolve().parents[2]
    dom = prompt_domain_of_partial(read_domain(root / "domains_pddl" / "satellites" / "partial.pddl"))
    res = parse_completion(SAT_COMPLETION, dom)
    assert res.ok, res.reason()
    (sees,) = [n.hypothesis for n in res.hypotheses if n.name == "sees"]
    assert effects(sees) == {("move-to", 1, (0, 1), 1)}
    # a forall delete without its add is not an effect of this method: noted and skipped
    assert any("forall delete" in n and "calibrate" in n for n in res.notes), res.notes
    # rendered as a pattern and read back: the same hypothesis
    back = parse_patterns(render_pattern("sees", sees, dom), dom)
    assert [effects(n.hypothesis) for n in back.hypotheses] == [effects(sees)], back.reason()
