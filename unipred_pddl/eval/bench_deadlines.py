"""Deadlines of ``unipred plan`` on hard tasks, and grounding time of large disjunctions.

Two measurements:

``timeouts`` (default): every planner (``gbfs``, ``astar``, ``fd`` and one unified-planning
engine when installed) on ten hard tasks — five benchmark pairs the built-in planner does not
solve quickly and five generated ones (large blocksworld, an action with millions of
groundings, disjunctions whose DNF is exponential) — each as its own ``unipred plan --timeout T
--json`` process. One table row per planner: how many tasks were solved, timed out or otherwise
ended, and the maximum and median wall time of the process (the deadline holds when the maximum
is at most T plus 10% plus 0.5 s, plus the interpreter's start-up).

``disjunctions``: grounding time (read + ground) and a validated plan for two generated families
of disjunctive preconditions, ``or`` of k conjunctions of m atoms and ``and`` of k ``or``s of two
conjunctions of m atoms (whose DNF has 2^k disjuncts); ``--compare-with DIR`` runs the same
tasks with the package found in DIR (an older checkout) side by side.

    python -m unipred_pddl.eval.bench_deadlines [timeouts|disjunctions] [--timeout 5]
        [--planners gbfs,astar,fd,up:fast-downward] [--compare-with DIR] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

HARD_BENCHMARKS = (
    "adl/termes-opt18-strips/p03.pddl",
    "adl/termes-opt18-strips/p02.pddl",
    "derived/optical-telegraphs/p05-opt6.pddl",
    "derived/philosophers/p05-phil6.pddl",
    "adl/tidybot-opt11-strips/p02.pddl",
)


# --------------------------------------------------------------------------- generated tasks


def blocksworld(n: int, seed: int = 0) -> tuple[str, str]:
    """The 4-operator blocksworld with ``n`` blocks in random towers, to be rebuilt into others."""
    rng = random.Random(seed)
    domain = """(define (domain blocksworld) (:requirements :strips)
  (:predicates (on ?x ?y) (ontable ?x) (clear ?x) (handempty) (holding ?x))
  (:action pick-up :parameters (?x) :precondition (and (clear ?x) (ontable ?x) (handempty))
    :effect (and (not (ontable ?x)) (not (clear ?x)) (not (handempty)) (holding ?x)))
  (:action put-down :parameters (?x) :precondition (holding ?x)
    :effect (and (not (holding ?x)) (clear ?x) (handempty) (ontable ?x)))
  (:action stack :parameters (?x ?y) :precondition (and (holding ?x) (clear ?y))
    :effect (and (not (holding ?x)) (not (clear ?y)) (clear ?x) (handempty) (on ?x ?y)))
  (:action unstack :parameters (?x ?y) :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (clear ?y) (not (clear ?x)) (not (handempty)) (not (on ?x ?y)))))
"""

    def towers() -> list[str]:
        blocks = [f"b{i}" for i in range(n)]
        rng.shuffle(blocks)
        facts: list[str] = []
        tower: list[str] = []
        for b in blocks:
            if tower and rng.random() < 0.7:
                facts.append(f"(on {b} {tower[-1]})")
            else:
                if tower:
                    facts.append(f"(clear {tower[-1]})")
                facts.append(f"(ontable {b})")
                tower = []
            tower.append(b)
        facts.append(f"(clear {tower[-1]})")
        return facts

    init = [*towers(), "(handempty)"]
    goal = [f for f in towers() if f.startswith("(on ")]
    objects = " ".join(f"b{i}" for i in range(n))
    problem = (f"(define (problem bw-{n}) (:domain blocksworld) (:objects {objects})\n"
               f"  (:init {' '.join(init)})\n  (:goal (and {' '.join(goal)})))\n")
    return domain, problem


def four_ary(n: int) -> tuple[str, str]:
    """An action over four objects whose precondition prunes nothing: ``n**4`` ground instances."""
    domain = """(define (domain four-ary) (:requirements :strips :typing) (:types obj)
  (:predicates (free ?x - obj) (linked ?a ?b ?c ?d - obj))
  (:action link :parameters (?a ?b ?c ?d - obj)
    :precondition (and (free ?a) (free ?b) (free ?c) (free ?d)) :effect (linked ?a ?b ?c ?d)))
