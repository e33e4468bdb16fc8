"""Heuristics and search on domains built in code."""

from __future__ import annotations

import math

import pytest
from planning_domains import cells_task, table_clean_task

from unipred_pddl.logic import Exists, Forall, Not, Object, Variable
from unipred_pddl.planning import ground, make_heuristic, plan, validate_plan
from unipred_pddl.planning.search import SearchConfig, search_ground


def _goal_state(gt):
    res = search_ground(gt, SearchConfig("astar", "blind"))
    assert res.solved
    s = gt.init
    idx = gt.operator_index
    for st in res.plan:
        s = gt.successor(s, gt.operators[idx[(st.operator, st.objects)]])
    assert gt.is_goal(s)
    return s, res


@pytest.mark.parametrize("name", ["goalcount", "hadd", "hff", "hadd+hff", "hmax", "blind"])
def test_heuristics_are_zero_in_goal_states(name: str) -> None:
    for task in (table_clean_task(2), cells_task(4, (1,))):
        gt = ground(task)
        s, _ = _goal_state(gt)
        assert make_heuristic(name, gt)(s) == 0


def test_relaxed_heuristics_see_through_a_forall_not_derived_goal() -> None:
    """Goal: table-clear(tab), i.e. forall toy: not on(toy, tab). Every toy must be picked."""
    tab = Object("tab", ("table",))
    from planning_domains import clear

    for n in (1, 2, 3):
        gt = ground(table_clean_task(n, goal=clear(tab)))
        hadd, hff = make_heuristic("hadd", gt), make_heuristic("hff", gt)
        # one pick per toy; hFF is exact on this relaxation (picks need hand-empty: places too)
        assert hff(gt.init) >= n and hadd(gt.init) >= n
        # progress is visible: after picking one toy and placing it elsewhere, h drops
        ops = {op.label: op for op in gt.operators}
        s = gt.successor(gt.successor(gt.init, ops["(pick toy0 tab)"]), ops["(place toy0 shelf)"])
        assert hff(s) < hff(gt.init) and hadd(s) < hadd(gt.init)
        res = plan(table_clean_task(n, goal=clear(tab)), "gbfs", "hff")
        assert res.solved and validate_plan(table_clean_task(n, goal=clear(tab)), res.plan).valid


def test_negative_goal_over_a_negated_derived_atom() -> None:
    # goal: not table-clear(shelf): some toy must be put onto the shelf (needs not-d reasoning)
    from planning_domains import clear

    shelf = Object("shelf", ("table",))
    task = table_clean_task(2, goal=Not(clear(shelf)))
    gt = ground(task)
    assert make_heuristic("hff", gt)(gt.init) == 2  # pick + place
    assert make_heuristic("hadd", gt)(gt.init) >= 2
    res = plan(task, "astar", "goalcount")
    assert res.solved and len(res) == 2


def test_dead_end_detection_is_sound_with_recursive_axioms() -> None:
    # jumping to c3 needs c1..c3 open; toggling can open them, so h is finite ...
    gt = ground(cells_task(4, ()))
    assert math.isfinite(make_heuristic("hff", gt)(gt.init))
    # ... and the planner finds the cheapest way (toggle costs 1..4, jump costs 5)
    res = plan(cells_task(4, ()), "astar", "blind")
    assert res.solved and res.cost == 2 + 3 + 4 + 5


@pytest.mark.parametrize("heuristic", ["goalcount", "blind", "hmax"])
def test_astar_is_optimal_on_a_tiny_domain(heuristic: str) -> None:
    # table clean with 3 toys: 3 x (pick, place elsewhere) + wipe = 7 steps, unit costs
    res = plan(table_clean_task(3), "astar", heuristic)
    assert res.solved and len(res) == 7 and res.cost == 7
    assert res.stats.expanded > 0 and res.stats.evaluated >= res.stats.expanded


@pytest.mark.parametrize("search,heuristic", [("gbfs", "hadd+hff"), ("gbfs", "hff"), ("gbfs", "hadd"),
                                              ("gbfs", "goalcount"), ("astar", "hff"), ("astar", "hadd")])
def test_every_search_and_heuristic_solves_and_validates(search: str, heuristic: str) -> None:
    for task in (table_clean_task(3), cells_task(5, (2,), )):
        for lazy in ((True, False) if search == "gbfs" else (True,)):
            res = plan(task, search, heuristic, lazy=lazy)
            assert res.solved, (search, heuristic, lazy, res.reason)
            rep = validate_plan(task, res.plan)
            assert rep.valid and rep.cost == res.cost


