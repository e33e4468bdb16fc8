"""`unipred learn` refuses bad input before any work, and a resumed run reads the data it started with."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from envs2d.oracle import collect_demos
from envs2d.registry import make_env
from unipred_pddl.cli import app
from unipred_pddl.learning.config import DataConfig, LearnConfig
from unipred_pddl.learning.pipeline import RunFolderError, run_pipeline


def _learn(*args: str) -> tuple[int, str, float]:
    t0 = time.perf_counter()
    r = CliRunner().invoke(app, ["learn", *args])
    return r.exit_code, r.output, time.perf_counter() - t0


def test_zero_demos_and_an_unknown_proposer_fail_at_once(tmp_path: Path) -> None:
    code, out, secs = _learn("--domain", "table_clean", "--out", str(tmp_path / "a"), "--demos", "0")
    assert code == 2 and "data.demos: at least 1 demonstration" in out and secs < 10
    code, out, secs = _learn("--domain", "table_clean", "--out", str(tmp_path / "b"), "--proposer", "nope")
    assert code == 2 and "proposer.name: expected one of offline, enumerate, llm, replay" in out and secs < 10
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("data") / "tc"
    ds, _ = collect_demos(make_env("table_clean"), "train", 2, 0)
    ds.save(folder)
    return folder


def test_another_domains_dataset_is_refused_before_invention(dataset: Path, tmp_path: Path) -> None:
    code, out, secs = _learn("--domain", "blocks", "--data", str(dataset), "--out", str(tmp_path / "r"))
    assert code == 2 and "table_clean" in out and "blocks" in out and secs < 20
    assert not (tmp_path / "r" / "stages" / "invention.json").exists()


def test_nan_features_are_named_with_their_file(dataset: Path, tmp_path: Path) -> None:
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(dataset, bad)
    f = sorted(bad.glob("traj_*.npz"))[0]
    arrays = dict(np.load(f))
    key = next(k for k in arrays if k.startswith("features/"))
    arrays[key] = arrays[key].astype(np.float32)
    arrays[key].flat[0] = np.nan
    np.savez_compressed(f, **arrays)
    code, out, _ = _learn("--domain", "table_clean", "--data", str(bad), "--out", str(tmp_path / "r"))
    assert code == 2 and f.name in out and "NaN" in out.replace("nan", "NaN")


def test_resuming_with_a_changed_dataset_is_refused_with_both_hashes(dataset: Path, tmp_path: Path) -> None:
    import shutil

    data = tmp_path / "data"
    shutil.copytree(dataset, data)
    env = make_env("table_clean")
    cfg = LearnConfig(data=DataConfig(domain="table_clean", data=str(data)))

    class Stop(Exception):
        pass

    def stop(*_: object) -> tuple[list[object], dict[str, int]]:
        raise Stop

    with pytest.raises(Stop):  # the data stage finishes, then invention is interrupted
        run_pipeline(tmp_path / "run", cfg, env.given_domain(), invent=stop)
    ds, _ = collect_demos(env, "train", 3, 1)
    shutil.rmtree(data)
    ds.save(data)
    with pytest.raises(RunFolderError, match=r"the dataset changed since the run started \(content hash .* the run's"):
        run_pipeline(tmp_path / "run", cfg, env.given_domain(), invent=stop)
