"""Every benchmark pair Fast Downward translates is read and round-tripped exactly."""

from __future__ import annotations

import csv
import warnings
from functools import cache
from pathlib import Path

import pytest

try:
    from conftest import BENCH, PAIRS
except ImportError:  # pragma: no cover - when tests/ is a package
    from tests.conftest import BENCH, PAIRS

from unipred_pddl.logic import TRUE, Domain, Task
from unipred_pddl.pddl_io import (
    PDDLError,
    parse_domain,
    parse_problem,
    read_domain,
    read_problem,
    write_domain,
    write_problem,
)


@cache
def _domain(path: Path) -> Domain:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_domain(path)


def _read(pair) -> Task:
    d = _domain(pair.domain_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Task(d, read_problem(pair.problem_path, d))


def test_the_table_has_the_pairs_we_count_on() -> None:
    assert len(PAIRS) == 110
    assert sum(p.fd_translates for p in PAIRS) == 98


@pytest.mark.parametrize("pair", [p for p in PAIRS if p.fd_translates], ids=lambda p: p.id)
def test_fd_translatable_pair_reads_and_round_trips(pair) -> None:
    task = _read(pair)
    d, p = task.domain, task.problem
    assert d.operators and p.goal != TRUE  # something real was read
    wd = write_domain(d)
    d2 = parse_domain(wd, "written-domain.pddl")
    assert d2 == d
    assert write_domain(d2) == wd  # the writer is deterministic
    p2 = parse_problem(write_problem(p, d), d2, "written-problem.pddl")
    assert p2 == p


@pytest.mark.parametrize("pair", [p for p in PAIRS if not p.fd_translates], ids=lambda p: p.id)
def test_pair_fd_rejects_reads_or_raises_located_error(pair) -> None:
    try:
        task = _read(pair)
    except PDDLError as e:
        assert e.line >= 1 and e.column >= 1 and Path(e.file).name in (pair.domain, pair.problem)
        return
    assert parse_domain(write_domain(task.domain)) == task.domain


def test_benchmark_folder_is_the_shared_one() -> None:
    assert (BENCH / "REFERENCE_RESULTS.tsv").exists()


def _notes() -> dict[str, str]:
    with open(BENCH / "REFERENCE_RESULTS.tsv", newline="") as f:
        return {f"{r['dir']}/{r['problem']}": r["note"] for r in csv.DictReader(f, delimiter="\t")}


def test_we_reject_exactly_the_fluent_pairs_fd_rejects() -> None:
    """Of the 12 pairs FD rejects we read the 6 that only trip FD (a type named 'number', a
    missing :init) and reject, located, the 6 that use numeric or object fluents."""
    notes = _notes()
    rejected, read = [], []
    for pair in PAIRS:
        if pair.fd_translates:
            continue
        try:
            _read(pair)
            read.append(pair.id)
        except PDDLError:
            rejected.append(pair.id)
    assert len(rejected) == 6 and len(read) == 6
    assert all("fluents" in notes[i] for i in rejected)
    assert not any("fluents" in notes[i] for i in read)
