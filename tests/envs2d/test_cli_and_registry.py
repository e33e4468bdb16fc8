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


# -- how a model's environment is built again --------------------------------------------------

def _user_module(folder: Path, module: str = "my_sort_env") -> Path:
    """A user's env module outside the package: the sort example under another module name."""
    import shutil

    example = Path(__file__).resolve().parents[2] / "examples" / "new_domain"
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(example / "sort_env.py", folder / f"{module}.py")
    for name in ("partial.pddl", "oracle.pddl"):
        shutil.copy(example / name, folder / name)
    return folder


def _fake_model(folder: Path, env: str, env_spec: dict[str, object] | None) -> Path:
    """The part of a saved model that says which environment it was learned in."""
    import json

    (folder / "model").mkdir(parents=True)
    record: dict[str, object] = {"env": env}
    if env_spec is not None:
        record["env_spec"] = env_spec
    (folder / "model" / "model.json").write_text(json.dumps(record))
    return folder


def test_env_spec_says_how_each_domain_argument_resolves(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from envs2d.registry import EnvSpec, env_spec

    assert env_spec("blocks") == EnvSpec("blocks", "builtin")
    register_env("my_blocks", "envs2d.blocks:BlocksEnv")
    assert env_spec("my_blocks").kind == "registered"
    # an installed (here: editable) module path has the folder its top-level package imports from
    assert env_spec("envs2d.blocks:BlocksEnv").import_root == str(Path(envs2d.__file__).resolve().parents[1])
    # a module in the working directory is found there, and that folder is its import root
    user = _user_module(tmp_path / "user")
    monkeypatch.chdir(user)
    monkeypatch.setattr(sys, "path", list(sys.path))
    spec = env_spec("my_sort_env:SortEnv")
    assert spec == EnvSpec("my_sort_env:SortEnv", "module", str(user.resolve()))
    env = make_env("my_sort_env:SortEnv")
    assert env.env_spec == EnvSpec("my_sort_env:SortEnv", "module", str(user.resolve()), "sort")
    assert EnvSpec.from_json(env.env_spec.to_json()) == env.env_spec
    with pytest.raises(ValueError, match="'kind'"):
        EnvSpec.from_json({"spec": "x", "kind": "pickle"})
    with pytest.raises(UnknownEnvError, match="cannot import environment module 'no_such_mod'"):
        env_spec("no_such_mod:Env")


def test_model_env_rebuilds_the_recorded_env_from_anywhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from unipred_pddl.api import model_env
    from unipred_pddl.learning.model import ModelFolderError

    user = _user_module(tmp_path / "user", "sort_env_rebuilt")
    record = {"spec": "sort_env_rebuilt:SortEnv", "kind": "module", "import_root": str(user), "name": "sort"}
    run = _fake_model(tmp_path / "run", "sort", record)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    monkeypatch.setattr(sys, "path", list(sys.path))
    said: list[str] = []
    env = model_env(run, announce=said.append)
    assert env.name == "sort" and type(env).__module__ == "sort_env_rebuilt"
    assert said == [f"environment: sort (sort_env_rebuilt:SortEnv), imported from {user} [recorded by learn]"]
    # --domain overrides the record; an env of another name is refused
    with pytest.raises(ModelFolderError, match="learned in environment 'sort', but 'blocks' builds 'blocks'"):
        model_env(run, "blocks", announce=None)
    # a model that records only its environment's name says what to give
    with pytest.raises(InputError, match=r"records only its environment's name 'sort'.*give --domain"):
        model_env(_fake_model(tmp_path / "old", "sort", None), announce=None)
    assert model_env(_fake_model(tmp_path / "named", "blocks", None), announce=None).name == "blocks"
    # the recorded folder is gone and the module does not import otherwise
    gone = {**record, "spec": "sort_env_moved:SortEnv", "import_root": str(tmp_path / "moved")}
    with pytest.raises(UnknownEnvError, match="no longer exists; give --domain"):
        model_env(_fake_model(tmp_path / "gone", "sort", gone), announce=None)
    with pytest.raises(ModelFolderError, match="field 'env_spec'"):
        model_env(_fake_model(tmp_path / "bad", "sort", {"spec": "x"}), announce=None)


def test_eval_and_export_take_domain_and_fail_clearly(tmp_path: Path) -> None:
    run = _fake_model(tmp_path / "run", "sort", None)
    for cmd in (["eval", str(run), "--tasks", "1"], ["export", str(run), "--out", str(tmp_path / "x")]):
        res = RUNNER.invoke(app, cmd)
        assert res.exit_code == 2 and "give --domain" in res.output, res.output
        res = RUNNER.invoke(app, [*cmd, "--domain", "blocks"])
        assert res.exit_code == 2 and "but 'blocks' builds 'blocks'" in res.output, res.output


# -- partial.pddl: written from the env, checked against it ------------------------------------

@pytest.mark.parametrize("domain", envs2d.available_envs())
def test_generated_partial_pddl_passes_the_check_for_every_builtin(domain: str, tmp_path: Path) -> None:
    from envs2d.partial import check_partial_domain
    from unipred_pddl.pddl_io import read_domain

    env = make_env(domain)
    env.partial_domain()  # the shipped file agrees with the env
    res = RUNNER.invoke(app, ["partial-pddl", "--domain", domain, "--out", str(tmp_path / "partial.pddl")])
    assert res.exit_code == 0, res.output
    generated = read_domain(tmp_path / "partial.pddl")
    check_partial_domain(env, generated, tmp_path / "partial.pddl")
    shipped = read_domain(env.partial_pddl_path)
    assert [(o.name, [v.types for v in o.parameters]) for o in generated.operators] == \
        [(o.name, [v.types for v in o.parameters]) for o in shipped.operators]
    assert sorted((p.name, p.types) for p in generated.predicates) == \
        sorted((p.name, p.types) for p in shipped.predicates)


def test_partial_pddl_prints_and_keeps_an_existing_file(tmp_path: Path) -> None:
    res = RUNNER.invoke(app, ["partial-pddl", "--domain", "blocks"])
    assert res.exit_code == 0 and "(define (domain blocks)" in res.output
    out = tmp_path / "partial.pddl"
    out.write_text("mine")
    res = RUNNER.invoke(app, ["partial-pddl", "--domain", "blocks", "--out", str(out)])
    assert res.exit_code == 2 and "--force" in res.output and out.read_text() == "mine"
    res = RUNNER.invoke(app, ["partial-pddl", "--domain", "blocks", "--out", str(out), "--force"])
    assert res.exit_code == 0 and out.read_text().startswith(";")


_BAD_PARTIAL = """(define (domain sort)
  (:requirements :strips :typing)
  (:types robot cube - object bin - cube)
  (:predicates
    (in-bin ?c - cube ?b - robot)
    (holding ?r - robot ?c - cube))
  (:action pick
    :parameters (?c - cube ?r - robot)
    :precondition (holding ?r ?c)
    :effect (and))
  (:action wave
    :parameters (?r - robot)
    :precondition (and)
    :effect (and)))
"""


def test_a_partial_domain_that_disagrees_reports_every_mismatch_located(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from envs2d.partial import PartialDomainError

    user = _user_module(tmp_path / "user", "sort_env_misdeclared")
    (user / "partial.pddl").write_text(_BAD_PARTIAL)
    monkeypatch.setattr(sys, "path", [str(user), *sys.path])
    env = make_env("sort_env_misdeclared:SortEnv")
    with pytest.raises(PartialDomainError) as err:
        env.partial_domain()
    where = {(m.line, m.column): m.message for m in err.value.mismatches}
    assert list(where) == sorted(where)
    assert "controller 'drop' (robot, cube, bin) has no :action" in where[(1, 1)]
    assert "type 'bin' has parent cube here, the environment says object" in where[(3, 31)]
    assert "predicate 'in-bin' has argument types (cube, robot)" in where[(5, 5)]
    assert "predicate 'holding' is not a given predicate" in where[(6, 5)]
    assert "controller 'pick' takes (robot, cube) in that order" in where[(8, 17)]
    assert "action 'pick' has a precondition" in where[(9, 19)]
    assert "action 'wave' is not a controller" in where[(11, 3)]
    assert f"{user / 'partial.pddl'}:8:17: error: action 'pick'" in str(err.value)
    assert isinstance(err.value, InputError)
    with pytest.raises(PartialDomainError):  # learning is refused before it starts
        env.given_domain()
