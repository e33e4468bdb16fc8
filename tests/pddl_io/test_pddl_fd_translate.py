"""Semantic check of read + write: Fast Downward's translator gives the same task for our
written files as for the originals (same variables, facts, operators, axioms, task size)."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

try:
    from conftest import PAIRS
except ImportError:  # pragma: no cover - when tests/ is a package
    from tests.conftest import PAIRS

from unipred_pddl.pddl_io import read_domain, read_problem, write_domain, write_problem

STATS = ("variables", "derived variables", "facts", "goal facts", "operators", "axioms", "task size")
DEFAULT = {"strips/blocks/probBLOCKS-4-0.pddl", "adl/airport-adl/p01-airport1-p1.pddl",
           "derived/philosophers/p01-phil2.pddl"}


def _translate(domain: Path, problem: Path, tmp: Path) -> dict[str, str | None]:
    r = subprocess.run([sys.executable, "-m", "fast_downward.translate", str(domain), str(problem),
                        "--sas-file", str(tmp / "out.sas")], capture_output=True, text=True, timeout=300,
                       cwd=tmp)
    assert r.returncode == 0, (r.stdout + r.stderr)[-2000:]
    out = r.stdout + r.stderr
    found = {k: re.search(rf"Translator {k}: (\d+)", out) for k in STATS}
    return {k: m.group(1) if m else None for k, m in found.items()}


def _check(pair, tmp: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = read_domain(pair.domain_path)
        p = read_problem(pair.problem_path, d)
    (tmp / "d.pddl").write_text(write_domain(d))
    (tmp / "p.pddl").write_text(write_problem(p, d))
    original = _translate(pair.domain_path, pair.problem_path, tmp)
    assert original["operators"] is not None
    assert _translate(tmp / "d.pddl", tmp / "p.pddl", tmp) == original


@pytest.mark.parametrize("pair", [p for p in PAIRS if p.id in DEFAULT], ids=lambda p: p.id)
def test_fd_translates_our_output_to_the_same_task(pair, tmp_path: Path) -> None:
    _check(pair, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("pair", [p for p in PAIRS if p.fd_translates and p.id not in DEFAULT], ids=lambda p: p.id)
def test_fd_translates_our_output_to_the_same_task_all(pair, tmp_path: Path) -> None:
    _check(pair, tmp_path)
