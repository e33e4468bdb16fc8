"""``unipred demos`` / ``unipred render`` and adding an environment by name."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import envs2d
from envs2d import UnknownEnvError, make_env, register_env
from envs2d.table_clean import TableCleanEnv
from unipred_pddl.cli import app
from unipred_pddl.data import load_dataset
from unipred_pddl.errors import InputError

RUNNER = CliRunner()


def _digest(folder: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(folder.iterdir()):
        h.update(p.name.encode() + p.read_bytes())
    return h.hexdigest()


def test_demos_writes_a_loadable_reproducible_dataset(tmp_path: Path) -> None:
    for out in ("a", "b"):
        res = RUNNER.invoke(app, ["demos", "--domain", "table_clean", "--split", "train", "--n", "3",
                                  "--seed", "4", "--out", str(tmp_path / out)])
        assert res.exit_code == 0, res.output
    ds = load_dataset(tmp_path / "a")
    assert ds.domain == "table_clean" and len(ds) == 3
    assert {c.name for c in ds.controllers} == {c.name for c in TableCleanEnv.controllers}
    env = TableCleanEnv()
    for tr in ds:
        assert env.goal_reached(tr.states[-1], tr.goal)
        assert len(tr.objects) == 6  # robot, 2 toys, box, towel, table
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b")


def test_render_png_and_gif(tmp_path: Path) -> None:
    res = RUNNER.invoke(app, ["render", "--domain", "satellites", "--split", "test", "--seed", "2",
                              "--out", str(tmp_path / "s.png")])
    assert res.exit_code == 0 and (tmp_path / "s.png").stat().st_size > 0
    res = RUNNER.invoke(app, ["render", "--domain", "blocks", "--seed", "1", "--out", str(tmp_path / "b.gif"),
                              "--gif"])
    assert res.exit_code == 0, res.output
    from PIL import Image

    with Image.open(tmp_path / "b.gif") as im:
        assert im.n_frames > 2


def test_bad_domain_and_split_are_clear_errors(tmp_path: Path) -> None:
    res = RUNNER.invoke(app, ["render", "--domain", "nope", "--out", str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "unknown environment 'nope'" in res.output
    res = RUNNER.invoke(app, ["demos", "--domain", "blocks", "--split", "val", "--out", str(tmp_path / "d")])
    assert res.exit_code == 2 and "--split" in res.output


class _TinyTableClean(TableCleanEnv):
    """Stands for a user's env defined outside the package."""


def test_register_env_by_name_and_by_module_path() -> None:
    register_env("my_table", _TinyTableClean)
    assert isinstance(make_env("my_table"), _TinyTableClean)
    assert "my_table" in envs2d.available_envs()
    register_env("my_table_path", "envs2d.table_clean:TableCleanImageEnv")
    assert make_env("my_table_path").name == "table_clean_image"
    assert isinstance(make_env("envs2d.blocks"), envs2d.Env)  # the module's only Env class
    with pytest.raises(UnknownEnvError, match="unknown environment") as err:
        make_env("no_such_env")
    # bad input for the command line (exit code 2), and still a KeyError for name look-ups
    assert isinstance(err.value, InputError) and isinstance(err.value, KeyError)
    with pytest.raises(UnknownEnvError, match="no environment class or factory 'NoSuchEnv'"):
        make_env("envs2d.blocks:NoSuchEnv")


def test_importing_envs2d_stays_light() -> None:
    import subprocess
    import sys

    code = ("import sys, envs2d, unipred_pddl.data; "
            "print(any(m in sys.modules for m in ('pymunk', 'torch', 'PIL', 'matplotlib')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_sample_task_rejects_unknown_split() -> None:
    with pytest.raises(ValueError, match="unknown split"):
        make_env("satellites").sample_task("validation", np.random.default_rng(0))
