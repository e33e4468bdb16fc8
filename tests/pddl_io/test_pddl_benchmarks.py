"""Every benchmark pair Fast Downward translates is read and round-tripped exactly."""

from __future__ import annotations

import csv
import os
import warnings
from functools import cache
from pathlib import Path

import pytest

try:
    from conftest import BENCH, PAIRS, REPO
except ImportError:  # pragma: no cover - when tests/ is a package
    from tests.conftest import BENCH, PAIRS, REPO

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
from unipred_pddl.pddl_io.bench import BENCHMARKS_ENV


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


def test_benchmark_folder_ships_with_the_repository() -> None:
    assert (BENCH / "REFERENCE_RESULTS.tsv").exists()
    if BENCHMARKS_ENV not in os.environ:
        assert BENCH == REPO / "benchmarks" / "pddl"


def test_the_environment_variable_points_at_a_copy_and_a_wrong_one_is_bad_input(monkeypatch: pytest.MonkeyPatch,
                                                                                 tmp_path: Path) -> None:
    from unipred_pddl.errors import InputError
    from unipred_pddl.eval.bench_pddl import find_benchmarks as for_bench_pddl
    from unipred_pddl.pddl_io.bench import find_benchmarks

    monkeypatch.setenv(BENCHMARKS_ENV, str(BENCH))
    assert find_benchmarks() == BENCH == for_bench_pddl()
    monkeypatch.setenv(BENCHMARKS_ENV, str(tmp_path))
    with pytest.raises(InputError, match=r"no MANIFEST\.tsv there"):
        find_benchmarks()
    with pytest.raises(SystemExit, match="benchmarks not found"):
        for_bench_pddl()


def test_every_copied_file_has_a_source_and_the_readme_names_each_source() -> None:
    """SOURCES.tsv lists every file copied from elsewhere; what is not listed there is ours (the
    manifests, Fast Downward's reference plans, the validation cases). The README names every
    source repository with what is known of its licence."""
    with open(BENCH / "SOURCES.tsv", newline="") as f:
        sources = list(csv.DictReader(f, delimiter="\t"))
    listed = {r["dest"] for r in sources}
    ours = {"MANIFEST.tsv", "README.md", "REFERENCE_RESULTS.tsv", "SOURCES.tsv", "validation/CASES.tsv"}
    files = {p.relative_to(BENCH).as_posix() for p in BENCH.rglob("*") if p.is_file()}
    unlisted = sorted(f for f in files - listed - ours if not f.startswith("plans-fd/"))
    assert not unlisted
    assert listed <= files
    for r in sources:
        assert (BENCH / r["dest"]).stat().st_size == int(r["bytes"]), r["dest"]
    readme = (BENCH / "README.md").read_text()
    for repo in {r["repo"] for r in sources}:
        assert f"github.com/{repo}" in readme, repo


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
