"""Contract tests every envs2d domain of this suite must pass (oracle, determinism, partial PDDL).

The place for what every env must satisfy; the per-domain test files check only what is
specific to their domain."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest

from envs2d import make_env
from envs2d.base import Env
from envs2d.blocks import BlocksEnv
from envs2d.oracle import OracleConfig, OracleSolver, collect_demos
from envs2d.packing import PackingEnv
from envs2d.satellites import SatellitesEnv
from envs2d.table_clean import TableCleanEnv
from envs2d.tools import ToolsEnv
from unipred_pddl.data import Action, GoalAtom, load_dataset
from unipred_pddl.logic import TRUE, PredicateKind
from unipred_pddl.pddl_io import read_domain, write_problem
from unipred_pddl.planning import run_val, validate_plan

ENV_CLASSES: dict[str, type[Env]] = {"table_clean": TableCleanEnv, "blocks": BlocksEnv, "satellites": SatellitesEnv,
                                     "tools": ToolsEnv, "packing": PackingEnv}
DOMAINS = list(ENV_CLASSES)
QUICK_SEEDS = range(4)


def _env(name: str) -> Env:
    return make_env(name)


@pytest.mark.parametrize("domain", DOMAINS)
def test_registered_by_name(domain: str) -> None:
    env = make_env(domain)
    assert type(env) is ENV_CLASSES[domain] and env.name == domain


@pytest.mark.parametrize("domain", DOMAINS)
def test_every_controller_has_a_handler_taking_exactly_its_arguments(domain: str) -> None:
    """Handlers take the world, then the controller's objects, then its parameters: nothing else."""
    env = _env(domain)
    handlers = env.controller_handlers()
    assert set(handlers) == {c.name for c in env.controllers}
    for c in env.controllers:
        params = inspect.signature(handlers[c.name]).parameters.values()
        positional = [p for p in params if p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD]
        assert len(positional) == 1 + len(c.arg_types) + c.params.dim, c.name
        assert all(p.kind is not inspect.Parameter.VAR_POSITIONAL for p in params), c.name


@pytest.mark.parametrize("split", ["train", "test"])
@pytest.mark.parametrize("domain", DOMAINS)
def test_oracle_solves_sampled_tasks(domain: str, split: str) -> None:
    env = _env(domain)
    solver = OracleSolver(env)
    for k in QUICK_SEEDS:
        rng = np.random.default_rng([11, k])
        task = env.sample_task(split, rng)
        assert not env.goal_reached(task.init, task.goal)
        res = solver.solve(task, rng)
        assert res.solved, f"{domain}/{split} task {k}: {res.reason}"
        # the returned actions really reach the goal when replayed from the initial state
        final = env.rollout(task.init, res.actions)[-1]
        assert env.goal_reached(final, task.goal)


@pytest.mark.slow
@pytest.mark.parametrize("split", ["train", "test"])
@pytest.mark.parametrize("domain", DOMAINS)
def test_oracle_solves_fifty_tasks(domain: str, split: str) -> None:
    env = _env(domain)
    solver = OracleSolver(env)
    solved = sum(solver.solve(env.sample_task(split, np.random.default_rng([0, k])),
                              np.random.default_rng([0, k])).solved for k in range(50))
    assert solved == 50


@pytest.mark.parametrize("domain", DOMAINS)
def test_simulation_is_deterministic(domain: str) -> None:
    env = _env(domain)
    a = env.sample_task("test", np.random.default_rng(5))
    b = env.sample_task("test", np.random.default_rng(5))
    assert a.init.equal(b.init) and a.goal == b.goal
    res = OracleSolver(env).solve(a, np.random.default_rng(1))
    assert res.solved
    again = env.rollout(a.init, res.actions)
    assert len(again) == len(res.states)
    for s1, s2 in zip(again, res.states, strict=True):
        assert s1.equal(s2)
        assert env.observe(s1).equal(env.observe(s2))  # what learning sees too (crops, point sets)
    # random parameters too: the same state and action give bit-identical next states
    rng = np.random.default_rng(2)
    for s, act in zip(res.states, res.actions, strict=False):
        c = env.controller(act.controller)
        rand = Action.make(act.controller, act.objects, c.params.sample(rng))
        assert env.step(s, rand).equal(env.step(s, rand))


@pytest.mark.parametrize("domain", DOMAINS)
def test_partial_pddl_is_what_the_method_is_given(domain: str) -> None:
    env = _env(domain)
    partial = read_domain(env.partial_pddl_path)
    oracle = read_domain(env.oracle_pddl_path)
    dynamic = {p.name for p in oracle.predicates if p.kind in (PredicateKind.BASIC, PredicateKind.DERIVED)}
    given = {p.name for p in env.given_predicates}
    assert {p.name for p in partial.predicates} == given
    assert dynamic - given, "the oracle domain has predicates that learning must invent"
    assert not partial.axioms
    for p in env.given_predicates:
        assert p.kind in (PredicateKind.GOAL, PredicateKind.STATIC)
        if p.kind is PredicateKind.STATIC:
            assert p.name not in dynamic
    # every controller is an action (in the same order) with its typed parameters and nothing else
    assert [o.name for o in partial.operators] == [c.name for c in env.controllers]
    for c in env.controllers:
        op = partial.operator(c.name)
        assert tuple(v.type for v in op.parameters) == c.arg_types
        assert op.precondition == TRUE and not op.effects
        assert tuple(v.type for v in oracle.operator(c.name).parameters) == c.arg_types
    assert {t.name for t in env.types} == {t.name for t in partial.types} - {"object"}
    kinds = {p.name: p.kind for p in env.partial_domain().predicates}
    assert kinds == {p.name: p.kind for p in env.given_predicates}


