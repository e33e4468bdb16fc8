"""Regenerate learned_table_clean.pddl and learned_table_clean-test-2.pddl (needs the ``learn`` extras).

    PYTHONPATH=. python tests/pddl_io/data/make_learned_table_clean.py

A Table Clean model learned from 12 oracle demonstrations (seed 0) over the threshold pool of
tests/learning/tc_pool.py, with q-held an exclusive add of pick-toy-from-table (the robot holds one
toy at a time): derived-aware selection, operators, samplers, then ``LearnedModel.export_pddl``. The
domain has ``:derived`` axioms (forall and exists forms of basic predicates) and a forall-delete effect.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "learning"))

from tc_pool import SPECS, Threshold, _pred, mixed_demos, sample_test_tasks  # noqa: E402

from unipred_pddl.learning.effects import ControllerEffect, EffectHypothesis  # noqa: E402
from unipred_pddl.learning.model import LearnedPredicate  # noqa: E402
from unipred_pddl.learning.pipeline import learn_from_pool  # noqa: E402
from unipred_pddl.learning.samplers import SamplerConfig  # noqa: E402
from unipred_pddl.learning.selection import SelectionConfig  # noqa: E402

EXCLUSIVE = {("q-held", "pick-toy-from-table"): 1}
HEADER = ("; {what}, exported by LearnedModel.export_pddl; regenerate with\n"
          "; tests/pddl_io/data/make_learned_table_clean.py (its docstring says how it was learned).\n")


def main() -> int:
    pool = []
    for name, (types, _, effs) in SPECS.items():
        ces = tuple(ControllerEffect(c, k, m, EXCLUSIVE.get((name, c))) for c, k, m in effs)
        pool.append(LearnedPredicate(_pred(name, *types), EffectHypothesis(types, ces), Threshold(name), 0.0))
    env, ds = mixed_demos(12, seed=0)
    model, _ = learn_from_pool(ds, env, pool, SelectionConfig(derived_aware=True, given_forms=()),
                               SamplerConfig(epochs=150))
    tasks = [(f"test-{i}", env.observe(t.init), t.goal) for i, (t, _) in enumerate(sample_test_tasks(env, 3))]
    with tempfile.TemporaryDirectory() as tmp:
        paths = model.export_pddl(Path(tmp), tasks)
        (HERE / "learned_table_clean.pddl").write_text(HEADER.format(what="A learned Table Clean domain")
                                                        + paths[0].read_text())
        problem = next(p for p in paths[1:] if p.stem == "test-2")  # holding a toy, two on the table
        (HERE / "learned_table_clean-test-2.pddl").write_text(
            HEADER.format(what="A test task for the learned Table Clean domain") + problem.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
