"""``unipred pretrain-encoder``: its help, a tiny run, bad input; ``--image-encoder`` of learn."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from unipred_pddl.cli import app

runner = CliRunner()


def test_pretrain_encoder_help_names_its_options() -> None:
    res = runner.invoke(app, ["pretrain-encoder", "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    for flag in ("--out", "--envs", "--samples", "--epochs", "--seed"):
        assert flag in res.output


def test_a_tiny_pretraining_run_writes_loadable_weights(tmp_path: Path) -> None:
    from unipred_pddl.learning.image_encoder import ImageFeatureAdapter, load_encoder

    out = tmp_path / "enc.pt"
    res = runner.invoke(app, ["pretrain-encoder", "--out", str(out), "--samples", "12", "--epochs", "1",
                              "--seed", "1"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["crops"] == 12 and Path(summary["weights"]) == out
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["data"] == {"envs": ["packing"], "split": "train", "samples": 12, "seed": 1,
                            "source": meta["data"]["source"]}
    assert meta["command"].startswith("unipred pretrain-encoder --out FILE --envs packing --samples 12")
    enc = load_encoder(out)
    assert ImageFeatureAdapter(enc).embed(np.zeros((2, 64, 64, 3), np.uint8)).shape == (2, 608)


def test_pretrain_encoder_bad_input_exits_2(tmp_path: Path) -> None:
    res = runner.invoke(app, ["pretrain-encoder", "--out", str(tmp_path / "e.pt"), "--envs", "nowhere"])
    assert res.exit_code == 2
    res = runner.invoke(app, ["pretrain-encoder", "--out", str(tmp_path / "e.bin")])
    assert res.exit_code == 2 and ".pt" in res.output


def test_learn_image_encoder_flag_reaches_the_config() -> None:
    res = runner.invoke(app, ["learn", "--image-encoder", "cnn", "--print-config"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["invention"]["image_encoder"] == "cnn"
    res = runner.invoke(app, ["learn", "--image-encoder", "vit", "--print-config"])
    assert res.exit_code == 2 and "image encoder must be one of" in res.output