@pytest.mark.parametrize("domain", DOMAINS)
def test_test_tasks_differ_from_train_tasks(domain: str) -> None:
    env = _env(domain)
    solver = OracleSolver(env)
    train = [env.sample_task("train", np.random.default_rng([3, k])) for k in range(20)]
    test = [env.sample_task("test", np.random.default_rng([3, k])) for k in range(20)]
    train_sizes = {len(t.objects) for t in train}
    assert min(len(t.objects) for t in test) > max(train_sizes)
    if domain == "table_clean":
        # initial abstract states of test tasks never occur in training (lifted over toy names)
        def shape(atoms: set[GoalAtom]) -> frozenset[GoalAtom]:
            return frozenset((a[0], *(("toy" if n.startswith("toy") else n) for n in a[1:])) for a in atoms)
        seen = {shape(solver.abstract(t.init)) for t in train}
        assert len(seen) == 1
        assert all(shape(solver.abstract(t.init)) not in seen for t in test)


@pytest.mark.parametrize("domain", DOMAINS)
def test_observation_has_no_simulator_secrets_and_features_match_types(domain: str) -> None:
    env = _env(domain)
    task = env.sample_task("train", np.random.default_rng(0))
    obs = env.observe(task.init)
    assert not obs.hidden
    for o in obs.objects:
        assert len(obs.vector(o)) == len(env.feature_names[o.type])
    assert env.render(task.init).size[0] > 50


@pytest.mark.parametrize("domain", DOMAINS)
def test_random_parameters_often_fail(domain: str) -> None:
    """Parameters matter: uniformly random samples miss the oracle's effect for some controller."""
    env = _env(domain)
    solver = OracleSolver(env)
    task = env.sample_task("train", np.random.default_rng(4))
    res = solver.solve(task, np.random.default_rng(4))
    rng = np.random.default_rng(0)
    rates = []
    for i, act in enumerate(res.actions):
        c = env.controller(act.controller)
        if c.params.dim == 0:
            continue
        want = solver.abstract(res.states[i + 1])
        ok = sum(solver.abstract(env.step(res.states[i], Action.make(act.controller, act.objects,
                                                                     c.params.sample(rng)))) == want
                 for _ in range(40))
        rates.append(ok / 40)
    assert rates and min(rates) < 0.5


@pytest.mark.parametrize("split", ["train", "test"])
@pytest.mark.parametrize("domain", DOMAINS)
def test_oracle_plans_validate_with_val(domain: str, split: str, tmp_path: Path) -> None:
    """The executed controllers, read as oracle-PDDL actions from the initial abstract state,
    form a plan that the built-in validator and VAL accept; dropping the last step breaks it."""
    env = _env(domain)
    solver = OracleSolver(env)
    rng = np.random.default_rng([21, 0])
    task = env.sample_task(split, rng)
    res = solver.solve(task, rng)
    assert res.solved
    pddl_task = solver.task(task)
    steps = [(a.controller, a.objects) for a in res.actions]
    assert validate_plan(pddl_task, steps).valid
    (tmp_path / "p.pddl").write_text(write_problem(pddl_task.problem))
    (tmp_path / "plan").write_text("".join(f"({' '.join((n, *o))})\n" for n, o in steps))
    report = run_val(env.oracle_pddl_path, tmp_path / "p.pddl", tmp_path / "plan")
    assert report.valid, report.output[-2000:]
    (tmp_path / "bad").write_text("".join(f"({' '.join((n, *o))})\n" for n, o in steps[:-1]))
    assert run_val(env.oracle_pddl_path, tmp_path / "p.pddl", tmp_path / "bad").valid is False


@pytest.mark.parametrize("domain", DOMAINS)
def test_given_classifiers_read_only_observations(domain: str) -> None:
    """The given goal/static classifiers answer the same on simulator states and on what learning sees."""
    env = _env(domain)
    rng = np.random.default_rng([4, 0])
    task = env.sample_task("test", rng)
    res = OracleSolver(env).solve(task, rng)
    assert res.solved
    for s in res.states:
        assert env.given_atoms(s) == env.given_atoms(env.observe(s))
    assert env.given_atoms(res.states[-1]) >= set(task.goal)


@pytest.mark.parametrize("domain", DOMAINS)
def test_oracle_with_relevant_atom_checks_also_solves(domain: str) -> None:
    """``check="relevant"`` compares only the atoms later steps read; it must stay sound."""
    env = _env(domain)
    solver = OracleSolver(env, OracleConfig(check="relevant"))
    for k in range(3):
        rng = np.random.default_rng([12, k])
        task = env.sample_task("test", rng)
        res = solver.solve(task, rng)
        assert res.solved and env.goal_reached(env.rollout(task.init, res.actions)[-1], task.goal)


@pytest.mark.parametrize("domain", DOMAINS)
def test_demonstrations_survive_the_dataset_format(domain: str, tmp_path: Path) -> None:
    """Observed states (features, point sets, crops), actions and goals come back bit-identical."""
    ds, stats = collect_demos(_env(domain), "test", 3, 0)
    assert stats["failed"] == 0 and len(ds) == 3
    ds.save(tmp_path / "demos")
    back = load_dataset(tmp_path / "demos")
    assert len(back) == len(ds)
    for t1, t2 in zip(ds, back, strict=True):
        assert t1.actions == t2.actions and t1.goal == t2.goal
        assert all(x.equal(y) for x, y in zip(t1.states, t2.states, strict=True))
