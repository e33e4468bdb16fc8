"""The LLM proposer's phases and ablation switches with a stub client (no training, no network)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "learning"))
from toyworld import make_dataset

from unipred_pddl.learning.proposers import History, HistoryEntry, build_context
from unipred_pddl.learning.proposers.llm import LLMProposer, LLMProposerConfig, make_proposer
from unipred_pddl.llm import Budget, ChatMessage, ChatResponse, Usage

COMPLETION = """```pddl
(define (domain toy) (:requirements :strips :typing) (:types robot ball - object)
  (:predicates (holding ?r - robot ?b - ball) (far ?b - ball))
  (:action pick :parameters (?robot0 - robot ?ball1 - ball) :effect (holding ?robot0 ?ball1))
  (:action place :parameters (?robot0 - robot ?ball1 - ball) :effect (and (not (holding ?robot0 ?ball1)) (far ?ball1)))
  (:action move :parameters (?robot0 - robot) :effect (and)))
```"""
PATTERN = "(:pattern (far ?b - ball) (place (far ?ball1)) (pick (not (far ?ball1))))"


class Stub:
    """A ChatClient answering from a list (the last answer repeats) and keeping the prompts."""

    def __init__(self, answers: Sequence[str]) -> None:
        self.answers = list(answers)
        self.model = "stub"
        self.budget = Budget()
        self.prompts: list[str] = []

    def complete(self, messages: Sequence[ChatMessage]) -> ChatResponse:
        self.prompts.append(messages[-1].content)
        text = self.answers.pop(0) if len(self.answers) > 1 else self.answers[0]
        self.budget.charge_attempt()
        self.budget.charge_usage(Usage(10, 5))
        return ChatResponse(text, Usage(10, 5))


CTX = build_context(make_dataset(n_traj=4))


def tried(hyps, loss: float = 0.3, accepted: bool = False) -> History:
    return History([HistoryEntry(h, loss, 40.0, accepted) for h in hyps])


def test_seeds_then_refinement_with_scores_then_stop() -> None:
    stub = Stub([COMPLETION, PATTERN])
    p = LLMProposer(stub, LLMProposerConfig(queries_per_predicate=1, max_iterations=5))
    seeds = p.propose(CTX, History())
    assert sorted(p.predicate_name(h) for h in seeds) == ["far", "holding"]
    assert "Demonstration 1" in stub.prompts[0] and "(:action pick" in stub.prompts[0]
    hist = tried(seeds)
    refined = p.propose(CTX, hist)
    assert refined and "; score 40.0" in stub.prompts[1]
    assert {(e.controller, int(e.kind)) for e in refined[0].effects} == {("place", 1), ("pick", -1)}
    for h in refined:
        hist.add(HistoryEntry(h, 0.001, 95.0, True))
    while p.propose(CTX, hist):
        pass
    assert p.stop_reason and p.metrics()["llm_queries"] == len(stub.prompts)


def test_single_shot_no_feedback_no_completion_and_target() -> None:
    one = LLMProposer(Stub([COMPLETION]), LLMProposerConfig(single_shot=True))
    seeds = one.propose(CTX, History())
    assert seeds and one.propose(CTX, tried(seeds)) == [] and "single shot" in one.stop_reason
    stub = Stub([COMPLETION, PATTERN])
    nf = LLMProposer(stub, LLMProposerConfig(no_feedback=True))
    s = nf.propose(CTX, History())
    nf.propose(CTX, tried(s))
    assert "score" not in stub.prompts[1].lower()
    cold = Stub([PATTERN])
    nc = LLMProposer(cold, LLMProposerConfig(no_completion=True))
    got = nc.propose(CTX, History())
    assert got and "Patterns tried so far" in cold.prompts[0] and "(define" not in cold.prompts[0].split("```")[-1]
    assert nc.events[0]["kind"] == "cold_start"
    tgt = LLMProposer(Stub([COMPLETION]), LLMProposerConfig(target_accepted=1))
    s = tgt.propose(CTX, History())
    assert tgt.propose(CTX, tried(s[:1], 0.001, True)) == [] and "target" in tgt.stop_reason


def test_no_semantics_prompts_hide_names_and_answers_map_back() -> None:
    stub = Stub(["(:pattern (q ?b - ball) (a2 (q ?x2)) (a1 (not (q ?x2))))"])
    p = LLMProposer(stub, LLMProposerConfig(no_semantics=True, no_completion=True))
    got = p.propose(CTX, History())
    assert all(w not in stub.prompts[0] for w in ("(:action pick", "(:action place", "(:action move", "(pick "))
    [h] = got
    assert {(e.controller, int(e.kind)) for e in h.effects} == {("place", 1), ("pick", -1)}


def test_factory_needs_an_endpoint_and_a_log_dir(tmp_path: Path, monkeypatch) -> None:
    import pytest

    monkeypatch.delenv("UNIPRED_LLM_BASE_URL", raising=False)
    with pytest.raises(ValueError, match="no LLM endpoint configured"):
        make_proposer({})
    with pytest.raises(ValueError, match="needs log_dir"):
        make_proposer({"base_url": "http://127.0.0.1:9/v1", "model": "m"})
    with pytest.raises(ValueError, match="unknown options"):
        make_proposer({"temprature": 0.1})
    p = make_proposer({"base_url": "http://127.0.0.1:9/v1", "model": "m", "log_dir": str(tmp_path),
                       "single_shot": True})
    assert p.config.single_shot and (tmp_path / "llm_calls.jsonl").is_file()


def test_default_proposer_is_offline_without_an_endpoint() -> None:
    from unipred_pddl.learning.proposers.llm import default_proposer

    assert default_proposer({}) == "offline"
    assert default_proposer({"UNIPRED_LLM_BASE_URL": "http://127.0.0.1:8000/v1"}) == "llm"