def test_budgets_and_unsolvable() -> None:
    res = plan(table_clean_task(4), "astar", "blind", node_limit=3)
    assert res.status == "budget-exhausted" and "node limit" in res.reason and res.plan is None
    res = plan(table_clean_task(4), "astar", "blind", time_limit=0.0)
    assert res.status == "timeout" and "time limit 0 s reached during grounding" in res.reason
    # the goal needs a toy on the shelf and the shelf clear at once: unsolvable
    from planning_domains import clear, on

    toy0, shelf = Object("toy0", ("toy",)), Object("shelf", ("table",))
    from unipred_pddl.logic import And

    task = table_clean_task(2, goal=And((clear(shelf), on(toy0, shelf))))
    for search in ("gbfs", "astar"):
        res = plan(task, search, "hff")
        assert res.status == "unsolvable"


def test_search_is_deterministic_and_reports_stats() -> None:
    a = plan(table_clean_task(3), "gbfs", "hff")
    b = plan(table_clean_task(3), "gbfs", "hff")
    assert a.plan == b.plan
    st = a.stats
    assert st.generated >= st.expanded > 0 and st.total_seconds >= st.ground_seconds > 0
    assert st.operators > 0 and st.atoms > 0


def test_forall_goal_with_typed_variable() -> None:
    t = Variable("?t", ("toy",))
    from planning_domains import held

    task = table_clean_task(2, goal=Forall((t,), Not(held(t))))
    res = plan(task, "gbfs", "hff")
    assert res.solved and len(res) == 0


def test_importing_the_planner_stays_light() -> None:
    import subprocess
    import sys

    code = ("import sys, unipred_pddl.planning as p; p.plan; p.validate_plan; p.run_val; "
            "print(sorted(m for m in ('torch', 'pymunk', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("pair_id", ["strips/gripper/prob01.pddl", "derived/psr-middle/p02-s23-n2-l3-f70.pddl",
                                     "strips/sokoban-opt08-strips/p03.pddl"])
def test_astar_with_hmax_matches_uniform_cost_search(pair_id: str) -> None:
    from bench_helpers import pair, read_pair

    gt = ground(read_pair(pair(pair_id)))
    blind = search_ground(gt, SearchConfig("astar", "blind"))
    hmax = search_ground(gt, SearchConfig("astar", "hmax"))
    assert blind.solved and hmax.solved and hmax.cost == blind.cost
    assert hmax.stats.expanded <= blind.stats.expanded
    assert make_heuristic("hmax", gt)(gt.init) <= blind.cost


def test_plans_do_not_depend_on_the_hash_seed() -> None:
    import os
    import subprocess
    import sys

    from bench_helpers import pair

    p = pair("derived/optical-telegraphs/p01-opt2.pddl")
    code = ("import sys, warnings; warnings.simplefilter('ignore')\n"
            "from unipred_pddl.pddl_io import read_task\nfrom unipred_pddl.planning import plan\n"
            f"r = plan(read_task({str(p.domain_path)!r}, {str(p.problem_path)!r}))\n"
            "print(r.stats.expanded, ' '.join(map(str, r.plan)))")
    outs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("1", "2")}
    assert len(outs) == 1 and "(" in outs.pop()


@pytest.mark.parametrize("name", ["hadd", "hmax"])  # (hFF depends on supporter tie-breaking)
def test_bucket_and_heap_explorations_agree(name: str) -> None:
    import random

    from bench_helpers import pair, read_pair

    for task in (cells_task(6, (2, 4)), read_pair(pair("derived/psr-middle/p02-s23-n2-l3-f70.pddl")),
                 read_pair(pair("strips/elevators-opt08-strips/p02.pddl"))):
        gt = ground(task)
        h = make_heuristic(name, gt, "cost")
        rng = random.Random(3)
        s = gt.init
        for _ in range(15):
            h.rx.int_costs = True
            a = h(s)
            h.rx.int_costs = False
            assert h(s) == a
            succ = gt.applicable(s)
            if not succ:
                break
            s = gt.successor(s, rng.choice(succ))


def test_random_tie_breaking_varies_the_choice_and_a_seed_repeats_its_plan() -> None:
    """Two clear tables, the goal "some table is wiped": either wipe is an equally good choice.
    The fixed order always takes the first; a seed takes one at random (the relaxed plan's
    supporter, and with it the preferred operator), and the same seed takes the same one."""
    from planning_domains import wiped

    x = Variable("?x", ("table",))
    task = table_clean_task(0, goal=Exists((x,), wiped(x)))
    gt = ground(task)
    fixed = search_ground(gt, SearchConfig("gbfs", "hff", 20.0))
    chosen = set()
    for seed in range(8):
        res = search_ground(gt, SearchConfig("gbfs", "hff", 20.0, random_seed=seed))
        again = search_ground(gt, SearchConfig("gbfs", "hff", 20.0, random_seed=seed))
        assert res.status == "solved" and res.plan == again.plan and len(res.plan) == 1
        assert validate_plan(task, res.plan).valid
        chosen.add(res.plan[0].objects[0])
    assert chosen == {"tab", "shelf"}
    assert fixed.plan == search_ground(gt, SearchConfig("gbfs", "hff", 20.0)).plan
