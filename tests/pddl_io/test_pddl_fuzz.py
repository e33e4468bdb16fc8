"""Property: a mutated benchmark file, or a soup of PDDL tokens, either reads (and then round-trips) or
raises PDDLError, in bounded time.

Mutations work on tokens (drop, duplicate, swap, replace) and parentheses (insert either), plus a
little junk text; soups draw keywords, names, variables, numbers and parentheses at random. Nothing
may escape as another exception type: the reader reports only input errors as PDDLError, so any
other exception is a bug of the reader. The default run is small; the slow test runs 10,000
examples with a 5 s deadline each (and an alarm that fails a hanging example).
"""

from __future__ import annotations

import re
import signal
import time
import warnings
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

try:
    from conftest import BENCH, PAIRS, read_domain_or_none
except ImportError:  # pragma: no cover - when tests/ is a package
    from tests.conftest import BENCH, PAIRS, read_domain_or_none

from unipred_pddl.pddl_io import PDDLError, parse_domain, parse_problem, write_domain, write_problem

TOKEN = re.compile(r";[^\n]*|\(|\)|[^\s()]+")
DATA = Path(__file__).parent / "data"

SMALL = [
    ("strips/blocks", "domain.pddl", "probBLOCKS-4-0.pddl"),
    ("strips/gripper", "domain.pddl", "prob01.pddl"),
    ("strips/elevators-opt08-strips", "domain.pddl", "p01.pddl"),
    ("adl/miconic-simpleadl", "domain.pddl", "s1-0.pddl"),
    ("adl/assembly", "domain.pddl", "prob01.pddl"),
    ("derived/philosophers", "domain.pddl", "p01-phil2.pddl"),
    ("derived/psr-middle", "domain.pddl", "p01-s17-n2-l2-f30.pddl"),
]




def _sources(pairs: list[tuple[Path, Path]]) -> list[tuple[str, list[str], Path | None]]:
    """(file name, tokens, domain path for problems)."""
    out: list[tuple[str, list[str], Path | None]] = []
    seen: set[Path] = set()
    for dpath, ppath in pairs:
        if dpath not in seen:
            seen.add(dpath)
            out.append((dpath.name, TOKEN.findall(dpath.read_text()), None))
        if read_domain_or_none(dpath) is not None:
            out.append((ppath.name, TOKEN.findall(ppath.read_text()), dpath))
    return out


SMALL_SOURCES = _sources([(BENCH / d / a, BENCH / d / b) for d, a, b in SMALL]
                         + [(DATA / "features.pddl", DATA / "features-p1.pddl")])

MUTATION = st.tuples(st.sampled_from(["drop", "dup", "swap", "repl", "lpar", "rpar", "junk"]),
                     st.integers(0, 1 << 20), st.integers(0, 1 << 20), st.text(max_size=4))


def _mutate(tokens: list[str], mutations: list[tuple[str, int, int, str]]) -> str:
    toks = list(tokens)
    for op, i, j, junk in mutations:
        if not toks:
            toks = ["("]
        i, j = i % len(toks), j % len(toks)
        if op == "drop":
            del toks[i]
        elif op == "dup":
            toks.insert(i, toks[i])
        elif op == "swap":
            toks[i], toks[j] = toks[j], toks[i]
        elif op == "repl":
            toks[i] = toks[j]
        elif op == "lpar":
            toks.insert(i, "(")
        elif op == "rpar":
            toks.insert(i, ")")
        else:
            toks.insert(i, junk)
    return "\n".join(toks)


def _check(name: str, text: str, domain_path: Path | None) -> str:
    """Read ``text``; ``"read"`` (and it round-trips) or ``"PDDLError"`` (located inside the text)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if domain_path is None:
                d = parse_domain(text, name)
                assert parse_domain(write_domain(d)) == d
            else:
                dom = read_domain_or_none(domain_path)
                assert dom is not None
                p = parse_problem(text, dom, name)
                assert parse_problem(write_problem(p), dom) == p
        except PDDLError as e:
            assert e.file == name and e.message
            assert 1 <= e.line <= text.count("\n") + 1 and e.column >= 1
            return "PDDLError"
    return "read"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(which=st.integers(0, len(SMALL_SOURCES) - 1), mutations=st.lists(MUTATION, min_size=1, max_size=5))
def test_mutated_small_files_read_or_raise_pddl_error(which: int, mutations: list) -> None:
    name, tokens, domain_path = SMALL_SOURCES[which]
    _check(name, _mutate(tokens, mutations), domain_path)


SOUP_WORDS = ["(", ")", "(", ")", "define", "domain", "problem", ":domain", ":requirements", ":strips", ":typing",
              ":types", ":constants", ":predicates", ":functions", ":derived", ":action", ":parameters",
              ":precondition", ":effect", ":objects", ":init", ":goal", ":metric", "minimize", "total-cost",
              "increase", "and", "or", "not", "imply", "exists", "forall", "when", "either", "=", "-", "object",
              "number", "t", "u", "a", "b", "p", "q", "?x", "?y", "?", "1", "-2", "0.5", ";c\n", "\n", "\t"]
SOUP = st.lists(st.sampled_from(SOUP_WORDS) | st.text(max_size=3), max_size=60).map(" ".join)
SOUP_DOMAIN = DATA / "features.pddl"


@contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    """Fail an example that does not finish within ``seconds`` (hypothesis's deadline only judges
    examples that finish)."""
    def hang(signum: int, frame: object) -> None:
        raise TimeoutError(f"example still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, hang)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _fuzz_case(data: st.DataObject, sources: list[tuple[str, list[str], Path | None]]) -> tuple[str, str, Path | None]:
    """A mutated source file (three times in four) or a token soup read as a domain or a problem."""
    if data.draw(st.integers(0, 3)) < 3:
        name, tokens, domain_path = sources[data.draw(st.integers(0, len(sources) - 1))]
        return name, _mutate(tokens, data.draw(st.lists(MUTATION, min_size=1, max_size=8))), domain_path
    soup = data.draw(SOUP)
    if data.draw(st.booleans()):
        return "soup-domain.pddl", "(define (domain s) " + soup + ")", None
    return "soup-problem.pddl", "(define (problem s) (:domain features) " + soup + ")", SOUP_DOMAIN


@pytest.mark.slow
def test_10000_mutated_benchmark_files_and_token_soups_read_or_raise_pddl_error() -> None:
    sources = _all_sources()
    outcomes: Counter[str] = Counter()
    slowest = 0.0

    @settings(max_examples=10_000, deadline=5000, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(data=st.data())
    def run(data: st.DataObject) -> None:
        nonlocal slowest
        name, text, domain_path = _fuzz_case(data, sources)
        start = time.perf_counter()
        with _alarm(10.0):
            outcomes[_check(name, text, domain_path)] += 1
        slowest = max(slowest, time.perf_counter() - start)

    start = time.perf_counter()
    run()
    elapsed = time.perf_counter() - start
    print(f"\nfuzz: {sum(outcomes.values())} examples, {outcomes['PDDLError']} PDDLError, {outcomes['read']} read "
          f"and round-tripped, {elapsed:.0f} s in all, slowest example {slowest:.2f} s")
    assert sum(outcomes.values()) >= 10_000 and outcomes["PDDLError"] and outcomes["read"]


@cache
def _all_sources() -> list[tuple[str, list[str], Path | None]]:
    return _sources([(p.domain_path, p.problem_path) for p in PAIRS])
