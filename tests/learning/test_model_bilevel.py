"""LearnedModel (ground, save/load, export) and bilevel planning on unseen 3-toy Table Clean tasks."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
from tc_pool import learned_pool, mixed_demos, sample_test_tasks

from unipred_pddl.experiment.methods import failure_cause
from unipred_pddl.learning.bilevel import BilevelConfig, BilevelPlanner
from unipred_pddl.learning.model import LearnedModel
from unipred_pddl.learning.pipeline import learn_from_pool
from unipred_pddl.learning.samplers import SamplerConfig
from unipred_pddl.learning.selection import SelectionConfig
from unipred_pddl.logic import TRUE

FAST = SamplerConfig(epochs=150)
# the threshold pool's own derived forms only: these tests are about derived-aware selection of
# not-any-toy-q-ontable against the ablation (the given predicates' forms: test_selection.py)
AWARE = SelectionConfig(derived_aware=True, given_forms=())
ABLATION = SelectionConfig(derived_aware=False, given_forms=())


@pytest.fixture(scope="module")
def learned():
    env, ds = mixed_demos(12, seed=0)
    aware, _ = learn_from_pool(ds, env.given_domain(), learned_pool(), AWARE, FAST)
    ablation, _ = learn_from_pool(ds, env.given_domain(), learned_pool(), ABLATION, FAST)
    return env, ds, aware, ablation


def test_same_seed_gives_a_byte_identical_domain(learned, tmp_path) -> None:
    env, ds, aware, _ = learned
    again, _ = learn_from_pool(ds, env.given_domain(), learned_pool(), AWARE, FAST)
    tasks = [(t.name + str(i), env.observe(t.init), t.goal) for i, (t, _) in enumerate(sample_test_tasks(env, 3))]
    a = aware.export_pddl(tmp_path / "a", tasks)
    b = again.export_pddl(tmp_path / "b", tasks)
    assert [p.name for p in a] == [p.name for p in b]
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes()
    assert "(:derived" in a[0].read_text()


def test_ground_and_save_load_round_trip(learned, tmp_path) -> None:
    env, ds, aware, _ = learned
    aware.save(tmp_path / "m")
    back = LearnedModel.load(tmp_path / "m", env.classifiers())
    assert back.domain_pddl() == aware.domain_pddl()
    s = ds.trajectories[0].states[0]
    atoms = aware.ground(s)
    assert atoms == back.ground(s)
    names = {a.predicate.name for a in atoms}
    assert "q-ontable" in names and "not-any-toy-q-ontable" not in names  # derived: by closure
    closed = {a.key for a in aware.ground(ds.trajectories[0].states[-1], closure=True)}
    assert ("not-any-toy-q-ontable", "table1") in closed
    a0 = ds.trajectories[0].actions[0]
    assert set(back.samplers) == set(aware.samplers)
    assert (back.samplers[a0.controller].mean(s, a0.objects) == aware.samplers[a0.controller].mean(s, a0.objects)).all()


def test_exported_pddl_is_solved_by_fd_and_builtin_and_val_accepts(learned, tmp_path) -> None:
    from unipred_pddl.pddl_io import read_task
    from unipred_pddl.planning import plan, run_val, validate_plan
    from unipred_pddl.planning.fd import solve_files

    env, _, aware, _ = learned
    tasks = [(f"t{i}", env.observe(t.init), t.goal) for i, (t, _) in enumerate(sample_test_tasks(env, 3))]
    paths = aware.export_pddl(tmp_path, tasks)
    dom = paths[0]
    for prob in paths[1:]:
        task = read_task(dom, prob)
        ours = plan(task, search="astar", heuristic="hff", time_limit=30)
        assert ours.solved
        fd = solve_files(dom, prob, timeout=60)
        assert fd.status == "solved", fd.message
        for k, steps in enumerate(([(st.operator, st.objects) for st in ours.plan], list(fd.plan))):
            assert validate_plan(task, steps).valid
            pf = tmp_path / f"{prob.stem}.{k}.plan"
            pf.write_text("".join("(" + " ".join((n, *objs)) + ")\n" for n, objs in steps))
            assert run_val(dom, prob, pf).valid


def test_learned_model_solves_unseen_three_toy_tasks_and_the_ablation_does_not(learned) -> None:
    env, _, aware, ablation = learned
    # holding the towel with toys on the table: the tasks where "no toy on the table" decides
    tasks = sample_test_tasks(env, 4, scenario="holding-towel")
    cfg = BilevelConfig(max_samples=200)
    ok_aware = sum(BilevelPlanner(aware, env, cfg).solve(t.init, t.goal, rng, t.name).solved for t, rng in tasks)
    ok_ablation = sum(BilevelPlanner(ablation, env, cfg).solve(t.init, t.goal, rng, t.name).solved
                      for t, rng in sample_test_tasks(env, 4, scenario="holding-towel"))
    assert ok_aware >= 3
    assert ok_ablation == 0
    # and the other test scenarios (3 toys) with the derived-aware model
    others = [x for x in sample_test_tasks(env, 6) if x[0].meta["scenario"] != "holding-towel"]
    solved = [BilevelPlanner(aware, env, cfg).solve(t.init, t.goal, rng, t.name) for t, rng in others]
    assert sum(r.solved for r in solved) >= len(others) - 1
    assert all(len(t.objects) == 7 for t, _ in others)  # robot, 3 toys, box, towel, table


def test_closed_loop_replans_when_the_world_differs_from_the_plan(learned) -> None:
    env, _, aware, _ = learned
    (task, rng), = sample_test_tasks(env, 1, scenario="holding-toy")
    failed = {"n": 0}

    def slippery(state, action):
        # the first pick in the world slips: nothing happens (the simulator used for refinement
        # does not know this); the executor must notice from the re-grounded atoms and replan
        if action.controller == "pick-toy-from-table" and failed["n"] == 0:
            failed["n"] += 1
            return state
        return env.step(state, action)

    res = BilevelPlanner(aware, env).solve(task.init, task.goal, rng, task.name, world_step=slippery)
    assert failed["n"] == 1
    assert res.solved and res.replans >= 1 and len(res.skeletons) >= 2


class _FirstPickBlocked:
    """The simulator, except that ``toy`` cannot be picked while another toy still lies on the
    table: an ordering the model does not know. A planner that replans the same skeleton fails."""

    def __init__(self, env, toy: str) -> None:
        self.env, self.toy = env, toy

    def __getattr__(self, name: str):
        return getattr(self.env, name)

    def step(self, state, action):
        if action.controller == "pick-toy-from-table" and action.objects[1] == self.toy:
            others = [o for o in state.objects_of_type("toy") if o.name != self.toy]
            if any(state.get(o, "held") < 0.5 and abs(state.get(o, "z")) < 1e-3 for o in others):
                return state
        return self.env.step(state, action)


def test_a_step_that_cannot_be_refined_is_excluded_from_the_next_skeleton(learned) -> None:
    env, _, aware, _ = learned
    task, _ = next((t, r) for t, r in sample_test_tasks(env, 12)
                   if sum(t.init.get(o, "held") < 0.5 and abs(t.init.get(o, "z")) < 1e-3
                          for o in t.init.objects_of_type("toy")) >= 2)
    first_pick = next(objs[1] for name, objs in BilevelPlanner(aware, env).skeleton(task.init, task.goal).steps
                      if name == "pick-toy-from-table")
    blocked = _FirstPickBlocked(env, first_pick)
    results = {}
    for exclude in (True, False):
        cfg = BilevelConfig(exclude_failed_steps=exclude, samples_per_step=3, max_samples=60)
        results[exclude] = BilevelPlanner(aware, blocked, cfg).solve(task.init, task.goal, np.random.default_rng(0),
                                                                      task.name)
    with_memory, without = results[True], results[False]
    # without the memory every replan from the stuck state plans the blocked pick first again
    assert not without.solved and without.reason == "could not refine step 0 (pick-toy-from-table)"
    stuck = [sk for sk in without.skeletons if sk[0] == ("pick-toy-from-table", ("robby", first_pick, "table1"))]
    assert len(stuck) >= 2
    assert with_memory.solved and with_memory.skeletons[1] != with_memory.skeletons[0]
    picks = [a.objects[1] for a in with_memory.actions if a.controller == "pick-toy-from-table"]
    assert picks[0] != first_pick and first_pick in picks


def test_a_failed_step_stays_excluded_wherever_its_own_objects_look_as_they_did(learned) -> None:
    # a model that has lost "holding the toy" from placing it: its plans place a toy that lies on
    # the table, and no cheap step before the placement (fetching or pushing the box) makes it
    # refinable; only picking the toy changes what the step's own objects look like
    env, _, aware, _ = learned
    place = aware.domain.operator("place-toy-in-box")
    broken_domain = replace(aware.domain, operators=tuple(
        replace(op, precondition=TRUE) if op.name == place.name else op for op in aware.domain.operators))
    broken = replace(aware, domain=broken_domain)
    def boxed(t) -> set[str]:
        return {a.objects[0].name for a in broken.ground(env.observe(t.init)) if a.predicate.name == "in-box"}

    tasks = [(t, r) for t, r in sample_test_tasks(env, 12) if t.meta["scenario"] != "holding-toy"
             and len(boxed(t)) < len(t.init.objects_of_type("toy"))][:3]
    assert len(tasks) == 3
    results = {}
    for scope in ("abstract-state", "local-state"):
        # every expected atom checked: the check on what the rest of the plan needs accepts other
        # outcomes of a step, which rescues this model by other means
        cfg = BilevelConfig(failure_scope=scope, samples_per_step=3, max_samples=60, step_check="expected")
        results[scope] = [BilevelPlanner(broken, env, cfg).solve(t.init, t.goal, np.random.default_rng(k), t.name)
                          for k, (t, _) in enumerate(tasks)]
    local, abstract = results["local-state"], results["abstract-state"]
    assert all(r.solved for r in local)
    assert sum(r.solved for r in abstract) < len(tasks)
    for (t, _), r in zip(tasks, local, strict=True):
        # a toy was placed from the robot's hand, or it lay in the box already (a step that
        # changes nothing refines as planned)
        held, inside = None, boxed(t)
        for a in r.actions:
            if a.controller == "pick-toy-from-table":
                held = a.objects[1]
            elif a.controller == "place-toy-in-box":
                assert a.objects[1] in (held, *inside)
                inside.add(a.objects[1])
                held = None


def test_a_step_excluded_in_its_local_state_is_not_the_first_step_either(learned) -> None:
    # beside first-step exclusions (whose start marker must not count as part of a local state)
    env, _, aware, _ = learned
    planner = BilevelPlanner(aware, env)
    for task, _ in sample_test_tasks(env, 4):
        sk = planner.skeleton(task.init, task.goal)
        assert sk is not None and len(sk.steps) >= 2
        other = next(st for st in sk.steps[1:] if st != sk.steps[0])
        again = planner.skeleton(task.init, task.goal, exclude=[other],
                                 exclude_local=[(*sk.steps[0], planner.abstract(task.init))])
        # none at all when every plan takes that step in that local state (Table Clean's do)
        assert again is None or again.steps[0] != sk.steps[0]


class _NeverAsPlanned:
    """The simulator, except that no action changes anything and each takes ``delay`` seconds:
    every parameter sample fails, so refinement and replanning would run for minutes."""

    def __init__(self, env, delay: float) -> None:
        self.env, self.delay = env, delay

    def __getattr__(self, name: str):
        return getattr(self.env, name)

    def step(self, state, action):
        time.sleep(self.delay)
        return state


def test_the_task_deadline_stops_a_refinement_that_never_succeeds_with_cause_timeout(learned) -> None:
    env, _, aware, _ = learned
    (task, rng), = sample_test_tasks(env, 1)
    # without the deadline: up to 51 skeletons x 100000 samples x 10 ms
    cfg = BilevelConfig(samples_per_step=1000, max_samples=100_000, max_replans=50, time_limit=1.5)
    t0 = time.perf_counter()
    res = BilevelPlanner(aware, _NeverAsPlanned(env, 0.01), cfg).solve(task.init, task.goal, rng, task.name)
    took = time.perf_counter() - t0
    assert not res.solved and res.samples > 0 and len(res.skeletons) >= 1
    assert res.reason.startswith("timeout:") and "during refinement" in res.reason, res.reason
    assert failure_cause(res.reason) == "timeout"
    assert 1.5 <= took < 1.5 + 1.0 and res.seconds <= took
    # a deadline that passed before planning: the skeleton planning is cut, not reported as no plan
    zero = BilevelPlanner(aware, env, BilevelConfig(time_limit=0.0)).solve(task.init, task.goal, rng, task.name)
    assert not zero.solved and zero.reason == "timeout: time limit 0 s reached during skeleton planning"
    assert failure_cause(zero.reason) == "timeout"


def test_a_task_within_its_deadline_is_planned_as_without_one(learned) -> None:
    env, _, aware, _ = learned
    (task, _), = sample_test_tasks(env, 1, scenario="holding-toy")
    runs = [BilevelPlanner(aware, env, BilevelConfig(time_limit=limit)).solve(task.init, task.goal,
                                                                             np.random.default_rng(5), task.name)
            for limit in (None, 60.0)]
    assert runs[0].solved and runs[1].solved
    assert runs[0].actions == runs[1].actions and runs[0].skeletons == runs[1].skeletons
    assert runs[0].samples == runs[1].samples and runs[1].reason == ""
