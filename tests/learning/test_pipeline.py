"""The resumable run: stages checkpoint, an interrupted run resumes without redoing finished work."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from tc_pool import learned_pool, mixed_demos

from unipred_pddl.data import Dataset, GivenDomain
from unipred_pddl.learning.config import DataConfig, LearnConfig
from unipred_pddl.learning.learned_predicate import LearnedPredicate
from unipred_pddl.learning.pipeline import RunFolderError, run_pipeline
from unipred_pddl.learning.samplers import SamplerConfig


class Interrupt(Exception):
    pass


def test_interrupted_run_resumes_and_retrains_nothing_finished(tmp_path: Path) -> None:
    env, ds = mixed_demos(9, seed=1)
    ds.save(tmp_path / "data")
    calls = {"invent": 0}

    def invent(dataset: Dataset, given: GivenDomain, config: LearnConfig, ckpt: Path,
               say: Callable[[str], None]) -> tuple[list[LearnedPredicate], dict[str, int]]:
        calls["invent"] += 1
        say("hand-made pool")
        return learned_pool(), {"classifier_trainings": 6}

    cfg = LearnConfig(seed=0, data=DataConfig(domain="table_clean", data=str(tmp_path / "data")),
                      samplers=SamplerConfig(epochs=60))
    given = env.given_domain()
    run = tmp_path / "run"
    seen: list[tuple[str, str]] = []

    def stop_in_selection(stage: str, msg: str) -> None:
        seen.append((stage, msg))
        if stage == "selection" and msg.startswith("step"):
            raise Interrupt

    with pytest.raises(Interrupt):
        run_pipeline(run, cfg, given, invent=invent, progress=stop_in_selection)
    assert calls["invent"] == 1
    assert (run / "stages" / "invention.json").is_file() and not (run / "stages" / "selection.json").exists()

    seen.clear()
    model = run_pipeline(run, cfg, given, invent=invent, progress=lambda s, m: seen.append((s, m)))
    assert calls["invent"] == 1  # invention was finished: loaded, not retrained
    assert not any(s == "invention" and m.startswith("inventing") for s, m in seen)
    assert any(s == "selection" and m.startswith("hill climbing") for s, m in seen)
    metrics = json.loads((run / "metrics.json").read_text())
    for k in ("classifier_trainings", "tau_predinv_s", "tau_predsel_s", "tau_skill_s", "selected_predicates"):
        assert k in metrics
    assert metrics["classifier_trainings"] == 6
    assert set(metrics["encoders"]) == {b.name for b in learned_pool()}  # per learned predicate: type -> kind
    sel = json.loads((run / "stages" / "selection.json").read_text())
    assert metrics["selected_predicates"] == [*sel["basic"], *(d["name"] for d in sel["derived"])]
    assert metrics["selected_predicates"] and metrics["selection_curve"][0]["added"] is None
    assert (run / "model" / "domain.pddl").read_text() == model.domain_pddl()
    stamp = (run / "model" / "model.json").stat().st_mtime_ns

    seen.clear()
    run_pipeline(run, cfg, given, invent=invent, progress=lambda s, m: seen.append((s, m)))
    assert calls["invent"] == 1
    assert not any(m.startswith(("inventing", "hill climbing", "operators and")) for _, m in seen)
    assert (run / "model" / "model.json").stat().st_mtime_ns == stamp
    log = (run / "log.txt").read_text()
    assert "stage selection finished in" in log and "stage skills finished in" in log
    assert "unipred.learning.selection: step 1: added" in log  # the selection's own events
    assert "run stopped after" in log and "Interrupt" in log and "run finished in" in log
    from unipred_pddl import version

    versions = json.loads((run / "versions.json").read_text())
    assert versions["unipred_pddl"] == version() and "git_commit" in versions and "resumed_with" not in versions
    assert metrics["unipred_version"] == version()
    assert LearnConfig.from_json(json.loads((run / "config.json").read_text())) == cfg.seeded()


def test_a_run_folder_refuses_a_different_config(tmp_path: Path) -> None:
    from unipred_pddl.learning.pipeline import Run

    Run(tmp_path, LearnConfig(seed=0))
    Run(tmp_path, LearnConfig(seed=0))  # same config: fine
    with pytest.raises(RunFolderError, match="seed"):
        Run(tmp_path, LearnConfig(seed=1))
