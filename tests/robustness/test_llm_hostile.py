"""The LLM path against hostile or dead OpenAI-compatible servers on 127.0.0.1.

Each misbehaviour of the scripted server (tests/llm/fake_chat_server.py) ends as what it is: a
``timeout``, ``connection``, ``http`` or ``bad_response`` LLM error, a spent budget, a bad answer
with its reason, or an answer with notes on the fields that were replaced; the proposer never
raises, the transcript replays the same outcome, and ``unipred learn`` against a dead endpoint
ends loudly with exit code 1 (or builds the model with ``--allow-empty-pool``). Deadlines here
are short (0.3 to 0.5 s), so the module runs in about half a minute.
"""

from __future__ import annotations

import json
import math
import socket
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "llm"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "learning"))
from fake_chat_server import FakeChatServer, Reply
from toyworld import make_dataset

from unipred_pddl.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK
from unipred_pddl.learning.config import EndpointConfig, ProposerConfig
from unipred_pddl.learning.config_io import ConfigError
from unipred_pddl.learning.proposers.base import History, build_context
from unipred_pddl.learning.proposers.llm import LLMProposer, LLMProposerConfig, make_proposer
from unipred_pddl.llm import (
    BudgetExhausted,
    ChatMessage,
    LLMConfig,
    LLMConfigError,
    LLMError,
    OpenAICompatibleClient,
    Recorder,
    ReplayClient,
    read_transcript,
)

MSG = [ChatMessage("user", "complete the domain")]
DEEP = 10**5
def client(url: str, tmp: Path | None = None, sleeps: list[float] | None = None,
           **kw: Any) -> OpenAICompatibleClient:
    # a try's deadline far above a loopback reply on a loaded machine (two test suites on two cores
    # once took over 0.5 s); the deadline tests set their own
    options: dict[str, Any] = {"timeout_s": 5.0, "max_retries": 0, "backoff_s": 0.01, **kw}
    rec = Recorder(tmp / "llm_calls.jsonl") if tmp is not None else None
    return OpenAICompatibleClient(LLMConfig(url, "hostile-test", **options), rec, environ={},
                                  sleep=sleeps.append if sleeps is not None else (lambda s: None))


