"""The LLM proposer in the invention loop against a scripted local chat server, and replay.

The toy world (tests/learning/toyworld.py): a robot picks, places and moves balls; the hidden
truths are holding(r, b) [pick+, place-] and a robot-only "hand busy" [pick+, place-].
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch
from fake_chat_server import FakeChatServer, Reply

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "learning"))
from toyworld import make_dataset

from unipred_pddl.learning.classifiers import TrainConfig
from unipred_pddl.learning.invention import InventionConfig, PredicatePool, invent_predicates
from unipred_pddl.learning.proposers import replay
from unipred_pddl.learning.proposers.llm import LLMProposer, LLMProposerConfig
from unipred_pddl.llm import LLMConfig, OpenAICompatibleClient, Recorder

KEY = "sk-loop-SECRET-987"
ACTIONS = """
  (:action pick :parameters (?robot0 - robot ?ball1 - ball)
    :precondition (and)
    :effect (and (holding ?robot0 ?ball1) (busy ?robot0) (hand-empty ?robot0 ?ball1) (at ?ball1 ?robot0)))
  (:action place :parameters (?robot0 - robot ?ball1 - ball)
    :effect (and (not (holding ?robot0 ?ball1)) (far ?ball1)))
  (:action move :parameters (?robot0 - robot)
    :effect (busy ?robot0))
"""
COMPLETION = ("Sure. I reasoned about the demonstrations (the robot never picks twice) and got:\n\n```pddl\n"
              "(define (domain toy)\n  (:requirements :strips :typing)\n  (:types robot ball - object)\n"
              "  (:predicates (holding ?r - robot ?b - ball) (busy ?r - robot) (hand-empty ?r - robot)\n"
              "               (at ?b - ball ?l - location) (far ?b - ball))\n" + ACTIONS.rstrip() +
              "\n")  # truncated: the closing parenthesis of define and the fence are missing
REFINE_BUSY = """Looking at the scores, move should not change it:
```pddl
(:pattern (busy ?r - robot) (pick (busy ?robot0)) (place (not (busy ?robot0))))
(:pattern (busy ?r - robot ?b - ball) (pick (busy ?robot0)))
```"""
SCRIPT = [
    Reply("I am not sure what you mean."),  # completion 1: garbage
    Reply("late", delay_s=3.0),  # completion 2: a timeout ...
    Reply("slow down", status=429, headers={"Retry-After": "0"}),  # ... then a 429 ...
    Reply(COMPLETION),  # ... then prose-wrapped, truncated PDDL with bad predicates
    Reply(REFINE_BUSY),  # refinement of the worst seed
]  # afterwards: HTTP 500 until the call budget ends
MAX_CALLS = 9
FAMILY_CFG = LLMProposerConfig(queries_per_predicate=2, max_iterations=6, completion_attempts=3)


def invention_config() -> InventionConfig:
    return InventionConfig(accept_threshold=0.02, train=TrainConfig(epochs=40, seed=0))


def run_llm(url: str, folder: Path) -> tuple[PredicatePool, LLMProposer]:
    cfg = LLMConfig(url, "scripted", api_key_env="LOOP_KEY", timeout_s=1.0, max_retries=3, backoff_s=0.0,
                    max_calls=MAX_CALLS)
    client = OpenAICompatibleClient(cfg, Recorder(folder / "llm_calls.jsonl"), environ={"LOOP_KEY": KEY},
                                    sleep=lambda s: None)
    prop = LLMProposer(client, FAMILY_CFG, log_dir=folder)
    pool = invent_predicates(make_dataset(n_traj=16), prop, (), invention_config())
    return pool, prop


def effects(h) -> set:
    return {(e.controller, int(e.kind), e.arg_map) for e in h.effects}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, PredicatePool, LLMProposer, FakeChatServer]:
    torch.set_num_threads(1)
    folder = tmp_path_factory.mktemp("llm_run")
    with FakeChatServer(SCRIPT) as srv:
        pool, prop = run_llm(srv.url, folder)
    return folder, pool, prop, srv


def test_loop_finishes_keeps_what_it_learned_and_logs_every_bad_answer(recorded) -> None:
    folder, pool, prop, srv = recorded
    assert len(srv.requests) == MAX_CALLS  # the budget, not the script, ended the LLM's part
    got = [effects(e.hypothesis) for e in pool.entries]
    assert {("pick", 1, (0, 1)), ("place", -1, (0, 1))} in got  # holding, from the completion
    assert {("pick", 1, (0,)), ("place", -1, (0,))} in got  # busy, found by refinement after feedback
    events = [json.loads(line) for line in (folder / "llm_log.jsonl").read_text().splitlines()]
    kinds = [(e["kind"], e.get("outcome")) for e in events]
    assert kinds[0] == ("completion", "bad_answer") and "no (define (domain" in events[0]["reason"]
    comp = events[1]
    assert comp["kind"] == "completion" and comp["outcome"] == "ok"
    assert any("closing parenthes" in r for r in comp["repairs"])
    problems = " | ".join(comp["problems"])
    assert "hand-empty: wrong arity" in problems and "at: unknown type location" in problems
    refine = [e for e in events if e["kind"] == "refine"]
    assert refine[0]["predicate"] == "busy" and any("wrong arity" in p for p in refine[0]["problems"])
    errors = [e for e in events if e.get("outcome") == "llm_error"]
    assert errors and errors[-1]["error_kind"] == "budget"
    assert events[-1]["kind"] == "stop" or prop.stop_reason.startswith("LLM budget spent")
    m = prop.metrics()
    assert m["llm_calls"] == MAX_CALLS and m["llm_bad_answers"] >= 1 and m["llm_tokens"] > 0
    assert pool.metrics["stop"] == "proposer exhausted" and sum(pool.metrics["accepted_per_iteration"]) == len(pool)
    # the refinement prompt fed back the scores of the tried patterns
    refine_prompt = srv.requests[4]["body"]["messages"][1]["content"]
    assert "; score" in refine_prompt and "(move (busy ?robot0))" in refine_prompt
    assert KEY not in (folder / "llm_calls.jsonl").read_text()


def test_recorded_run_replays_to_identical_pool_and_classifiers(recorded, tmp_path: Path) -> None:
    folder, pool, _, _ = recorded
    prop = replay.make_proposer({"transcript": str(folder), "log_dir": str(tmp_path),
                                 **{k: v for k, v in FAMILY_CFG.to_json().items()}})
    again = invent_predicates(make_dataset(n_traj=16), prop, (), invention_config())
    assert [e.hypothesis.key for e in again.history] == [e.hypothesis.key for e in pool.history]
    assert [(e.name, e.hypothesis.key, e.val_loss) for e in again.entries] == \
        [(e.name, e.hypothesis.key, e.val_loss) for e in pool.entries]
    for a, b in zip(again.entries, pool.entries, strict=True):
        sa, sb = a.classifier.net.state_dict(), b.classifier.net.state_dict()
        assert sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)
    assert prop.metrics()["llm_calls"] == MAX_CALLS
