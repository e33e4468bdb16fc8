"""The OpenAI-compatible client against a scripted local server; recording and replay."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fake_chat_server import FakeChatServer, Reply

from unipred_pddl.llm import (
    BudgetExhausted,
    ChatMessage,
    LLMConfig,
    LLMError,
    OpenAICompatibleClient,
    Recorder,
    ReplayClient,
    ReplayMiss,
    read_transcript,
)

KEY = "sk-test-SECRET-123456"
MSG = [ChatMessage("system", "be brief"), ChatMessage("user", "say hi")]


def make_client(url: str, tmp: Path | None = None, sleeps: list[float] | None = None,
                **kw: object) -> OpenAICompatibleClient:
    cfg = LLMConfig(url, "test-model", api_key_env="TEST_LLM_KEY", timeout_s=kw.pop("timeout_s", 2.0),
                    backoff_s=0.01, **kw)
    rec = Recorder(tmp / "llm_calls.jsonl") if tmp else None
    return OpenAICompatibleClient(cfg, rec, environ={"TEST_LLM_KEY": KEY},
                                  sleep=(sleeps.append if sleeps is not None else (lambda s: None)))


def test_answer_usage_and_key_handling(tmp_path: Path) -> None:
    with FakeChatServer([Reply("hello"), Reply("again", usage=False)]) as srv:
        c = make_client(srv.url, tmp_path)
        r = c.complete(MSG)
        assert r.text == "hello" and r.usage.prompt_tokens == 11 and not r.usage.estimated
        r2 = c.complete(MSG)
        assert r2.usage.estimated and r2.usage.completion_tokens == 2  # "again": 5 chars ~ 2 tokens
    req = srv.requests[0]
    assert req["path"] == "/v1/chat/completions"
    assert req["headers"]["Authorization"] == f"Bearer {KEY}"
    assert req["body"]["temperature"] == 0.2 and req["body"]["model"] == "test-model"
    assert c.budget.calls == 2 and c.budget.tokens == 18 + r2.usage.total_tokens
    text = (tmp_path / "llm_calls.jsonl").read_text()
    assert KEY not in text
    header, calls = read_transcript(tmp_path / "llm_calls.jsonl")
    assert header["model"] == "test-model" and len(calls) == 2 and calls[0]["response"]["text"] == "hello"


def test_429_then_success_respects_retry_after() -> None:
    sleeps: list[float] = []
    with FakeChatServer([Reply("slow down", status=429, headers={"Retry-After": "0.05"}), Reply("ok")]) as srv:
        c = make_client(srv.url, sleeps=sleeps)
        r = c.complete(MSG)
    assert r.text == "ok" and r.attempts == 2 and sleeps == [0.05] and c.budget.calls == 2


def test_timeout_is_retried_with_backoff() -> None:
    sleeps: list[float] = []
    # the late reply waits far past the deadline; the deadline leaves a loaded machine room to answer the retry
    with FakeChatServer([Reply("late", delay_s=3.0), Reply("on time")]) as srv:
        c = make_client(srv.url, sleeps=sleeps, timeout_s=0.6)
        r = c.complete(MSG)
    assert r.text == "on time" and sleeps == [0.01]


def test_500s_until_the_call_budget_ends(tmp_path: Path) -> None:
    sleeps: list[float] = []
    with FakeChatServer([]) as srv:  # every request: HTTP 500
        c = make_client(srv.url, tmp_path, sleeps=sleeps, max_retries=10, max_calls=3)
        with pytest.raises(BudgetExhausted, match="call budget"):
            c.complete(MSG)
        assert len(srv.requests) == 3
        with pytest.raises(BudgetExhausted):
            c.complete(MSG)
        assert len(srv.requests) == 3
    assert sleeps == [0.01, 0.02, 0.04]  # exponential backoff
    _, calls = read_transcript(tmp_path / "llm_calls.jsonl")
    assert [c["error"]["kind"] for c in calls] == ["budget", "budget"]
    assert [a["status"] for a in calls[0]["attempts"]] == [500, 500, 500]


def test_client_errors_are_not_retried_and_give_up_after_retries() -> None:
    with FakeChatServer([Reply(f"bad key {KEY}", status=401)]) as srv:  # a server echoing the key
        c = make_client(srv.url)
        with pytest.raises(LLMError) as e:
            c.complete(MSG)
        assert e.value.kind == "http" and e.value.status == 401 and len(srv.requests) == 1
        assert KEY not in str(e.value)
    with FakeChatServer([]) as srv:
        c = make_client(srv.url, max_retries=2)
        with pytest.raises(LLMError, match="gave up after 3 tries"):
            c.complete(MSG)


def test_token_budget_and_empty_answer() -> None:
    with FakeChatServer([Reply("one")]) as srv:
        c = make_client(srv.url, max_total_tokens=20)
        c.complete(MSG)  # 18 tokens
        with pytest.raises(BudgetExhausted, match="token budget"):
            c.complete(MSG)
    with FakeChatServer([Reply("")]) as srv:
        c = make_client(srv.url)
        assert c.complete(MSG).text == ""  # an empty answer is an answer (the parser rejects it)


def test_replay_answers_by_content_and_misses_clearly(tmp_path: Path) -> None:
    with FakeChatServer([Reply("first"), Reply("x", status=503), Reply("second")]) as srv:
        c = make_client(srv.url, tmp_path)
        a = c.complete(MSG)
        b = c.complete([*MSG, ChatMessage("user", "more")])
    rp = ReplayClient(tmp_path / "llm_calls.jsonl")
    assert rp.model == "test-model"
    assert rp.complete(MSG).text == a.text
    assert rp.complete([*MSG, ChatMessage("user", "more")]).text == b.text
    assert rp.budget.calls == c.budget.calls == 3 and rp.budget.tokens == c.budget.tokens
    with pytest.raises(ReplayMiss, match="recorded 1 time"):
        rp.complete(MSG)
    with pytest.raises(ReplayMiss, match="never recorded"):
        rp.complete([ChatMessage("user", "something else")])


def test_replay_reraises_recorded_errors(tmp_path: Path) -> None:
    with FakeChatServer([]) as srv:
        c = make_client(srv.url, tmp_path, max_retries=1)
        with pytest.raises(LLMError):
            c.complete(MSG)
    rp = ReplayClient(tmp_path / "llm_calls.jsonl")
    with pytest.raises(LLMError) as e:
        rp.complete(MSG)
    assert e.value.kind == "http" and e.value.status == 500


def test_config_from_env_and_redacted_json() -> None:
    assert LLMConfig.from_env({}) is None
    cfg = LLMConfig.from_env({"UNIPRED_LLM_BASE_URL": "http://user:pw@127.0.0.1:1/v1?key=abc",
                              "UNIPRED_LLM_MODEL": "qwen-plus"})
    assert cfg is not None and cfg.model == "qwen-plus" and cfg.temperature == 0.2
    dumped = json.dumps(cfg.to_json())
    assert "pw" not in dumped and "abc" not in dumped and "127.0.0.1:1/v1" in dumped
