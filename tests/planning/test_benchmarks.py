"""The built-in planner on the external benchmarks: solved within 60 s, accepted by us and by VAL.

The default run uses a curated subset that covers STRIPS, ADL (conditional effects, quantifiers,
negative preconditions), action costs and :derived; the slow test sweeps every small pair
(Fast Downward solved it with a reference plan of at most 60 steps).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from bench_helpers import pair, read_pair, small_pairs, write_steps

from unipred_pddl.planning import plan, run_val, validate_plan

CURATED = [
    "strips/gripper/prob02.pddl",               # STRIPS
    "strips/blocks/probBLOCKS-4-1.pddl",
    "strips/logistics00/probLOGISTICS-4-0.pddl",
    "strips/elevators-opt08-strips/p02.pddl",   # action costs (static numeric function)
    "strips/sokoban-opt08-strips/p03.pddl",     # action costs, zero-cost moves
    "adl/miconic-fulladl/f1-0.pddl",            # forall/imply preconditions, conditional effects
    "adl/airport-adl/p01-airport1-p1.pddl",     # forall/when effects, negative preconditions
    "adl/assembly/prob02.pddl",                 # nested quantifiers
    "adl/schedule/probschedule-2-0.pddl",       # conditional effects over many objects
    "adl/pathways/p01.pddl",                    # disjunctive preconditions
    "derived/psr-middle/p01-s17-n2-l2-f30.pddl",  # recursive derived predicates
    "derived/psr-large/p01-s29-n2-l5-f30.pddl",
    "derived/philosophers/p01-phil2.pddl",      # derived + negation
    "derived/optical-telegraphs/p01-opt2.pddl",
    "derived/pddlgym-derivedblocks/problem0.pddl",
]


def _check(pair_id: str, tmp_path: Path, time_limit: float = 60.0) -> None:
    p = pair(pair_id)
    task = read_pair(p)
    res = plan(task, time_limit=time_limit)  # the default: lazy GBFS, hAdd+hFF lists, preferred ops
    assert res.solved, (pair_id, res.status, res.reason)
    assert res.stats.total_seconds < time_limit
    ours = validate_plan(task, res.plan)
    assert ours.valid, (pair_id, ours.reason)
    assert ours.cost == res.cost
    val = run_val(p.domain_path, p.problem_path,
                  write_steps([(s.operator, s.objects) for s in res.plan], tmp_path / "plan"))
    assert val.valid, (pair_id, val.reason, val.output[-500:])


@pytest.mark.parametrize("pair_id", CURATED)
def test_curated_pairs_are_solved_and_validated(pair_id: str, tmp_path: Path) -> None:
    _check(pair_id, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("pair_id", [p.id for p in small_pairs()])
def test_every_small_pair_is_solved_and_validated(pair_id: str, tmp_path: Path) -> None:
    _check(pair_id, tmp_path)


def test_the_small_selection_holds_the_curated_pairs() -> None:
    ids = {p.id for p in small_pairs()}
    assert len(ids) >= 80
    assert set(CURATED) <= ids
