"""A hand-made basic predicate pool for Table Clean from simple feature thresholds (tests only).

It stands in for the invention loop's output so selection, operators and planning can be tested on
their own; it reads only observed features (never the oracle classifiers).
"""

from __future__ import annotations

import json
from pathlib import Path

from unipred_pddl.data import State
from unipred_pddl.learning.effects import ControllerEffect, EffectHypothesis, EffectKind
from unipred_pddl.learning.learned_predicate import LearnedPredicate, register_classifier_class
from unipred_pddl.logic import Object, Predicate, PredicateKind, Variable

ADD, DEL = EffectKind.ADD, EffectKind.DELETE


def _f(s: State, o: Object, name: str) -> float:
    return s.get(o, name)


def _pred(name: str, *types: str) -> Predicate:
    return Predicate(name, tuple(Variable(f"?x{i}", (t,)) for i, t in enumerate(types)), PredicateKind.BASIC)


def _hyp(types: tuple[str, ...], *effects: tuple[str, EffectKind, tuple[int, ...]]) -> EffectHypothesis:
    return EffectHypothesis(types, tuple(ControllerEffect(c, k, m) for c, k, m in effects))


# name -> (types, classifier(state, objs), effects)
SPECS = {
    "q-held": (("robot", "toy"), lambda s, o: _f(s, o[1], "held") > 0.5,
               (("pick-toy-from-table", ADD, (0, 1)), ("place-toy-in-box", DEL, (0, 1)))),
    "q-free": (("robot",), lambda s, o: _f(s, o[0], "grip") < 0.5,
               (("pick-toy-from-table", DEL, (0,)), ("place-toy-in-box", ADD, (0,)),
                ("pick-towel-from-box", DEL, (0,)), ("place-towel-in-box", ADD, (0,)))),
    "q-ontable": (("toy", "table"), lambda s, o: _f(s, o[0], "held") < 0.5 and _f(s, o[0], "x") < 7.3,
                  (("pick-toy-from-table", DEL, (1, 2)),)),
    "q-towelheld": (("robot", "towel"), lambda s, o: _f(s, o[1], "held") > 0.5,
                    (("pick-towel-from-box", ADD, (0, 1)), ("place-towel-in-box", DEL, (0, 1)))),
    "q-towelboxed": (("towel", "box"), lambda s, o: _f(s, o[0], "held") < 0.5
                     and abs(_f(s, o[0], "y") - _f(s, o[1], "y")) < 1.0,
                     (("pick-towel-from-box", DEL, (1, 2)), ("place-towel-in-box", ADD, (1, 2)))),
    "q-near": (("robot", "box"), lambda s, o: _f(s, o[1], "y") < 3.5,
               (("pull-box", ADD, (0, 1)), ("push-box", DEL, (0, 1)))),
}


@register_classifier_class
class Threshold:
    """A per-tuple classifier (``holds(state, objects)``) looked up by name; saved as its name."""

    def __init__(self, name: str) -> None:
        self.name = name

    def holds(self, state: State, objs: tuple[Object, ...]) -> bool:
        return bool(SPECS[self.name][1](state, objs))

    def save(self, path: Path) -> None:
        Path(path).write_text(json.dumps({"threshold_classifier": self.name}))

    @staticmethod
    def load(path: Path) -> Threshold:
        return Threshold(json.loads(Path(path).read_text())["threshold_classifier"])


def threshold_pool() -> tuple[list[LearnedPredicate], dict]:
    """Candidates and ``{name: classifier(state, objs) -> bool}``."""
    pool, cls = [], {}
    for name, (types, fn, effs) in SPECS.items():
        pool.append(LearnedPredicate(_pred(name, *types), _hyp(types, *effs), val_loss=0.0))
        cls[name] = fn
    return pool, cls


def learned_pool() -> list[LearnedPredicate]:
    return [LearnedPredicate(_pred(name, *types), _hyp(types, *effs), Threshold(name), 0.0)
            for name, (types, _, effs) in SPECS.items()]


def mixed_demos(n: int, seed: int = 0):
    """``n`` oracle demonstrations of 2-toy Table Clean tasks whose start varies like the test
    distribution's (hand empty / holding the towel / holding a toy; box near or far). The env's
    own ``train`` split always starts with the hand empty and the towel in the box, so the towel is
    never put back in its demonstrations and "no toy on the table" is never needed to explain them.
    """
    import numpy as np

    from envs2d.oracle import OracleSolver
    from envs2d.registry import make_env
    from unipred_pddl.data import Trajectory

    env = make_env("table_clean")
    solver = OracleSolver(env)
    ds = env.empty_dataset(source="oracle", split="train-mixed", seed=seed)
    k = 0
    while len(ds.trajectories) < n:
        rng = np.random.default_rng([seed, k])
        scenario = ("standard", "holding-towel", "holding-toy")[k % 3]
        k += 1
        task = env._task("train", rng, n_toys=2, scenario=scenario, box_near=bool(rng.random() < 0.5))
        res = solver.solve(task, rng)
        if res.solved:
            ds.trajectories.append(Trajectory(task.objects, tuple(env.observe(s) for s in res.states),
                                              tuple(res.actions), task.goal, {"scenario": scenario}))
    return env, ds


def sample_test_tasks(env, n: int, scenario: str | None = None, seed: int = 99):
    """The first ``n`` tasks of the env's test split (3 toys), optionally of one scenario."""
    import numpy as np

    out, k = [], 0
    while len(out) < n:
        rng = np.random.default_rng([seed, k])
        k += 1
        t = env.sample_task("test", rng)
        if scenario is None or t.meta.get("scenario") == scenario:
            out.append((t, np.random.default_rng([seed, k, 1])))
    return out


def pool_run(folder: Path, demos: int, seed: int, sampler_epochs: int) -> Path:
    """A finished run folder (``folder/run``) learned from ``learned_pool`` in place of invention."""
    from unipred_pddl.learning.config import DataConfig, LearnConfig
    from unipred_pddl.learning.pipeline import run_pipeline
    from unipred_pddl.learning.samplers import SamplerConfig

    env, ds = mixed_demos(demos, seed=seed)
    ds.save(folder / "data")
    cfg = LearnConfig(data=DataConfig(domain="table_clean", data=str(folder / "data")),
                      samplers=SamplerConfig(epochs=sampler_epochs))
    run_pipeline(folder / "run", cfg, env.given_domain(),
                 invent=lambda *a: (learned_pool(), {"classifier_trainings": 6}))
    return folder / "run"