"""
    objects = " ".join(f"o{i}" for i in range(n))
    init = " ".join(f"(free o{i})" for i in range(n))
    problem = (f"(define (problem four-ary-{n}) (:domain four-ary) (:objects {objects} - obj)\n"
               f"  (:init {init})\n  (:goal (linked o0 o1 o2 o3)))\n")
    return domain, problem


def or_of_conjunctions(k: int, m: int) -> tuple[str, str]:
    """Propositional: ``fire`` needs ``(or (and p_i_1 .. p_i_m) ...)`` over k conjunctions; every
    ``p`` has its own setter action."""
    atoms = [f"p{i}-{j}" for i in range(k) for j in range(m)]
    pre = "(or " + " ".join("(and " + " ".join(f"(p{i}-{j})" for j in range(m)) + ")" for i in range(k)) + ")"
    return _propositional(atoms, pre, "or-of-and", k, m)


def and_of_ors(k: int, m: int) -> tuple[str, str]:
    """Propositional: ``fire`` needs ``(and (or (and a_i_1 .. a_i_m) (and b_i_1 .. b_i_m)) ...)`` over
    i < k: its DNF has 2^k disjuncts of k*m atoms."""
    atoms = [f"{c}{i}-{j}" for c in "ab" for i in range(k) for j in range(m)]
    pre = "(and " + " ".join(
        "(or " + " ".join("(and " + " ".join(f"({c}{i}-{j})" for j in range(m)) + ")" for c in "ab") + ")"
        for i in range(k)) + ")"
    return _propositional(atoms, pre, "and-of-or", k, m)


def _propositional(atoms: list[str], precondition: str, name: str, k: int, m: int) -> tuple[str, str]:
    preds = " ".join(f"({a})" for a in atoms)
    setters = "\n".join(f"  (:action set-{a} :parameters () :precondition (ready) :effect ({a}))" for a in atoms)
    domain = (f"(define (domain {name}) (:requirements :adl)\n  (:predicates {preds} (ready) (done))\n"
              f"  (:action fire :parameters () :precondition {precondition} :effect (done))\n{setters})\n")
    problem = f"(define (problem {name}-{k}-{m}) (:domain {name}) (:init (ready)) (:goal (done)))\n"
    return domain, problem


GENERATED = {
    "blocksworld-60": lambda: blocksworld(60),
    "blocksworld-150": lambda: blocksworld(150),
    "four-ary-80 (41M groundings)": lambda: four_ary(80),
    "four-ary-45 (4.1M groundings)": lambda: four_ary(45),
    "and-of-or k=40 m=20": lambda: and_of_ors(40, 20),
}


def write_pair(folder: Path, name: str, pair: tuple[str, str]) -> tuple[Path, Path]:
    slug = "".join(c if c.isalnum() else "-" for c in name.split(" (")[0])
    d, p = folder / f"{slug}-domain.pddl", folder / f"{slug}-problem.pddl"
    d.write_text(pair[0])
    p.write_text(pair[1])
    return d, p


# --------------------------------------------------------------------------- timeouts


@dataclass
class Run:
    task: str
    planner: str
    status: str
    wall_s: float
    exit_code: int
    message: str = ""


def run_plan(domain: Path, problem: Path, planner: str, timeout: float, env: dict[str, str]) -> tuple[str, float, int,
                                                                                                       str]:
    """One ``unipred plan`` process: its status, wall time, exit code and message."""
    cmd = [sys.executable, "-m", "unipred_pddl.cli", "plan", str(domain), str(problem), "--planner", planner,
           "--timeout", f"{timeout:g}", "--json"]
    t0 = time.monotonic()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout * 6 + 30, env=env)
    except subprocess.TimeoutExpired:
        return "hung (killed)", time.monotonic() - t0, -1, ""
    wall = time.monotonic() - t0
    try:
        out = json.loads(proc.stdout.strip().splitlines()[-1])
        return str(out.get("status")), wall, proc.returncode, str(out.get("message") or out.get("error") or "")
    except (json.JSONDecodeError, IndexError):
        return "no-json", wall, proc.returncode, (proc.stderr.strip().splitlines() or [""])[-1]


def default_planners() -> list[str]:
    planners = ["gbfs", "astar", "fd"]
    try:
        from ..planning.up_bridge import oneshot_planners

        if "fast-downward" in oneshot_planners():
            planners.append("up:fast-downward")
    except Exception:  # unified-planning missing: the table has no UP row
        pass
    return planners


def timeouts(args: argparse.Namespace) -> list[Run]:
    from ..pddl_io.bench import find_benchmarks

    bench = find_benchmarks()
    folder = Path(args.out or tempfile.mkdtemp(prefix="unipred-deadlines-"))
    folder.mkdir(parents=True, exist_ok=True)
    tasks: list[tuple[str, Path, Path]] = []
    manifest = {f"{r.split(chr(9))[0]}/{r.split(chr(9))[2]}": r.split("\t")
                for r in (bench / "MANIFEST.tsv").read_text().splitlines()[1:]}
    for pair in HARD_BENCHMARKS:
        folder_name, domain_name, problem_name = manifest[pair]
        tasks.append((pair, bench / folder_name / domain_name, bench / folder_name / problem_name))
    for name, make in GENERATED.items():
        tasks.append((name, *write_pair(folder, name, make())))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    runs: list[Run] = []
    for planner in args.planners.split(",") if args.planners else default_planners():
        for name, d, p in tasks:
            status, wall, code, message = run_plan(d, p, planner, args.timeout, env)
            runs.append(Run(name, planner, status, wall, code, message))
            print(f"{planner:18} {name:42} {status:14} {wall:6.2f} s  exit {code}  {message[:70]}", flush=True)
    print()
    print(timeout_table(runs, args.timeout))
    return runs


def timeout_table(runs: list[Run], timeout: float) -> str:
    bound = timeout * 1.1 + 0.5
    lines = [f"| planner | tasks | solved | timeout | other | max wall s | median wall s | max <= {bound:g} s |",
             "|---|---|---|---|---|---|---|---|"]
    for planner in dict.fromkeys(r.planner for r in runs):
        rs = [r for r in runs if r.planner == planner]
        walls = [r.wall_s for r in rs]
        solved = sum(r.status == "solved" for r in rs)
        timed = sum(r.status == "timeout" for r in rs)
        ok = "yes" if max(walls) <= bound else "no"
        lines.append(f"| {planner} | {len(rs)} | {solved} | {timed} | {len(rs) - solved - timed} | {max(walls):.2f} | "
                     f"{statistics.median(walls):.2f} | {ok} |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- disjunctions

_GROUND_AND_PLAN = """
import json, sys, time
from unipred_pddl.pddl_io import read_task
from unipred_pddl.planning import ground, plan, validate_plan
t0 = time.perf_counter()
task = read_task(sys.argv[1], sys.argv[2])
t1 = time.perf_counter()
gt = ground(task)
t2 = time.perf_counter()
res = plan(task, time_limit=float(sys.argv[3]))
valid = validate_plan(task, res.plan).valid if res.solved else None
print(json.dumps({"read": t1 - t0, "ground": t2 - t1, "status": res.status, "valid": valid,
                  "operators": len(gt.operators), "aux_atoms": gt.stats.aux_atoms}))
