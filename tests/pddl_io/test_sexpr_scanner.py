"""The regex scanner that reads PDDL must agree with the lark grammar that defines the language."""

from __future__ import annotations

import pickle
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from unipred_pddl.pddl_io import PDDLError
from unipred_pddl.pddl_io.bench import find_benchmarks
from unipred_pddl.pddl_io.sexpr import SList, Token, parse_sexprs, parse_sexprs_lark, scan_lenient

BENCH = find_benchmarks()
FILES = sorted(p for p in BENCH.rglob("*.pddl"))


def shape(exprs: list) -> list:
    out = []
    for x in exprs:
        if isinstance(x, SList):
            out.append(("L", x.line, x.column, x.end_line, x.end_column, shape(x)))
        else:
            assert isinstance(x, Token)
            out.append(("S", str(x), x.line, x.column, x.end_line, x.end_column))
    return out


def outcome(parse: Callable[[str, str], list], text: str) -> tuple[str, object]:
    try:
        return ("ok", shape(parse(text, "f.pddl")))
    except PDDLError as e:
        return ("error", str(e))


def test_benchmark_files_read_identically() -> None:
    assert len(FILES) > 150
    for f in FILES:
        text = f.read_text(errors="replace")
        assert outcome(parse_sexprs, text) == outcome(parse_sexprs_lark, text), f


PIECES = st.sampled_from(["(", ")", "(", ")", " ", "\n", "\t", "; note\n", "?x", "?", "a?b", "define",
                          ":INIT", "-", "x1", "\ufeff", "é", ";", "((", "))"])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(PIECES, max_size=40))
def test_random_token_soups_read_identically(parts: list[str]) -> None:
    text = "".join(parts)
    assert outcome(parse_sexprs, text) == outcome(parse_sexprs_lark, text)


def test_tokens_pickle_with_their_positions() -> None:
    tok = parse_sexprs("(a\n  Bc)")[0][1]
    back = pickle.loads(pickle.dumps(tok))
    assert back == "bc" and (back.line, back.column, back.end_column) == (2, 3, 5)


def test_reading_pddl_does_not_import_lark() -> None:
    domain = Path(__file__).resolve().parents[2] / "domains_pddl" / "table_clean" / "oracle.pddl"
    code = ("import sys\nfrom unipred_pddl.pddl_io import read_domain\n"
            f"read_domain({str(domain)!r})\nprint('LARK', 'lark' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "LARK False" in out


@pytest.mark.parametrize("text,where", [("(a (b)", "1:1"), ("(a))", "1:4"), ("(a) )", "1:5")])
def test_unbalanced_errors_point_at_the_culprit(text: str, where: str) -> None:
    with pytest.raises(PDDLError) as err:
        parse_sexprs(text, "f.pddl")
    assert str(err.value).startswith(f"f.pddl:{where}:")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(PIECES, max_size=40))
def test_lenient_scan_reads_any_soup_and_balanced_text_like_the_strict_scan(parts: list[str]) -> None:
    text = "".join(parts)
    scan = scan_lenient(text, "f.pddl")  # never raises
    strict = outcome(parse_sexprs, text)
    if strict[0] == "ok":
        assert shape(scan.exprs) == strict[1] and not scan.stray_closes and scan.dropped_at is None


def test_lenient_scan_repairs_keep_the_positions_of_the_text() -> None:
    text = "so) (a (b c) ; (x\n  (d (e"
    scan = scan_lenient(text)
    assert scan.stray_closes == ((1, 3),)
    assert scan.dropped == "(d (e" and scan.dropped_at == (2, 3)
    [so, a] = scan.exprs
    assert so == "so" and isinstance(a, SList) and (a.line, a.column) == (1, 5) and scan.closed_at_end(a)
    b = a[1]
    assert isinstance(b, SList) and (b.end_line, b.end_column) == (1, 12) and not scan.closed_at_end(b)


def test_lenient_scan_is_iterative() -> None:
    scan = scan_lenient("(" * 100_000 + "x")  # no ')' at all: nothing is dropped, everything is closed
    [top] = scan.exprs
    assert scan.dropped_at is None and isinstance(top, SList) and scan.closed_at_end(top)
