"""``unipred learn --config``: config files, flags over files, located errors; ``--version``; the
progress display; missing optional extras named."""

from __future__ import annotations

import io
import json
import logging
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from unipred_pddl import __version__, cli, version
from unipred_pddl.cli import app, main, missing_dependency
from unipred_pddl.cli.learn import DEFAULTS, FLAG_PATHS
from unipred_pddl.cli.progress import ConsoleDisplay, console_display
from unipred_pddl.learning.config import DataConfig, EndpointConfig, LearnConfig, ProposerConfig
from unipred_pddl.learning.config_io import config_to_json

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "configs" / "table_clean.toml"
runner = CliRunner()


def resolved(*args: str) -> dict[str, Any]:
    res = runner.invoke(app, ["learn", *args, "--print-config"])
    assert res.exit_code == 0, res.output
    out: dict[str, Any] = json.loads(res.stdout)
    return out


def subset(small: Any, big: Any, path: str = "") -> None:
    """Every key of ``small`` is in ``big`` with the same value (tuples as lists)."""
    if isinstance(small, dict):
        for k, v in small.items():
            assert k in big, f"{path}.{k} missing"
            subset(v, big[k], f"{path}.{k}")
    else:
        assert small == big, f"{path}: {small!r} != {big!r}"


def test_the_example_config_equals_the_equivalent_flags_and_every_option_in_it_is_used() -> None:
    from_file = resolved("--config", str(EXAMPLE))
    from_flags = resolved("--domain", "table_clean", "--demos", "20", "--proposer", "offline", "--seed", "0",
                          "--epochs", "100", "--sampler-epochs", "250", "--derived-aware", "--auto-encoders",
                          "--llm-timeout", "120")
    assert from_file == from_flags
    assert LearnConfig.from_json(from_file) == LearnConfig(
        data=DataConfig(demos=20), proposer=ProposerConfig(name="offline", endpoint=EndpointConfig(timeout_s=120.0)))
    subset(tomllib.loads(EXAMPLE.read_text()), from_file)


def test_flags_and_set_override_the_file_only_where_given(tmp_path: Path) -> None:
    cfg = tmp_path / "cfg.toml"
    cfg.write_text('seed = 3\n[data]\ndemos = 9\n[invention.train]\nepochs = 7\n[proposer]\nname = "enumerate"\n')
    got = resolved("--config", str(cfg), "--demos", "4", "--set", "invention.train.hidden=[8]",
                   "--set", "invention.auto_encoders=false")
    assert got["seed"] == 3 and got["data"]["demos"] == 4 and got["proposer"]["name"] == "enumerate"
    assert got["invention"]["train"]["epochs"] == 7 and got["invention"]["train"]["hidden"] == [8]
    assert got["invention"]["auto_encoders"] is False
    assert resolved("--config", str(cfg), "--auto-encoders", "--set", "invention.auto_encoders=false")[
        "invention"]["auto_encoders"] is True  # a named flag wins over --set


def test_a_runs_config_json_read_back_gives_an_equal_config_and_resumes(tmp_path: Path) -> None:
    from unipred_pddl.learning.pipeline import Run

    cfg = LearnConfig.from_json(resolved("--config", str(EXAMPLE), "--set", "invention.train.encoders.toy.kind="
                                         "\"pointnet\"", "--seed", "5"))
    Run(tmp_path / "run", cfg.seeded())
    again = LearnConfig.from_json(resolved("--config", str(tmp_path / "run" / "config.json")))
    assert again == cfg.seeded()
    assert again.invention.train.encoder("toy").kind == "pointnet"
    Run(tmp_path / "run", again.seeded())  # the same config: the run folder accepts it


