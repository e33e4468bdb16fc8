"""The configuration tree of a learning run, its one serialiser, and where every seed comes from.

``LearnConfig`` is the root; each stage reads its own typed child::

    LearnConfig
    ├── seed            the run's seed; every child seed is derived from it (``derive_seeds``)
    ├── data            DataConfig: environment, dataset folder or number of oracle demonstrations
    ├── proposer        ProposerConfig: which proposer and the options of each kind
    │   ├── offline     OfflineConfig      (learning.proposers.offline)
    │   ├── enumerate   EnumerateConfig    (learning.proposers.enumerate)
    │   ├── llm         LLMProposerConfig  (learning.proposers.llm; also used by replay)
    │   └── endpoint    EndpointConfig     (where the llm proposer asks; None: the environment's)
    ├── invention       InventionConfig    (learning.invention; its ``train`` is the classifier TrainConfig)
    ├── selection       SelectionConfig    (learning.selection; its ``score`` is the ScoreConfig of J)
    └── samplers        SamplerConfig      (learning.samplers)

Every option is documented where its class declares it. ``config_to_json`` / ``config_from_json``
serialise any of these classes (nested dataclasses, tuples, mappings of configs, optional
values): the run folder's ``config.json`` is ``config_to_json(LearnConfig)``, and reading it back
gives an equal config. Unknown keys are bad input, named with their path (``invention.train.epoch``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from .classifiers import TrainConfig
from .config_io import ConfigError, config_from_json, config_to_json
from .invention import InventionConfig
from .proposers.enumerate import EnumerateConfig
from .proposers.llm import LLMProposerConfig
from .proposers.offline import OfflineConfig
from .samplers import SamplerConfig
from .selection import SelectionConfig

PROPOSERS = ("offline", "enumerate", "llm", "replay")


@dataclass(frozen=True)
class DataConfig:
    """Where the demonstrations come from."""

    domain: str = "table_clean"  # environment name (see `unipred envs`) or module:Class
    data: str | None = None  # a dataset folder; None: generate `demos` oracle demonstrations
    demos: int = 50  # oracle demonstrations to generate when `data` is None
    split: str = "train"  # the task distribution the demonstrations are drawn from
    # with generated demonstrations: random controller tries recorded per demonstration, whatever
    # they did (``Dataset.probes``). Not the paper's setting (successful demonstrations only): they
    # let operators drop preconditions a try shows unneeded (``SelectionConfig.probe_evidence``).
    probes: int = 0
    probe_walk: int = 1  # the probes come in walks of this many tries, each from where the last one left

    def __post_init__(self) -> None:
        if self.data is None and self.demos < 1:
            raise ConfigError(f"data.demos: at least 1 demonstration is needed, got {self.demos}")
        if self.probes < 0:
            raise ConfigError(f"data.probes: a number of tries per demonstration (0 or more), got {self.probes}")
        if self.probe_walk < 1:
            raise ConfigError(f"data.probe_walk: tries per walk (1 or more), got {self.probe_walk}")
        if self.probes and self.data is not None:
            raise ConfigError("data.probes: probes are generated with the demonstrations; a dataset folder "
                              "(data.data) brings its own (its probes/ sub-folder)")


@dataclass(frozen=True)
class EndpointConfig:
    """An OpenAI-compatible endpoint for the llm proposer and the run's LLM budget. ``None`` fields
    come from the environment (``UNIPRED_LLM_BASE_URL``, ``UNIPRED_LLM_MODEL``) or the client's
    defaults (``unipred_pddl.llm.LLMConfig``: 120 s per try, 200 tries, 2M tokens, 1800 s, 512 KiB).
    The API key itself is never part of a config: ``api_key_env`` names the variable that holds it.
    The budget is per ``unipred learn`` invocation: a resumed run starts a fresh one (answers already
    in its transcript are reused without spending it)."""

    base_url: str | None = None  # e.g. http://127.0.0.1:8000/v1 (…/chat/completions is appended)
    model: str | None = None  # the model name at that endpoint
    api_key_env: str | None = None  # the environment variable holding the API key
    temperature: float | None = None  # sampling temperature of every query
    timeout_s: float | None = None  # one HTTP try, connect to the last byte of the body (> 0)
    max_calls: int | None = None  # per run, HTTP tries included (0: no limit)
    max_total_tokens: int | None = None  # per run, prompt and answer tokens (0: no limit)
    max_seconds: float | None = None  # per run, time in HTTP tries and backoff waits (0: no limit)
    max_response_bytes: int | None = None  # a larger response body is cut off unread: a bad answer (> 0)

    def __post_init__(self) -> None:
        positive = ("timeout_s", "max_response_bytes")
        for name in (*positive, "temperature", "max_calls", "max_total_tokens", "max_seconds"):
            v = getattr(self, name)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                    or (v == 0 and name in positive):
                need = "a positive" if name in positive else "a non-negative"
                raise ConfigError(f"proposer.endpoint.{name}: expected {need} finite number, got {v!r}")


@dataclass(frozen=True)
class ProposerConfig:
    """Which proposer invents effect hypotheses (``name``) and the options of every kind."""

    name: str = "offline"  # offline | enumerate | llm | replay (of a recorded llm run)
    offline: OfflineConfig = field(default_factory=OfflineConfig)
    enumerate: EnumerateConfig = field(default_factory=EnumerateConfig)
    llm: LLMProposerConfig = field(default_factory=LLMProposerConfig)  # llm and replay
    endpoint: EndpointConfig = field(default_factory=EndpointConfig)  # llm
    transcript: str | None = None  # replay: the llm_calls.jsonl of a recorded run, or its run folder

    def __post_init__(self) -> None:
        if self.name not in PROPOSERS:
            raise ConfigError(f"proposer.name: expected one of {', '.join(PROPOSERS)}, got {self.name!r}")
        if self.name == "replay" and not self.transcript:
            raise ConfigError("proposer.transcript: the replay proposer needs the recorded run (folder or "
                              "llm_calls.jsonl)")

    def options(self) -> dict[str, Any]:
        """The options the proposer module's ``make_proposer`` takes (run-time paths such as the
        log folder are added by the invention stage)."""
        if self.name == "offline":
            return config_to_json(self.offline)
        if self.name == "enumerate":
            return dict(dataclasses.asdict(self.enumerate))
        opts = config_to_json(self.llm)
        opts.update({k: v for k, v in config_to_json(self.endpoint).items() if v is not None})
        if self.name == "replay":
            opts["transcript"] = self.transcript
        return opts


@dataclass(frozen=True)
class LearnConfig:
    """Everything a learning run depends on (``config.json`` of the run folder)."""

    seed: int = 0  # the run's seed: demonstrations, proposer, classifier training, samplers
    data: DataConfig = field(default_factory=DataConfig)
    proposer: ProposerConfig = field(default_factory=ProposerConfig)
    invention: InventionConfig = field(default_factory=InventionConfig)
    selection: SelectionConfig = field(default_factory=SelectionConfig)
    samplers: SamplerConfig = field(default_factory=SamplerConfig)

    @property
    def domain(self) -> str:
        return self.data.domain

    def seeded(self) -> LearnConfig:
        """This config with every child seed set from ``seed`` (``derive_seeds``)."""
        s = derive_seeds(self.seed)
        inv = replace(self.invention, train=replace(self.invention.train, seed=s.training))
        prop = replace(self.proposer, offline=replace(self.proposer.offline, seed=s.proposer))
        return replace(self, invention=inv, proposer=prop, samplers=replace(self.samplers, seed=s.samplers))

    def to_json(self) -> dict[str, Any]:
        return config_to_json(self)

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> LearnConfig:
        return config_from_json(LearnConfig, d)


@dataclass(frozen=True)
class Seeds:
    """The seeds of a run's random parts, all from the run's one seed."""

    demos: int  # oracle demonstrations (task k of the split draws from (demos, k))
    proposer: int  # the offline proposer's screening subsample
    training: int  # classifier initialisation, minibatch order and the validation split
    samplers: int  # sampler initialisation and minibatch order (sampler i: samplers * 1000 + i)


def derive_seeds(seed: int) -> Seeds:
    """The one place child seeds are made. Each consumer already separates its own streams (a
    classifier's seed mixes in its hypothesis, a sampler's its index, a demonstration its task
    number), so every child takes the run's seed itself: runs with seed 0 are those of earlier
    versions, and changing the seed changes every random part of the run."""
    return Seeds(demos=seed, proposer=seed, training=seed, samplers=seed)


def config_classes() -> tuple[type, ...]:
    """Every config class of the tree (for documentation and the round-trip test)."""
    from .bilevel import BilevelConfig
    from .encoders import EncoderConfig
    from .loss import LossConfig
    from .score import ScoreConfig

    return (LearnConfig, DataConfig, ProposerConfig, EndpointConfig, OfflineConfig, EnumerateConfig,
            LLMProposerConfig, InventionConfig, TrainConfig, EncoderConfig, LossConfig, SelectionConfig,
            ScoreConfig, SamplerConfig, BilevelConfig)
