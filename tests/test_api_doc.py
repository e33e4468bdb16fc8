"""The examples of docs/api.md run as written, in order, in one namespace (in a scratch folder)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_the_doc_has_examples() -> None:
    assert len(_blocks()) >= 4


def test_the_api_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
                              ) -> None:
    import torch

    torch.set_num_threads(1)
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "api_doc"}
    for i, code in enumerate(_blocks()):
        exec(compile(code, f"{DOC.name}[block {i}]", "exec"), namespace)  # the doc's own examples
    out = capsys.readouterr().out
    assert "test success:" in out and "domain.pddl" in out
    assert (tmp_path / "runs" / "api_demo" / "eval_test.json").is_file()
    assert os.listdir(tmp_path / "runs" / "api_demo_pddl" / "problems")