@pytest.mark.parametrize(("text", "suffix", "message"), [
    ("[invention.train]\nepoch = 3\n", ".toml",
     "cfg.toml: invention.train.epoch: unknown option (known: batch_transitions, encoders, epochs,"),
    ("colour = 1\n", ".toml", "cfg.toml: colour: unknown option (known: data, invention,"),
    ('seed = "zero"\n', ".toml", "cfg.toml: seed: expected int, got 'zero'"),
    ("[data]\ndemos = 0\n", ".toml", "cfg.toml: data.demos: at least 1 demonstration is needed"),
    ("seed = \n", ".toml", "cfg.toml: not valid TOML"),
    ('{"selection": {"scor": {}}}', ".json", "cfg.json: selection.scor: unknown option"),
    ('{"seed": 1,', ".json", "cfg.json:1:12: not valid JSON"),
])
def test_a_bad_config_file_exits_2_naming_the_file_and_the_key_path(tmp_path: Path, text: str, suffix: str,
                                                                    message: str) -> None:
    path = tmp_path / f"cfg{suffix}"
    path.write_text(text)
    res = runner.invoke(app, ["learn", "--config", str(path), "--out", str(tmp_path / "run")])
    assert res.exit_code == 2
    assert message in res.stderr
    assert not (tmp_path / "run").exists()


def test_bad_set_and_flags_exit_2_naming_them(tmp_path: Path) -> None:
    res = runner.invoke(app, ["learn", "--set", "invention.train.epoch=3", "--print-config"])
    assert res.exit_code == 2 and "--set: invention.train.epoch: unknown option" in res.stderr
    res = runner.invoke(app, ["learn", "--set", "seed", "--print-config"])
    assert res.exit_code == 2 and "expected KEY=VALUE" in res.stderr
    res = runner.invoke(app, ["learn", "--demos", "0", "--print-config"])
    assert res.exit_code == 2 and "command line: data.demos" in res.stderr
    res = runner.invoke(app, ["learn", "--config", str(tmp_path / "none.toml"), "--print-config"])
    assert res.exit_code == 2 and "none.toml: cannot read the config file" in res.stderr


def test_encoder_flags_choose_a_kind_per_type_over_the_data_default(tmp_path: Path) -> None:
    got = resolved("--encoder", "contraption=pointnet", "--encoder", "toy = vector")
    encs = got["invention"]["train"]["encoders"]
    assert encs["contraption"]["kind"] == "pointnet" and encs["toy"]["kind"] == "vector"
    assert got["invention"]["auto_encoders"] is True  # types not named keep the choice from the data
    res = runner.invoke(app, ["learn", "--encoder", "toy", "--print-config"])
    assert res.exit_code == 2 and "--encoder toy: expected TYPE=KIND" in res.stderr
    res = runner.invoke(app, ["learn", "--encoder", "toy=lidar", "--print-config"])
    assert res.exit_code == 2 and "invention.train.encoders.toy: encoder kind must be one of" in res.stderr


def test_help_states_the_defaults_of_the_config_tree() -> None:
    tree = config_to_json(LearnConfig())
    for name, default in DEFAULTS.items():
        node: Any = tree
        for part in FLAG_PATHS[name].split("."):
            node = node[part]
        assert node == default, name
    res = runner.invoke(app, ["learn", "--help"], env={"COLUMNS": "200"})
    assert "(default: table_clean)" in res.output and "(default: 250)" in res.output


def test_learn_runs_the_pipeline_with_the_resolved_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from unipred_pddl.learning import pipeline

    seen: list[LearnConfig] = []

    def fake_run_pipeline(out: Path, cfg: LearnConfig, *args: Any, **kwargs: Any) -> None:
        seen.append(cfg)
        logging.getLogger("unipred.learning.pipeline").info("fake stage", extra={"stage": "data"})
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps({"selected_predicates": ["p"], "unipred_version": version()}))

    monkeypatch.setattr(pipeline, "run_pipeline", fake_run_pipeline)
    res = runner.invoke(app, ["learn", "--config", str(EXAMPLE), "--out", str(tmp_path / "run"), "--seed", "2"])
    assert res.exit_code == 0, res.output
    assert seen[0].seed == 2 and seen[0].data.demos == 20
    assert json.loads(res.stdout)["unipred_version"] == version()
    assert "data: fake stage" in res.stderr


