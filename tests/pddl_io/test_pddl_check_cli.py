"""``python -m unipred_pddl.pddl_io``: located messages, exit 0 when files read, 2 when not."""

from __future__ import annotations

from pathlib import Path

import pytest

from unipred_pddl.pddl_io import parse_domain
from unipred_pddl.pddl_io.__main__ import main

DATA = Path(__file__).parent / "data"


def test_good_files_exit_0_and_write_normalised_pddl(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(DATA / "features.pddl"), str(DATA / "features-p1.pddl"), "--write"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("(define (domain features)") and "(define (problem p1)" in out
    assert parse_domain(out.split("(define (problem")[0]) == parse_domain((DATA / "features.pddl").read_text())


def test_bad_file_exits_2_with_a_located_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (domain b)\n  (:predicate (p)))\n")
    assert main([str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:2:4: error: expected ':requirements'" in err and "Traceback" not in err
