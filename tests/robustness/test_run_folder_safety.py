"""A run folder holds data, not code: reading a model or a run someone sent you runs nothing it names."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "learning"))
from tc_pool import mixed_demos, pool_run

from unipred_pddl.learning.learned_predicate import PredicateFolderError, load_predicates
from unipred_pddl.learning.model import LearnedModel, ModelFolderError


class Payload:
    """Unpickling this writes a file: proof that code ran."""

    def __init__(self, target: str) -> None:
        self.target = target

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (os.system, (f"touch {self.target}",))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return pool_run(tmp_path_factory.mktemp("safety"), 6, 3, 20)


def test_a_run_folder_holds_no_pickle(run_dir: Path) -> None:
    files = [p for p in run_dir.rglob("*") if p.is_file()]
    assert files and not [p for p in files if p.suffix in (".pkl", ".pickle")]
    for p in files:
        assert not p.read_bytes().startswith(b"\x80"), f"{p} looks like a pickle"


def test_a_planted_pickle_model_is_refused_and_runs_nothing(run_dir: Path, tmp_path: Path) -> None:
    model = tmp_path / "model"
    shutil.copytree(run_dir / "model", model)
    marker = tmp_path / "pwned"
    (model / "model.pkl").write_bytes(pickle.dumps(Payload(str(marker))))
    summary = json.loads((model / "model.json").read_text())
    summary["format_version"] = 1  # what an earlier version wrote beside its pickle
    (model / "model.json").write_text(json.dumps(summary))
    with pytest.raises(ModelFolderError, match="never loaded"):
        LearnedModel.load(model)
    assert not marker.exists()


def test_a_classifier_entry_naming_a_module_is_refused_and_imports_nothing(run_dir: Path, tmp_path: Path) -> None:
    folder = tmp_path / "classifiers"
    shutil.copytree(run_dir / "model" / "classifiers", folder)
    entries = json.loads((folder / "predicates.json").read_text())
    marker = tmp_path / "pwned"
    (folder / "evil.pkl").write_bytes(pickle.dumps(Payload(str(marker))))
    entries[0]["classifier"] = {"kind": "pickle", "file": "evil.pkl"}
    entries[1]["classifier"] = {"kind": "saved", "class": "antigravity:Anything", "file": "x.pt"}
    (folder / "predicates.json").write_text(json.dumps(entries))
    with pytest.raises(PredicateFolderError, match="pickles never are"):
        load_predicates(folder)
    assert not marker.exists() and "antigravity" not in sys.modules


def test_the_model_reads_back_equal_from_json_and_pddl(run_dir: Path) -> None:
    env, ds = mixed_demos(2, seed=4)
    a = LearnedModel.load(run_dir / "model", env.classifiers())
    b = LearnedModel.load(run_dir / "model", env.classifiers())
    assert a.domain == b.domain and a.domain_pddl() == (run_dir / "model" / "domain.pddl").read_text()
    kinds = {p.name: p.kind for p in a.domain.predicates}
    assert all(kinds[p.name] is p.kind for p in a.given)
    s = ds.trajectories[0].states[0]
    assert a.ground(s) == b.ground(s) and a.ground(s)


def test_unwritable_destinations_are_reported_before_any_work(run_dir: Path, tmp_path: Path) -> None:
    """A destination under a regular file cannot be created (whoever runs it, root included)."""
    import time

    from typer.testing import CliRunner

    from unipred_pddl.cli import app

    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    cases = [
        ["learn", "--domain", "table_clean", "--demos", "3", "--out", str(blocker / "run")],
        ["export", str(run_dir), "--out", str(blocker / "pddl"), "--tasks", "1"],
        ["demos", "--domain", "table_clean", "--n", "2", "--out", str(blocker / "data")],
        ["plot", str(run_dir), "--out", str(blocker / "plots")],
        ["render", "--domain", "table_clean", "--out", str(blocker / "scene.png")],
    ]
    for args in cases:
        t0 = time.perf_counter()
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 2, (args, r.output)
        assert "cannot write there" in r.output and str(blocker) in r.output, (args, r.output)
        assert time.perf_counter() - t0 < 10, args


def test_eval_of_a_truncated_model_is_bad_input(run_dir: Path, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from unipred_pddl.cli import app

    broken = tmp_path / "run"
    shutil.copytree(run_dir, broken)
    (broken / "model" / "model.json").write_text((broken / "model" / "model.json").read_text()[:200])
    for args in (["eval", str(broken), "--tasks", "1"], ["export", str(broken), "--out", str(tmp_path / "x")]):
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 2 and "model.json" in r.output and "Traceback" not in r.output, (args, r.output)
