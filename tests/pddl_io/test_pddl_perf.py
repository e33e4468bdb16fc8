"""Reading is fast enough for a CLI that must beat Fast Downward end to end on small tasks."""

from __future__ import annotations

import time
import warnings

import pytest

try:
    from conftest import BENCH
except ImportError:  # pragma: no cover - when tests/ is a package
    from tests.conftest import BENCH

from unipred_pddl.pddl_io import read_domain, read_problem

SMALL = [("strips/blocks", "domain.pddl", "probBLOCKS-4-0.pddl"), ("strips/gripper", "domain.pddl", "prob01.pddl"),
         ("adl/miconic-simpleadl", "domain.pddl", "s1-0.pddl"), ("derived/psr-middle", "domain.pddl",
                                                                  "p01-s17-n2-l2-f30.pddl")]


# A timing check: outside the default suite, whose results must not depend on the machine's load
# (on 2 shared cores CPU time grows with cache contention too); `make test-all` runs it on a quiet
# machine, `make bench-pddl` reports read times.
@pytest.mark.slow
@pytest.mark.parametrize(("folder", "domain", "problem"), SMALL, ids=[s[0] for s in SMALL])
def test_small_domain_and_problem_read_in_under_20_ms(folder: str, domain: str, problem: str) -> None:
    dpath, ppath = BENCH / folder / domain, BENCH / folder / problem
    best = float("inf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(5):
            t = time.process_time()  # CPU time: other jobs on the machine do not count against us
            read_problem(ppath, read_domain(dpath))
            best = min(best, time.process_time() - t)
    assert best < 0.020, f"{folder}: {best * 1e3:.1f} ms"
