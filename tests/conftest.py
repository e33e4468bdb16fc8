"""Shared test fixtures: the PDDL benchmark set (benchmarks/pddl) and its manifest."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import pytest

from unipred_pddl.pddl_io.bench import find_benchmarks

REPO = Path(__file__).resolve().parents[1]
BENCH = find_benchmarks()  # benchmarks/pddl in the repository, or $UNIPRED_BENCHMARKS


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
