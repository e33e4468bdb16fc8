"""Benchmark access for the planning tests: pairs, reading (cached) and the small-pair selection."""

from __future__ import annotations

import csv
import re
import warnings
from functools import cache
from pathlib import Path

try:
    from conftest import BENCH, PAIRS, BenchPair
except ImportError:  # pragma: no cover - when tests/ is a package
    from tests.conftest import BENCH, PAIRS, BenchPair

from unipred_pddl.logic import Domain, Task
from unipred_pddl.pddl_io import read_domain, read_problem

VALIDATION = BENCH / "validation"


@cache
def _domain(path: Path) -> Domain:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_domain(path)


@cache
def read_pair(pair: BenchPair) -> Task:
    d = _domain(pair.domain_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Task(d, read_problem(pair.problem_path, d))


def plan_steps(path: Path) -> list[tuple[str, tuple[str, ...]]]:
    """Names of the steps of an IPC plan file (no task needed: unknown names stay in)."""
    steps = []
    for line in path.read_text().splitlines():
        line = line.split(";", 1)[0].strip().lower()
        m = re.fullmatch(r"(?:\d+(?:\.\d*)?:\s*)?\(([^()]*)\)(?:\s*\[[\d.]+\])?", line)
        if m:
            words = m.group(1).split()
            steps.append((words[0], tuple(words[1:])))
    return steps


def write_steps(steps: list[tuple[str, tuple[str, ...]]], path: Path) -> Path:
    path.write_text("".join("(" + " ".join((n, *a)) + ")\n" for n, a in steps))
    return path


def small_pairs() -> list[BenchPair]:
    """FD solved it and its reference plan has at most 60 steps."""
    out = []
    for p in PAIRS:
        if p.fd_result != "solved" or p.fd_plan_path is None:
            continue
        if len(plan_steps(p.fd_plan_path)) <= 60:
            out.append(p)
    return out


def pair(pair_id: str) -> BenchPair:
    for p in PAIRS:
        if p.id == pair_id:
            return p
    raise KeyError(pair_id)


def validation_cases() -> list[dict[str, str]]:
    with open(VALIDATION / "CASES.tsv", newline="") as f:
        return list(csv.DictReader(f, delimiter="\t"))
