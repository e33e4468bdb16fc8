"""Shared test fixtures: the PDDL benchmark set (benchmarks/pddl) and its manifest, a cached
reader of its domains, and a guard that fails any test reaching beyond loopback."""

from __future__ import annotations

import csv
import socket
import warnings
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from unipred_pddl.logic import Domain
from unipred_pddl.pddl_io import PDDLError, read_domain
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


@cache
def read_domain_or_none(path: Path) -> Domain | None:
    """A benchmark domain read once per session (warnings silenced), or None when it does not read."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return read_domain(path)
        except PDDLError:
            return None


_LOOPBACK = ("127.0.0.1", "::1", "localhost")


@pytest.fixture(autouse=True)
def _loopback_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tests never reach beyond loopback (LLM fakes, local servers): any other connection fails."""
    real_connect = socket.socket.connect

    def guarded(self: socket.socket, address: Any) -> Any:
        host = address[0] if isinstance(address, tuple) else address
        if self.family in (socket.AF_INET, socket.AF_INET6) and host not in _LOOPBACK:
            raise AssertionError(f"test tried to connect to non-loopback address {address!r}")
        return real_connect(self, address)

    monkeypatch.setattr(socket.socket, "connect", guarded)
