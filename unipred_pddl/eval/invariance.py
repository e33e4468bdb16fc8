"""How a learned model's classifiers read moved copies of its own training scenes.

    python -m unipred_pddl.eval.invariance RUN [--shift DX,DY ...] [--states N] [--json OUT]

A predicate such as "the toy is in the box" or "the item is on the board" is a relation: moving the
whole scene leaves it unchanged. For every shift, each training state of the run (its ``data/``
folder) is copied with every object moved by (DX, DY): the features named ``x`` and ``y`` (the
position convention of docs/dataset.md) and every point set. Crops are left as they are: they are
cut around each object, so a moved object shows the same crop. Then each learned (basic)
predicate's classifier grounds both copies, and the report counts the atoms whose truth differs,
per predicate and in all. The given predicates are not learned and are not counted.

A shift moves objects where the training scenes never had them; a classifier that reads absolute
positions errs there. Features that are positions under another name (an x coordinate called
``divider``) do not move, so domains with such features get a scene that is not a translation
and should not be judged by this check.

Reads only the run folder (model and dataset): nothing of the environment or its oracle.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import replace
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from unipred_pddl.data import State, load_dataset
from unipred_pddl.logic import Predicate

DEFAULT_SHIFTS = ((5.0, 0.0), (0.0, 5.0), (-3.0, 4.0), (20.0, 20.0))


def translated(state: State, dx: float, dy: float) -> State:
    """``state`` with every object moved by (dx, dy): features ``x``/``y`` and point sets."""
    feats: dict[str, np.ndarray] = {}
    for o in state.objects:
        names = state.feature_names[o.type]
        f = np.array(state.features[o.name], dtype=np.float32, copy=True)
        if "x" in names:
            f[names.index("x")] += dx
        if "y" in names:
            f[names.index("y")] += dy
        feats[o.name] = f
    points = {n: (np.asarray(p, np.float32) + np.array([dx, dy], np.float32)) for n, p in state.points.items()}
    return replace(state, features=feats, points=points, image=None)


def invariance_report(run: Path, shifts: Sequence[tuple[float, float]] = DEFAULT_SHIFTS,
                      max_states: int | None = 2000) -> dict[str, Any]:
    """Per shift and per learned predicate: atoms grounded in the training states, and how many of
    them change truth value in the shifted copies."""
    from unipred_pddl.learning.model import LearnedModel

    model = LearnedModel.load(Path(run) / "model")
    ds = load_dataset(Path(run) / "data")
    states = [s for traj in ds.trajectories for s in traj.states]
    if max_states is not None and len(states) > max_states:
        keep = np.linspace(0, len(states) - 1, max_states).astype(int)
        states = [states[i] for i in keep]
    rows = []
    for dx, dy in shifts:
        per: dict[str, dict[str, int]] = {}
        moved = [translated(s, dx, dy) for s in states]
        for basic in model.basics:
            name, grounder = basic.predicate.name, basic.grounder()
            before, after = grounder(states), grounder(moved)
            atoms = sum(_groundings(s, model, basic.predicate) for s in states)
            differ = sum(len(_keys(a) ^ _keys(b)) for a, b in zip(before, after, strict=True))
            per[name] = {"atoms": atoms, "differ": differ}
        atoms = sum(v["atoms"] for v in per.values())
        differ = sum(v["differ"] for v in per.values())
        rows.append({"shift": [dx, dy], "atoms": atoms, "differ": differ,
                     "percent": 100.0 * differ / atoms if atoms else 0.0, "predicates": per})
    return {"run": str(run), "states": len(states), "shifts": rows}


def _keys(atoms: frozenset[Any]) -> set[tuple[str, ...]]:
    return {a.key for a in atoms}


def _groundings(state: State, model: Any, pred: Predicate) -> int:
    """How many typed tuples of distinct objects ``pred`` has in ``state`` (its atoms, true or false)."""
    pools = [[o.name for o in state.objects if any(model.hierarchy.is_subtype(o.type, t) for t in v.types)]
             for v in pred.parameters]
    return sum(1 for combo in product(*pools) if len(set(combo)) == len(combo))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--shift", action="append", default=None, metavar="DX,DY",
                    help="a translation of every object (repeatable; default: 5,0  0,5  -3,4  20,20)")
    ap.add_argument("--states", type=int, default=2000, help="training states checked at most (evenly spread)")
    ap.add_argument("--json", type=Path, default=None, help="also write the report here")
    args = ap.parse_args(argv)
    shifts = DEFAULT_SHIFTS if not args.shift else tuple(
        (float(a), float(b)) for a, b in (s.split(",") for s in args.shift))
    rep = invariance_report(args.run, shifts, args.states)
    print(f"{rep['run']}: {rep['states']} training states")
    print("| shift | atoms | differ | % |\n|---|---:|---:|---:|")
    for r in rep["shifts"]:
        print(f"| {r['shift'][0]:g}, {r['shift'][1]:g} | {r['atoms']} | {r['differ']} | {r['percent']:.3f} |")
    worst: dict[str, int] = {}
    for r in rep["shifts"]:
        for name, v in r["predicates"].items():
            worst[name] = max(worst.get(name, 0), v["differ"])
    for name, d in sorted(worst.items(), key=lambda kv: -kv[1]):
        if d:
            print(f"  {name}: up to {d} atoms differ")
    if args.json is not None:
        args.json.write_text(json.dumps(rep, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
