"""Toy grids for the experiment tests: tiny demonstration and task counts."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from unipred_pddl.experiment.runner import TIMING_COLUMNS, ExperimentConfig

# a small learning run: 3 demonstrations, few sampler epochs (the classifier epochs stay at the default)
TOY_LEARN: dict[str, Any] = {"samplers": {"epochs": 10}}


def toy(out: Path, **kw: Any) -> ExperimentConfig:
    base: dict[str, Any] = {"domains": ("table_clean",), "seeds": (0,), "methods": ("random", "oracle"),
                            "demos": 3, "tasks": 2, "budget": 10.0, "max_steps": 20, "out": str(out),
                            "ray": False, "ray_cpus": 1, "learn": TOY_LEARN}
    base.update(kw)
    return ExperimentConfig(**base)


def results_without_timing(out: Path) -> list[dict[str, str]]:
    with open(out / "results.csv", newline="") as fh:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(fh)]