"""

FAMILIES = {
    "or-of-and": (or_of_conjunctions, [(10, 10), (20, 40), (40, 80), (60, 160)]),
    "and-of-or": (and_of_ors, [(4, 4), (8, 8), (16, 8), (32, 8)]),
}


def _ground_once(d: Path, p: Path, pythonpath: str, limit: float) -> dict[str, object]:
    env = {**os.environ, "PYTHONPATH": pythonpath, "OMP_NUM_THREADS": "1"}
    try:
        proc = subprocess.run([sys.executable, "-c", _GROUND_AND_PLAN, str(d), str(p), f"{limit:g}"],
                              capture_output=True, text=True, timeout=limit * 3 + 30, env=env)
    except subprocess.TimeoutExpired:
        return {"status": f"> {limit * 3 + 30:g} s"}
    try:
        return dict(json.loads(proc.stdout.strip().splitlines()[-1]))
    except (json.JSONDecodeError, IndexError):
        return {"status": "error: " + (proc.stderr.strip().splitlines() or [""])[-1][:60]}


def disjunctions(args: argparse.Namespace) -> None:
    here = str(Path(__file__).resolve().parents[2])
    folder = Path(args.out or tempfile.mkdtemp(prefix="unipred-disjunctions-"))
    folder.mkdir(parents=True, exist_ok=True)
    versions = [("this", here)] + ([("compared", str(Path(args.compare_with).resolve()))] if args.compare_with else [])
    head = "| family | k | m | " + " | ".join(f"{v} ground s | {v} plan" for v, _ in versions) + " |"
    print(head)
    print("|" + "---|" * (3 + 2 * len(versions)))
    for family, (make, sizes) in FAMILIES.items():
        for k, m in sizes:
            d, p = write_pair(folder, f"{family}-{k}-{m}", make(k, m))
            cells = []
            for _, path in versions:
                r = _ground_once(d, p, path, args.timeout * 12)
                ground_s = f"{float(str(r['ground'])):.3f}" if "ground" in r else "-"
                v = r.get("valid")
                valid = "valid" if v is True else "INVALID" if v is False else "-"
                cells.append(f"{ground_s} | {r.get('status')} {valid}")
            print(f"| {family} | {k} | {m} | " + " | ".join(cells) + " |", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", nargs="?", default="timeouts", choices=["timeouts", "disjunctions"])
    ap.add_argument("--timeout", type=float, default=5.0, help="--timeout of every unipred plan run (s)")
    ap.add_argument("--planners", default="", help="comma-separated (default gbfs,astar,fd and up:fast-downward)")
    ap.add_argument("--compare-with", default="", help="disjunctions: also run the package in this folder")
    ap.add_argument("--out", default="", help="folder for the generated PDDL files (default: a temporary one)")
    ap.add_argument("--json", type=Path, help="timeouts: also write the runs as JSON")
    args = ap.parse_args(argv)
    if args.what == "disjunctions":
        disjunctions(args)
        return 0
    runs = timeouts(args)
    if args.json:
        args.json.write_text(json.dumps([r.__dict__ for r in runs], indent=1))
    return 0 if max(r.wall_s for r in runs) <= args.timeout * 1.1 + 0.5 else 1


if __name__ == "__main__":
    raise SystemExit(main())
