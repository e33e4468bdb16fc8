"""The worked example of docs/dataset.md runs as written."""

from __future__ import annotations

import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "dataset.md"


def test_worked_example_converts_and_round_trips(tmp_path: Path) -> None:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    example = next(b for b in blocks if "def convert" in b)
    scope: dict = {"OUT": str(tmp_path)}
    exec(compile(example, str(DOC), "exec"), scope)
    from unipred_pddl.data import load_dataset

    ds = load_dataset(tmp_path / "cup_cleanup")
    assert ds.domain == "cup_cleanup" and ds.num_transitions == 2
    assert ds.trajectories[0].goal == (("in-bin", "cup", "bin"),)