def free_port() -> int:
    """A loopback port nobody listens on (bound, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def fail(c: OpenAICompatibleClient) -> LLMError:
    with pytest.raises(LLMError) as e:
        c.complete(MSG)
    return e.value


# -- deadlines and budgets ------------------------------------------------------------------------------

def test_a_trickling_server_cannot_extend_the_deadline_of_a_try(tmp_path: Path) -> None:
    with FakeChatServer([Reply("hello there", trickle_s=0.05)] * 2) as srv:  # ~10 s for the whole body
        c = client(srv.url, tmp_path, timeout_s=0.5, max_retries=1)
        t0 = time.monotonic()
        err = fail(c)
        took = time.monotonic() - t0
    assert err.kind == "timeout" and "within 0.5 s" in str(err) and "gave up after 2 tries" in str(err)
    assert 0.9 < took < 2.5  # two tries of 0.5 s each, although bytes kept arriving
    _, calls = read_transcript(tmp_path / "llm_calls.jsonl")
    assert [a["status"] for a in calls[0]["attempts"]] == ["timeout", "timeout"]
    assert calls[0]["error"]["kind"] == "timeout"


def test_a_slow_server_spends_the_run_time_budget_then_the_run_stops_asking() -> None:
    with FakeChatServer([], fallback=Reply("late", delay_s=3.0)) as srv:
        c = client(srv.url, timeout_s=0.3, max_retries=10, max_seconds=0.8)
        t0 = time.monotonic()
        with pytest.raises(BudgetExhausted, match="time budget") as e:
            c.complete(MSG)
        assert time.monotonic() - t0 < 1.6 and len(srv.requests) <= 3
        assert "last error: no complete answer" in str(e.value)
        with pytest.raises(BudgetExhausted, match="time budget"):
            c.complete(MSG)  # the next query is refused before any request
        asked = len(srv.requests)
    assert c.budget.seconds >= 0.8 - 0.31 and c.budget.to_json()["llm_max_seconds"] == 0.8
    assert asked == len(srv.requests)


def test_a_try_never_gets_more_time_than_the_run_has_left() -> None:
    with FakeChatServer([Reply("late", delay_s=3.0)]) as srv:
        c = client(srv.url, timeout_s=30.0, max_seconds=0.4)
        t0 = time.monotonic()
        err = fail(c)
    assert err.kind == "timeout" and time.monotonic() - t0 < 1.2 and "within 0.4 s" in str(err)


def test_a_dead_endpoint_is_a_connection_error_retried_with_backoff() -> None:
    sleeps: list[float] = []
    c = client(f"http://127.0.0.1:{free_port()}/v1", sleeps=sleeps, max_retries=2)
    err = fail(c)
    assert err.kind == "connection" and "refused" in str(err).lower() and "gave up after 3 tries" in str(err)
    assert sleeps == [0.01, 0.02] and c.budget.calls == 3 and c.budget.answers == 0


def test_a_connection_closed_mid_body_is_retried() -> None:
    with FakeChatServer([Reply("cut", close_after=10), Reply("whole")]) as srv:
        r = client(srv.url, max_retries=1).complete(MSG)
    assert r.text == "whole" and r.attempts == 2


# -- size ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("declared", [True, False])
def test_a_huge_answer_is_cut_off_at_the_cap_and_recorded_so(tmp_path: Path, declared: bool) -> None:
    cap = 64 * 1024
    with FakeChatServer([Reply(huge=4 * 1024 * 1024, declare_length=declared)]) as srv:
        r = client(srv.url, tmp_path, max_response_bytes=cap).complete(MSG)
    assert r.text == "" and "larger than max_response_bytes (65536 bytes)" in r.cut_off
    line = (tmp_path / "llm_calls.jsonl").read_text().splitlines()[-1]
    assert len(line) < cap and json.loads(line)["response"]["cut_off"] == r.cut_off
    assert ReplayClient(tmp_path / "llm_calls.jsonl").complete(MSG).cut_off == r.cut_off


def test_an_answer_at_the_cap_is_read_whole() -> None:
    body = FakeChatServer.body_of(Reply("x" * 1000), {"model": "hostile-test"})
    with FakeChatServer([Reply("x" * 1000)]) as srv:
        r = client(srv.url, max_response_bytes=len(body)).complete(MSG)
    assert r.text == "x" * 1000 and not r.cut_off


# -- every field of the response -----------------------------------------------------------------------------

HTML = b"<!DOCTYPE html><html><head><title>Sign in - Corporate Proxy</title></head><body>...</body></html>"


@pytest.mark.parametrize(("reply", "kind", "says"), [
    (Reply(raw=b'{"choices": [{"message": {"content": "unterminated'), "bad_response", "sent no JSON"),
    (Reply(raw=HTML, content_type="text/html"), "bad_response", "an HTML page titled 'Sign in - Corporate Proxy'"),
    (Reply(raw=b"[" * DEEP + b"]" * DEEP), "bad_response", "nested too deeply"),
    (Reply(raw=b'{"object": "chat.completion"}'), "bad_response", "no choices[0]"),
    (Reply(raw=b'{"choices": []}'), "bad_response", "no choices[0]"),
    (Reply(raw=b'{"choices": ["text"]}'), "bad_response", "no choices[0]"),
    (Reply(message={"role": "assistant"}), "bad_response", "content is missing"),
    (Reply(message={"role": "assistant", "content": 42}), "bad_response", "content is a int"),
    (Reply(message={"role": "assistant", "content": None, "refusal": "I can't"}), "bad_response", "refusal"),
    (Reply(message="just text"), "bad_response", "content is missing"),
    (Reply(raw=HTML, status=502, content_type="text/html"), "http", "HTTP 502"),
    (Reply("forbidden model", status=403), "http", "HTTP 403"),
])
def test_a_response_that_is_no_answer_is_an_llm_error_with_its_reason(reply: Reply, kind: str, says: str) -> None:
    with FakeChatServer([reply]) as srv:
        err = fail(client(srv.url))
    assert err.kind == kind and says in str(err), str(err)


def test_an_http_error_page_is_named_by_its_title_and_retried() -> None:
    with FakeChatServer([Reply(raw=HTML, status=503, content_type="text/html")] * 2) as srv:
        err = fail(client(srv.url, max_retries=1))
    assert err.status == 503 and "an HTML page titled" in str(err) and "gave up after 2 tries" in str(err)


@pytest.mark.parametrize("usage", [
    {"prompt_tokens": "12x", "completion_tokens": 3},
    {"prompt_tokens": 3.5, "completion_tokens": 3},
    {"prompt_tokens": -4, "completion_tokens": 3},
    {"prompt_tokens": 10**15, "completion_tokens": 3},
    {"prompt_tokens": True, "completion_tokens": 3},
    {"prompt_tokens": None, "completion_tokens": [1]},
])
def test_usage_counts_that_are_not_integers_are_estimated_with_a_note(usage: dict[str, Any]) -> None:
    with FakeChatServer([Reply("fine answer", usage=usage)]) as srv:
        c = client(srv.url)
        r = c.complete(MSG)
    assert r.text == "fine answer" and r.usage.estimated and 0 < r.usage.total_tokens < 100
    assert r.notes and all("not a token count: estimated" in n for n in r.notes)
    assert c.budget.tokens == r.usage.total_tokens


def test_text_that_is_not_valid_unicode_is_replaced_and_recorded(tmp_path: Path) -> None:
    raw = b'{"choices": [{"message": {"content": "a\\ud800b"}, "finish_reason": "stop"}], "model": "\\udfff"}'
    with FakeChatServer([Reply(raw=raw)]) as srv:
        r = client(srv.url, tmp_path).complete(MSG)
    assert r.text == "a?b" and r.model == "?" and "not valid Unicode" in r.notes[0]
    assert ReplayClient(tmp_path / "llm_calls.jsonl").complete(MSG).text == "a?b"


def test_odd_but_usable_fields_are_read() -> None:
    parts = {"role": "assistant", "content": [{"type": "text", "text": "one "}, "two"]}
    with FakeChatServer([Reply(message=parts, usage={"prompt_tokens": 5.0, "completion_tokens": 2}),
                         Reply("x", usage="lots", finish_reason=7)]) as srv:
        c = client(srv.url)
        a, b = c.complete(MSG), c.complete(MSG)
    assert a.text == "one two" and a.usage.total_tokens == 7 and not a.usage.estimated and not a.notes
    assert b.usage.estimated and b.finish_reason == ""
    assert any("usage is a str" in n for n in b.notes) and any("finish_reason is 7" in n for n in b.notes)


# -- the proposer survives all of it, and the transcript replays it ----------------------------------------

CTX = build_context(make_dataset(n_traj=4))
DEEP_DOMAIN = "```pddl\n(define (domain toy) " + "(" * DEEP + ")" * DEEP + ")\n```"
DEEP_PATTERN = "(:pattern (far ?b - ball) " + "(" * DEEP + ")" * DEEP + ")"


def proposer(c: Any, log: Path, **kw: Any) -> LLMProposer:
    return LLMProposer(c, LLMProposerConfig(**{"completion_attempts": 3, "max_iterations": 3, **kw}), None, (), log)


def events(p: LLMProposer) -> list[tuple[str, str]]:
    return [(e["outcome"], str(e.get("reason", ""))) for e in p.events if e.get("kind") != "stop"]


def run_proposer(p: LLMProposer, rounds: int = 5) -> None:
    for _ in range(rounds):  # bounded: the proposer stops by itself long before
        if p.propose(CTX, History()) == [] and p.stop_reason:
            return


def test_the_proposer_logs_every_misbehaviour_and_replays_it(tmp_path: Path) -> None:
    script = [Reply(DEEP_DOMAIN),  # completion 1: nested beyond the readers
              Reply(huge=1024 * 1024),  # completion 2: over the cap
              Reply(raw=b"<html><title>oops</title></html>", content_type="text/html"),  # completion 3: no JSON
              Reply(DEEP_PATTERN, finish_reason="length"),  # cold start 1: nested, cut off at max_tokens
              Reply("Nothing to add.", usage={"prompt_tokens": "many", "completion_tokens": 4})]  # cold start 2
    rec = tmp_path / "rec"  # then HTTP 500s
    with FakeChatServer(script) as srv:
        p = proposer(client(srv.url, rec, max_response_bytes=256 * 1024), rec)
        run_proposer(p)
    got = events(p)
    assert [o for o, _ in got] == ["bad_answer", "bad_answer", "llm_error", "bad_answer", "bad_answer",
                                   "llm_error"], got
    assert "nests deeper than 200 levels" in got[0][1]
    assert "larger than max_response_bytes (262144 bytes)" in got[1][1]
    assert "no JSON but an HTML page titled 'oops'" in got[2][1]
    assert "nests deeper than 200 levels" in got[3][1] and "hit the max_tokens limit" in got[3][1]
    assert got[4][1].startswith("no (:pattern ...) form") and got[5][1].startswith("HTTP 500")
    assert p.events[4]["response_notes"] == ["usage.prompt_tokens is 'many', not a token count: estimated from "
                                             "characters"]
    assert p.stop_reason == "the cold start gave no usable predicate"
    metrics = p.metrics()
    assert metrics["llm_errors"] == 2 and metrics["llm_bad_answers"] == 4
    assert metrics["llm_first_bad_answer"] == got[0][1] and metrics["llm_first_error"] == got[2][1]
    logged = [json.loads(x) for x in (rec / "llm_log.jsonl").read_text().splitlines()]
    assert [e.get("outcome") for e in logged if e["kind"] != "stop"] == [o for o, _ in got]
    assert all(len(line) < 300_000 for line in (rec / "llm_calls.jsonl").read_text().splitlines())

    again = proposer(ReplayClient(rec / "llm_calls.jsonl"), tmp_path / "replayed")
    run_proposer(again)
    assert events(again) == got and again.stop_reason == p.stop_reason
    assert again.metrics()["llm_calls"] == metrics["llm_calls"]


def test_a_resumed_run_reuses_the_recorded_deep_answer_without_asking_again(tmp_path: Path) -> None:
    options = {"model": "hostile-test", "log_dir": str(tmp_path), "completion_attempts": 1, "max_iterations": 0,
               "max_retries": 0}
    with FakeChatServer([Reply(DEEP_DOMAIN)], fallback=Reply("must not be asked", status=400)) as srv:
        first = make_proposer({**options, "base_url": srv.url})
        assert first.propose(CTX, History()) == [] and len(srv.requests) == 1
        resumed = make_proposer({**options, "base_url": srv.url})  # the same run folder: its transcript is read
        assert resumed.propose(CTX, History()) == []
        assert len(srv.requests) == 1  # answered from the transcript
    assert events(resumed) == events(first) and "nests deeper than 200 levels" in events(first)[0][1]


def test_errors_in_a_row_end_the_proposer(tmp_path: Path) -> None:
    c = client(f"http://127.0.0.1:{free_port()}/v1")
    p = proposer(c, tmp_path, completion_attempts=10, max_iterations=50, max_consecutive_errors=3)
    run_proposer(p, rounds=20)
    assert [o for o, _ in events(p)] == ["llm_error"] * 3
    assert p.stop_reason.startswith("3 LLM calls in a row failed; the last: connection to")
    assert c.budget.calls == 3 and p.metrics()["llm_first_error"].startswith("connection to")


# -- configuration ----------------------------------------------------------------------------------------

def test_limits_are_checked_and_reach_the_client(tmp_path: Path) -> None:
    for bad in ({"timeout_s": -1.0}, {"timeout_s": 0.0}, {"max_seconds": math.nan}, {"max_calls": -3},
                {"max_response_bytes": 0}):
        with pytest.raises(ConfigError, match=f"proposer.endpoint.{next(iter(bad))}"):
            EndpointConfig(**bad)
        with pytest.raises(LLMConfigError, match=next(iter(bad))):
            LLMConfig("http://127.0.0.1:1/v1", "m", **bad)
    with pytest.raises(LLMConfigError, match="expected http"):
        LLMConfig("ftp://127.0.0.1/v1", "m")
    opts = ProposerConfig(name="llm", endpoint=EndpointConfig(
        base_url="http://127.0.0.1:1/v1", model="m", timeout_s=7.5, max_calls=0, max_total_tokens=99,
        max_seconds=0, max_response_bytes=4096)).options()
    p = make_proposer({**opts, "log_dir": str(tmp_path)})
    assert isinstance(p.client, OpenAICompatibleClient)
    cfg = p.client.config
    assert (cfg.timeout_s, cfg.max_calls, cfg.max_total_tokens, cfg.max_seconds, cfg.max_response_bytes) == \
        (7.5, None, 99, None, 4096)  # 0: no limit
    header, _ = read_transcript(tmp_path / "llm_calls.jsonl")
    assert header["max_seconds"] is None and header["max_response_bytes"] == 4096


def test_a_transcript_of_an_earlier_version_replays(tmp_path: Path) -> None:
    c = client("http://127.0.0.1:1/v1")
    req = c.request(MSG)
    rows = [{"type": "header", "format": "unipred-llm-transcript/1", "model": "hostile-test", "temperature": 0.2,
             "max_tokens": 4096, "endpoint": "http://127.0.0.1:1/v1", "max_calls": 200,
             "max_total_tokens": 2000000, "time": 0.0},
            {"type": "call", "seq": 1, "digest": req.digest, "request": req.to_json(), "ok": True,
             "attempts": [{"status": 200, "s": 0.25}], "elapsed_s": 0.25,
             "response": {"text": "old answer", "usage": {"prompt_tokens": 3, "completion_tokens": 2,
                                                          "estimated": False},
                          "model": "hostile-test", "finish_reason": "stop", "attempts": 1}}]
    (tmp_path / "llm_calls.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    rp = ReplayClient(tmp_path / "llm_calls.jsonl")
    r = rp.complete(MSG)
    assert (r.text, r.cut_off, r.notes, r.usage.total_tokens) == ("old answer", "", (), 5)
    assert rp.budget.max_seconds is None and rp.budget.seconds == 0.25 and rp.budget.calls == 1


def test_an_empty_pool_from_any_proposer_ends_invention_with_its_reason(tmp_path: Path) -> None:
    from envs2d import make_env
    from envs2d.oracle import demo_source
    from unipred_pddl.learning.config import DataConfig, LearnConfig
    from unipred_pddl.learning.pipeline import EmptyPoolError, run_pipeline

    env = make_env("table_clean")
    cfg = LearnConfig(data=DataConfig(domain="table_clean", demos=2))
    stats = {"classifier_trainings": 4, "stop": "proposer exhausted"}
    with pytest.raises(EmptyPoolError, match=r"empty basic pool: the offline proposer accepted no predicate "
                                             r"\(4 hypotheses trained; stopped: proposer exhausted\)") as e:
        run_pipeline(tmp_path / "run", cfg, env.given_domain(), demo_source(env), invent=lambda *a: ([], stats))
    assert e.value.stats == stats and not (tmp_path / "run" / "stages" / "invention.json").exists()
    assert "empty basic pool" in (tmp_path / "run" / "log.txt").read_text()


# -- unipred learn ------------------------------------------------------------------------------------------

def learn(out: Path, url: str, *extra: str) -> Any:
    from unipred_pddl.cli import get_app

    args = ["learn", "--domain", "table_clean", "--demos", "2", "--sampler-epochs", "2", "--out", str(out),
            "--proposer", "llm", "--llm-base-url", url, "--llm-model", "hostile-test", "--llm-timeout", "0.5",
            "--llm-max-seconds", "1", *extra]
    return CliRunner().invoke(get_app(), args)


@pytest.mark.parametrize(("flag", "value"), [("--llm-timeout", "-1"), ("--llm-timeout", "0"),
                                             ("--llm-max-seconds", "nan"), ("--llm-max-calls", "-2"),
                                             ("--llm-max-tokens", "-1")])
def test_bad_llm_flags_are_bad_input_naming_the_flag(tmp_path: Path, flag: str, value: str) -> None:
    r = learn(tmp_path / "run", "http://127.0.0.1:1/v1", flag, value)
    assert r.exit_code == EXIT_BAD_INPUT and f"error: {flag}: expected a" in r.output, r.output
    assert not (tmp_path / "run").exists()


def test_a_dead_endpoint_ends_learn_loudly_and_the_same_command_resumes(tmp_path: Path) -> None:
    port = free_port()
    url = f"http://127.0.0.1:{port}/v1"
    run = tmp_path / "run"
    r = learn(run, url)
    assert r.exit_code == EXIT_FAILED, r.output
    out = " ".join(r.output.split())
    assert "invention ended with an empty basic pool: every LLM call failed: 1 queries, 1 HTTP tries" in out
    assert "the first error: LLM time budget spent" in out and "Connection refused" in out
    assert "Rerun the same command to resume" in out and "--allow-empty-pool" in out
    assert "Traceback" not in r.output and not (run / "model").exists()
    assert not (run / "stages" / "invention.json").exists()  # invention left unfinished: a rerun resumes it

    # the endpoint comes back and answers (nothing usable): the same command asks again, and ends loudly
    # with what the answers were
    with FakeChatServer([], fallback=Reply("I have no idea."), port=port) as srv:
        r = learn(run, url, "--single-shot")
        assert r.exit_code == EXIT_BAD_INPUT and "different config" in r.output  # another command: refused
        r = learn(run, url)
        assert len(srv.requests) >= 1
    out = " ".join(r.output.split())
    assert r.exit_code == EXIT_FAILED and "the llm proposer accepted no predicate" in out, r.output
    assert "the first bad answer: no (define (domain ...)) block in the answer" in out


def test_allow_empty_pool_builds_the_model_with_the_given_predicates_only(tmp_path: Path) -> None:
    r = learn(tmp_path / "run", f"http://127.0.0.1:{free_port()}/v1", "--allow-empty-pool")
    assert r.exit_code == EXIT_OK, r.output
    assert "empty basic pool" in " ".join(r.output.split()) and (tmp_path / "run" / "model" / "model.json").is_file()
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["pool_size"] == 0 and metrics["llm_answers"] == 0 and metrics["llm_first_error"]
