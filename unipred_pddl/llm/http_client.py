"""An OpenAI-compatible ``/chat/completions`` client on the standard library only.

Works with OpenAI, Qwen's compatible mode, Gemini's OpenAI-compatible API, Ollama, vLLM and the
llama.cpp server: they all take ``POST {base_url}/chat/completions`` with a bearer key. The key is
read from an environment variable when the client is built and lives only in the request header;
it is never logged, recorded or put in an error message.

Retries: HTTP 429 and 5xx, timeouts and refused connections are retried with exponential backoff
(honouring ``Retry-After``), up to ``max_retries``; other 4xx end the call at once. Every HTTP try
counts against the run's call budget, so a server that keeps failing ends the run's LLM use
instead of looping.
"""

from __future__ import annotations

import email.utils
import json
import os
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .client import (
    Budget,
    ChatMessage,
    ChatRequest,
    ChatResponse,
    LLMError,
    Usage,
    estimate_tokens,
)
from .record import Recorder, safe_endpoint

LOOPBACK = ("127.0.0.1", "localhost", "::1")
ENV_BASE_URL = "UNIPRED_LLM_BASE_URL"
ENV_MODEL = "UNIPRED_LLM_MODEL"
ENV_KEY_NAME = "UNIPRED_LLM_API_KEY_ENV"


@dataclass(frozen=True)
class LLMConfig:
    """Where and how to ask. ``api_key_env`` names the variable holding the key (the key itself is
    never part of a config, so configs can be saved with a run)."""

    base_url: str
    model: str
    temperature: float = 0.2
    api_key_env: str = "OPENAI_API_KEY"
    timeout_s: float = 120.0
    max_retries: int = 4
    backoff_s: float = 2.0
    max_backoff_s: float = 60.0
    max_tokens: int | None = 4096  # per answer
    max_calls: int | None = 200  # per run, HTTP tries included
    max_total_tokens: int | None = 2_000_000  # per run

    def to_json(self) -> dict[str, Any]:
        return {"base_url": safe_endpoint(self.base_url), "model": self.model, "temperature": self.temperature,
                "api_key_env": self.api_key_env, "timeout_s": self.timeout_s, "max_retries": self.max_retries,
                "backoff_s": self.backoff_s, "max_backoff_s": self.max_backoff_s, "max_tokens": self.max_tokens,
                "max_calls": self.max_calls, "max_total_tokens": self.max_total_tokens}

    @staticmethod
    def from_env(environ: Mapping[str, str] | None = None, **overrides: Any) -> LLMConfig | None:
        """The endpoint configured in ``UNIPRED_LLM_BASE_URL`` / ``UNIPRED_LLM_MODEL`` (and
        ``UNIPRED_LLM_API_KEY_ENV``), or ``None`` when none is: then the offline proposer is used."""
        env = os.environ if environ is None else environ
        base = overrides.pop("base_url", None) or env.get(ENV_BASE_URL, "")
        if not base:
            return None
        model = overrides.pop("model", None) or env.get(ENV_MODEL, "") or "gpt-4o"
        key_env = overrides.pop("api_key_env", None) or env.get(ENV_KEY_NAME, "") or "OPENAI_API_KEY"
        return LLMConfig(base, model, api_key_env=key_env, **overrides)


def is_loopback(url: str) -> bool:
    return (urllib.parse.urlsplit(url).hostname or "") in LOOPBACK


def _retry_after(value: str | None) -> float | None:
    """Seconds from a ``Retry-After`` header (delta-seconds or an HTTP date)."""
    if not value:
        return None
    value = value.strip()
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - time.time())


def _content_text(content: Any) -> str:
    """``message.content`` as text (a string, or a list of parts as some servers send)."""
    if content is None:
        return ""
    if isinstance(content, str):
        return content
    if isinstance(content, list):
        return "".join(str(p.get("text", "")) if isinstance(p, dict) else str(p) for p in content)
    return str(content)


