"""The config tree: one serialiser for every config class, and every child seed from the run's seed."""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Any

import pytest

from unipred_pddl.learning.config import DataConfig, LearnConfig, ProposerConfig, config_classes, derive_seeds
from unipred_pddl.learning.config_io import ConfigError, config_from_json, config_to_json
from unipred_pddl.learning.encoders import EncoderConfig
from unipred_pddl.learning.selection import SelectionConfig


def _changed(cls: type) -> Any:
    """An instance of ``cls`` whose every simple field differs from its default (where a type allows)."""
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        default = getattr(cls(), f.name)
        tp = hints[f.name]
        if isinstance(default, bool):
            kwargs[f.name] = not default
        elif isinstance(default, int):
            kwargs[f.name] = default + 3
        elif isinstance(default, float):
            kwargs[f.name] = default * 0.5 + 0.25
        elif default is None and int | None == tp:
            kwargs[f.name] = 7
    try:
        return cls(**kwargs)
    except (ValueError, TypeError):  # a validated field: keep the defaults there
        return cls()


@pytest.mark.parametrize("cls", config_classes(), ids=lambda c: c.__name__)
def test_every_config_class_round_trips_through_json(cls: type) -> None:
    for cfg in (cls(), _changed(cls)):
        text = json.dumps(config_to_json(cfg))
        assert config_from_json(cls, json.loads(text)) == cfg


def test_a_nested_tree_round_trips_with_mappings_tuples_and_optionals() -> None:
    from unipred_pddl.learning.classifiers import TrainConfig
    from unipred_pddl.learning.invention import InventionConfig
    from unipred_pddl.learning.proposers.enumerate import EnumerateConfig

    cfg = LearnConfig(
        seed=4, data=DataConfig(domain="blocks", data="some/folder", demos=3),
        proposer=ProposerConfig(name="enumerate", enumerate=EnumerateConfig(signatures=(("a", "b"), ("c",)))),
        invention=InventionConfig(target=5, train=TrainConfig(hidden=(8, 4), encoders={
            "tool": EncoderConfig(kind="pointnet", out_dim=16)})),
        selection=SelectionConfig(derived_aware=False, given_forms=()))
    back = LearnConfig.from_json(json.loads(json.dumps(cfg.to_json())))
    assert back == cfg
    assert isinstance(back.invention.train.encoders["tool"], EncoderConfig)
    assert back.proposer.enumerate.signatures == (("a", "b"), ("c",))


def test_unknown_and_wrong_options_name_their_path() -> None:
    with pytest.raises(ConfigError, match=r"LearnConfig\.invention\.train: unknown option epoch \(known:"):
        LearnConfig.from_json({"invention": {"train": {"epoch": 3}}})
    with pytest.raises(ConfigError, match=r"LearnConfig\.seed: expected int"):
        LearnConfig.from_json({"seed": "zero"})
    with pytest.raises(ConfigError, match=r"proposer\.name: expected one of"):
        LearnConfig.from_json({"proposer": {"name": "oracle"}})
    with pytest.raises(ConfigError, match=r"encoders\.tool: encoder kind must be one of"):
        LearnConfig.from_json({"invention": {"train": {"encoders": {"tool": {"kind": "magic"}}}}})


def test_the_run_seed_reaches_every_random_part() -> None:
    a, b = LearnConfig(seed=0).seeded(), LearnConfig(seed=5).seeded()

    def seeds(c: LearnConfig) -> dict[str, int]:
        return {"training": c.invention.train.seed, "proposer": c.proposer.offline.seed,
                "samplers": c.samplers.seed, "demos": derive_seeds(c.seed).demos}

    sa, sb = seeds(a), seeds(b)
    assert set(sa) == {f.name for f in dataclasses.fields(derive_seeds(0))}
    for k in sa:
        assert sa[k] != sb[k], f"changing the run's seed does not change the {k} seed"
    assert LearnConfig(seed=0).seeded() == LearnConfig(seed=0).seeded()


def test_default_proposer_is_the_offline_one_like_the_command_line() -> None:
    assert LearnConfig().proposer.name == "offline"
