"""Shared test fixtures: where the external PDDL benchmarks live, and their manifest."""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _find_benchmarks() -> Path:
    env = os.environ.get("UNIPRED_BENCHMARKS")
    candidates = [Path(env)] if env else []
    candidates += [REPO.parent / "shared" / "benchmarks" / "pddl", REPO / "shared" / "benchmarks" / "pddl"]
    for c in candidates:
        if (c / "MANIFEST.tsv").exists():
            return c
    raise RuntimeError(
        "external PDDL benchmarks not found: expected ../shared/benchmarks/pddl beside the checkout "
        "(or set UNIPRED_BENCHMARKS)"
    )


BENCH = _find_benchmarks()


@dataclass(frozen=True)
class BenchPair:
    dir: str
    domain: str
    problem: str
    fd_result: str  # solved | translate-error | unsupported | timeout | search-timeout
    plan_cost: int | None

    @property
    def domain_path(self) -> Path:
        return BENCH / self.dir / self.domain

    @property
    def problem_path(self) -> Path:
        return BENCH / self.dir / self.problem

    @property
    def fd_plan_path(self) -> Path | None:
        p = BENCH / "plans-fd" / self.dir / (Path(self.problem).stem + ".plan")
        return p if p.exists() else None

    @property
    def id(self) -> str:
        return f"{self.dir}/{self.problem}"

    @property
    def fd_translates(self) -> bool:
        return self.fd_result not in ("translate-error", "unsupported")


def load_pairs() -> list[BenchPair]:
    with open(BENCH / "REFERENCE_RESULTS.tsv", newline="") as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    out = []
    for r in rows:
        cost = r["plan_cost"].split()[0] if r["plan_cost"].strip() else ""
        out.append(BenchPair(r["dir"], r["domain"], r["problem"], r["fd_lama_first"],
                             int(cost) if cost.isdigit() else None))
    return out


PAIRS = load_pairs()


@pytest.fixture(scope="session")
def bench_dir() -> Path:
    return BENCH