def test_version_everywhere(capsys: pytest.CaptureFixture[str]) -> None:
    assert version() == __version__  # one source of truth (pyproject reads unipred_pddl.__version__)
    assert main(["--version"]) == 0 and f"unipred-pddl {__version__}" in capsys.readouterr().out
    assert main(["plan", "--version"]) == 0 and __version__ in capsys.readouterr().out
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and __version__ in res.stdout
    code = ("import sys\nfrom unipred_pddl.cli import main\nmain(['--version'])\n"
            "print('HEAVY', [m for m in ('typer', 'numpy', 'torch') if m in sys.modules])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "HEAVY []" in out


def test_verbosity_options_set_the_unipred_logger_level() -> None:
    try:
        assert runner.invoke(app, ["-q", "learn", "--print-config"]).exit_code == 0
        assert cli.verbosity == -1 and logging.getLogger("unipred").level == logging.WARNING
        assert runner.invoke(app, ["-v", "learn", "--print-config"]).exit_code == 0
        assert cli.verbosity == 1 and logging.getLogger("unipred").level == logging.DEBUG
    finally:
        cli.verbosity = 0
        logging.getLogger("unipred").setLevel(logging.NOTSET)


def test_a_missing_extra_is_named(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    assert "unipred-pddl[learn]" in missing_dependency(ModuleNotFoundError("No module named 'PIL'", name="PIL"))
    assert "unipred-pddl[pddl]" in missing_dependency(ModuleNotFoundError("x", name="pddl.core"))
    assert "not installed" in missing_dependency(ModuleNotFoundError("x", name="somethingelse"))

    def no_pymunk(**kwargs: Any) -> None:
        raise ModuleNotFoundError("No module named 'pymunk'", name="pymunk")

    monkeypatch.setattr(cli, "get_app", lambda: no_pymunk)
    assert main(["render", "--domain", "blocks"]) == 1
    assert "pip install 'unipred-pddl[learn]'" in capsys.readouterr().err


def tick(log: logging.Logger, stage: str, done: int, total: int | None, msg: str = "working") -> None:
    log.debug(msg, extra={"stage": stage, "progress": (done, total)})


def test_plain_lines_are_throttled_and_carry_counts_and_an_eta() -> None:
    stream = io.StringIO()
    log = logging.getLogger("unipred.test")
    with console_display(0, stream=stream, live=False, interval=3600.0):
        log.info("collecting", extra={"stage": "data"})
        for k in range(1, 101):
            tick(log, "selection", k, 100, f"candidate {k}")
        log.debug("hidden at the normal level")
        log.warning("careful")
    lines = stream.getvalue().splitlines()
    assert [ln.split(" ", 1)[1] for ln in lines] == [
        "data: collecting", "selection: candidate 1 [1/100]", "warning: careful"]
    stream = io.StringIO()
    with console_display(-1, stream=stream, live=False, interval=0.0):
        log.info("an event")
        tick(log, "eval", 1, 2)
        log.error("broken")
    assert stream.getvalue().splitlines()[0].endswith("error: broken") and len(stream.getvalue().splitlines()) == 1
    assert logging.getLogger("unipred").level == logging.NOTSET  # restored


def test_eta_on_plain_lines_and_live_bars() -> None:
    stream = io.StringIO()
    handler = ConsoleDisplay(stream, live=False, interval=0.0)
    log = logging.getLogger("unipred.test.eta")
    log.addHandler(handler)
    log.setLevel(logging.DEBUG)
    try:
        tick(log, "eval", 0, 4)
        tick(log, "eval", 2, 4)
        tick(log, "invention", 3, None, "iteration 3")
    finally:
        log.removeHandler(handler)
        log.setLevel(logging.NOTSET)
    text = stream.getvalue()
    assert "[2/4, eta 0:00]" in text and "invention: iteration 3 [3]" in text
    stream = io.StringIO()
    with console_display(0, stream=stream, live=True):
        tick(log, "selection", 1, 3)
        log.info("step 1: added p, J=1.5", extra={"stage": "selection"})
        log.info("stage selection finished in 1.0 s", extra={"stage": "selection", "finished": True})
    assert "step 1: added p, J=1.5" in stream.getvalue()