class OpenAICompatibleClient:
    """``ChatClient`` over HTTP. ``sleep`` is injectable so tests need not wait for backoff."""

    def __init__(self, config: LLMConfig, recorder: Recorder | None = None, budget: Budget | None = None,
                 environ: Mapping[str, str] | None = None, sleep: Callable[[float], None] = time.sleep) -> None:
        env = os.environ if environ is None else environ
        self.config = config
        self.model = config.model
        self._key = env.get(config.api_key_env, "")
        self.budget = budget or Budget(config.max_calls, config.max_total_tokens)
        self.recorder = recorder
        self._sleep = sleep
        url = config.base_url.rstrip("/")
        self._url = url if url.endswith("/chat/completions") else url + "/chat/completions"
        handlers: list[urllib.request.BaseHandler] = []
        if is_loopback(self._url):  # a local server is never reached through a proxy
            handlers.append(urllib.request.ProxyHandler({}))
        self._opener = urllib.request.build_opener(*handlers)
        if recorder is not None:
            recorder.add_secret(self._key)  # scrubbed from every line written
            recorder.header(config.model, config.temperature, config.max_tokens, config.base_url,
                            config.max_calls, config.max_total_tokens)

    def request(self, messages: Sequence[ChatMessage]) -> ChatRequest:
        return ChatRequest(self.model, tuple(messages), self.config.temperature, self.config.max_tokens)

    def complete(self, messages: Sequence[ChatMessage]) -> ChatResponse:
        req = self.request(messages)
        t0 = time.monotonic()
        attempts: list[dict[str, Any]] = []
        try:
            resp = self._complete(req, attempts)
        except LLMError as e:
            if self.recorder is not None:
                self.recorder.call(req, None, e, attempts, time.monotonic() - t0)
            raise
        if self.recorder is not None:
            self.recorder.call(req, resp, None, attempts, time.monotonic() - t0)
        return resp

    def _complete(self, req: ChatRequest, attempts: list[dict[str, Any]]) -> ChatResponse:
        body = json.dumps(req.to_json()).encode()
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self._key:
            headers["Authorization"] = f"Bearer {self._key}"
        prompt_estimate = estimate_tokens("".join(m.content for m in req.messages))
        last: LLMError | None = None
        for attempt in range(self.config.max_retries + 1):
            self.budget.check(prompt_estimate)
            self.budget.charge_attempt()
            wait: float | None = None
            t = time.monotonic()
            try:
                http_req = urllib.request.Request(self._url, data=body, headers=headers, method="POST")
                with self._opener.open(http_req, timeout=self.config.timeout_s) as r:
                    raw = r.read()
                attempts.append({"status": 200, "s": round(time.monotonic() - t, 4)})
                return self._parse(raw, req, attempt + 1)
            except urllib.error.HTTPError as e:
                detail = e.read()[:300].decode("utf-8", "replace")
                if self._key:  # a server that echoes the request must not leak the key into logs
                    detail = detail.replace(self._key, "***REDACTED***")
                attempts.append({"status": e.code, "s": round(time.monotonic() - t, 4)})
                last = LLMError(f"HTTP {e.code} from {safe_endpoint(self._url)}: {detail.strip()}", "http", e.code)
                if e.code != 429 and e.code < 500:
                    raise last from None
                wait = _retry_after(e.headers.get("Retry-After") if e.headers else None)
            except TimeoutError:
                attempts.append({"status": "timeout", "s": round(time.monotonic() - t, 4)})
                last = LLMError(f"no answer from {safe_endpoint(self._url)} within {self.config.timeout_s} s",
                                "timeout")
            except urllib.error.URLError as e:
                reason = e.reason
                kind = "timeout" if isinstance(reason, TimeoutError) else "connection"
                attempts.append({"status": kind, "s": round(time.monotonic() - t, 4)})
                last = LLMError(f"cannot reach {safe_endpoint(self._url)}: {reason}", kind)
            except (ConnectionError, OSError) as e:
                attempts.append({"status": "connection", "s": round(time.monotonic() - t, 4)})
                last = LLMError(f"connection to {safe_endpoint(self._url)} failed: {e}", "connection")
            if attempt < self.config.max_retries:
                backoff = self.config.backoff_s * (2 ** attempt)
                delay = min(self.config.max_backoff_s, wait if wait is not None else backoff)
                attempts[-1]["wait_s"] = round(delay, 3)
                self._sleep(delay)
        assert last is not None
        raise LLMError(f"{last} (gave up after {self.config.max_retries + 1} tries)", last.kind, last.status)

    def _parse(self, raw: bytes, req: ChatRequest, attempts: int) -> ChatResponse:
        try:
            d = json.loads(raw)
            choice = d["choices"][0]
            text = _content_text(choice.get("message", {}).get("content"))
        except (ValueError, KeyError, IndexError, TypeError, AttributeError):
            raise LLMError(f"{safe_endpoint(self._url)} sent no chat-completions answer: "
                           f"{raw[:200].decode('utf-8', 'replace')!r}", "bad_response") from None
        u = d.get("usage") if isinstance(d, dict) else None
        if isinstance(u, dict) and ("prompt_tokens" in u or "completion_tokens" in u):
            usage = Usage(int(u.get("prompt_tokens") or 0), int(u.get("completion_tokens") or 0))
        else:
            usage = Usage(estimate_tokens("".join(m.content for m in req.messages)), estimate_tokens(text), True)
        self.budget.charge_usage(usage)
        return ChatResponse(text, usage, str(d.get("model", "")), str(choice.get("finish_reason") or ""), attempts)
