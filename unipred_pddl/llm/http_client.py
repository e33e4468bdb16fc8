"""An OpenAI-compatible ``/chat/completions`` client on the standard library only.

Works with OpenAI, Qwen's compatible mode, Gemini's OpenAI-compatible API, Ollama, vLLM and the
llama.cpp server: they all take ``POST {base_url}/chat/completions`` with a bearer key. The key is
read from an environment variable when the client is built and lives only in the request header;
it is never logged, recorded or put in an error message.

Deadlines: every HTTP try has one wall-clock deadline (``timeout_s``) covering connecting, sending
and reading the whole body. A socket timeout alone bounds each read, so a server trickling a byte
at a time could hold a call forever; here a timer shuts the socket down when the deadline passes
and the try ends as a ``timeout``. The run's time budget (``max_seconds``) counts every try and
every backoff wait, and a try never gets more time than the budget has left.

Size: the body is read in chunks up to ``max_response_bytes``; a larger one (or one whose
``Content-Length`` says so) is not read further and comes back as an answer with ``cut_off`` set,
which the proposer counts as a bad answer. Error bodies are read up to a few KB.

Parsing: every field of the response is checked (``choices[0].message.content`` a string or text
parts, ``usage`` counts non-negative integers, ``finish_reason`` a string); a body that is no
chat-completions answer (not JSON, an HTML page, JSON nested beyond the decoder) is an
``LLMError`` of kind ``bad_response``; an unusable usage count is estimated from characters, with
a note on the response.

Retries: HTTP 429 and 5xx, timeouts, refused and broken connections are retried with exponential
backoff (honouring ``Retry-After``), up to ``max_retries``; other 4xx and bad responses end the
call at once. Every HTTP try counts against the run's call budget, so a server that keeps failing
ends the run's LLM use instead of looping.
"""

from __future__ import annotations

import email.utils
import http.client
import json
import math
import os
import re
import socket
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import InputError
from .client import (
    Budget,
    BudgetExhausted,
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
ERROR_BODY_BYTES = 4096  # of an HTTP error's body, read for its message
CHUNK_BYTES = 64 * 1024
MAX_USAGE_TOKENS = 10**9  # a usage count above this is not believed (it would spend the budget at once)


class LLMConfigError(InputError, ValueError):
    """An endpoint setting that cannot work (an URL that is not http(s), a negative timeout)."""


@dataclass(frozen=True)
class LLMConfig:
    """Where and how to ask. ``api_key_env`` names the variable holding the key (the key itself is
    never part of a config, so configs can be saved with a run). ``None`` limits are unlimited."""

    base_url: str
    model: str
    temperature: float = 0.2
    api_key_env: str = "OPENAI_API_KEY"
    timeout_s: float = 120.0  # one HTTP try, connect to last byte of the body
    max_retries: int = 4  # tries after the first one for a call (429, 5xx, timeouts, connection errors)
    backoff_s: float = 2.0  # wait before the first retry, doubled after each
    max_backoff_s: float = 60.0  # longest wait between tries (Retry-After included)
    max_tokens: int | None = 4096  # per answer
    max_calls: int | None = 200  # per run, HTTP tries included
    max_total_tokens: int | None = 2_000_000  # per run
    max_seconds: float | None = 1800.0  # per run: time in HTTP tries and backoff waits
    max_response_bytes: int = 512 * 1024  # a larger body is cut off unread and is a bad answer

    def __post_init__(self) -> None:
        parts = urllib.parse.urlsplit(self.base_url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise LLMConfigError(f"LLM base_url {safe_endpoint(self.base_url)!r}: expected http(s)://host[:port]/path")
        positive = {"timeout_s": self.timeout_s, "max_response_bytes": self.max_response_bytes}
        non_negative = {"temperature": self.temperature, "max_retries": self.max_retries,
                        "backoff_s": self.backoff_s, "max_backoff_s": self.max_backoff_s,
                        "max_tokens": self.max_tokens, "max_calls": self.max_calls,
                        "max_total_tokens": self.max_total_tokens, "max_seconds": self.max_seconds}
        for name, v in {**positive, **non_negative}.items():
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or math.isinf(v) \
                    or v < 0 or (name in positive and v == 0):
                need = "a positive" if name in positive else "a non-negative"
                raise LLMConfigError(f"LLM option {name}: expected {need} finite number, got {v!r}")

    def to_json(self) -> dict[str, Any]:
        return {"base_url": safe_endpoint(self.base_url), "model": self.model, "temperature": self.temperature,
                "api_key_env": self.api_key_env, "timeout_s": self.timeout_s, "max_retries": self.max_retries,
                "backoff_s": self.backoff_s, "max_backoff_s": self.max_backoff_s, "max_tokens": self.max_tokens,
                "max_calls": self.max_calls, "max_total_tokens": self.max_total_tokens,
                "max_seconds": self.max_seconds, "max_response_bytes": self.max_response_bytes}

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


class _Deadline:
    """The wall-clock limit of one HTTP try: at ``seconds`` after ``__enter__`` every socket it
    watches is shut down, which wakes a read blocked on a trickling server (its socket timeout
    restarts with every byte that arrives, so it alone cannot end the try)."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.expired = False
        self._sockets: list[socket.socket] = []
        self._lock = threading.Lock()
        self._timer = threading.Timer(seconds, self._expire)
        self._timer.daemon = True

    def __enter__(self) -> _Deadline:
        self._timer.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._timer.cancel()
        with self._lock:
            self._sockets.clear()

    def watch(self, sock: socket.socket | None) -> None:
        if sock is None:
            return
        with self._lock:
            if self.expired:
                _shutdown(sock)
            else:
                self._sockets.append(sock)

    def _expire(self) -> None:
        with self._lock:
            self.expired = True
            for sock in self._sockets:
                _shutdown(sock)


def _shutdown(sock: socket.socket) -> None:
    try:  # the plain socket's shutdown, also for TLS sockets: no TLS close-notify exchange
        socket.socket.shutdown(sock, socket.SHUT_RDWR)
    except OSError:  # already closed
        pass


_current = threading.local()  # .deadline: the deadline of the try this thread is making


class _WatchedHTTPConnection(http.client.HTTPConnection):
    """An HTTP connection whose socket the current try's deadline watches once connected."""

    def connect(self) -> None:
        super().connect()
        deadline = getattr(_current, "deadline", None)
        if deadline is not None:
            deadline.watch(self.sock)


class _WatchedHTTPSConnection(http.client.HTTPSConnection):
    def connect(self) -> None:
        super().connect()
        deadline = getattr(_current, "deadline", None)
        if deadline is not None:
            deadline.watch(self.sock)


class _WatchedHTTPHandler(urllib.request.HTTPHandler):
    def http_open(self, req: urllib.request.Request) -> http.client.HTTPResponse:
        return self.do_open(_WatchedHTTPConnection, req)


class _WatchedHTTPSHandler(urllib.request.HTTPSHandler):
    def https_open(self, req: urllib.request.Request) -> http.client.HTTPResponse:
        return self.do_open(_WatchedHTTPSConnection, req)


@dataclass(frozen=True)
class _Reply:
    """What one HTTP try got: the status, the body (at most the cap), whether it was cut off."""

    status: int
    body: bytes
    cut_off: bool
    content_type: str = ""
    retry_after: str | None = None


def _read_capped(resp: Any, cap: int) -> tuple[bytes, bool]:
    """At most ``cap`` bytes of the body of ``resp`` and whether there was more. A declared
    ``Content-Length`` above the cap is believed: nothing is read then."""
    declared = resp.headers.get("Content-Length") if resp.headers is not None else None
    try:
        if declared is not None and int(declared) > cap:
            return b"", True
    except ValueError:
        pass
    chunks: list[bytes] = []
    total = 0
    while total <= cap:
        chunk = resp.read(min(CHUNK_BYTES, cap + 1 - total))
        if not chunk:
            break
        chunks.append(chunk)
        total += len(chunk)
    data = b"".join(chunks)
    if len(data) > cap:
        return data[:cap], True
    missing = getattr(resp, "length", None)  # bytes of a declared Content-Length that never came
    if isinstance(missing, int) and missing > 0:
        raise http.client.IncompleteRead(data, missing)
    return data, False


def _preview(raw: bytes, limit: int = 200) -> str:
    """A short, one-line, readable excerpt of a body for a message; an HTML page by its title."""
    text = raw[:ERROR_BODY_BYTES].decode("utf-8", "replace")
    if re.match(r"\s*<(!doctype\s+html|html|head|body)\b", text, re.IGNORECASE):
        title = re.search(r"<title[^>]*>(.*?)</title>", text, re.IGNORECASE | re.DOTALL)
        what = f"titled {' '.join(title[1].split())[:100]!r}" if title else "without a title"
        return f"an HTML page {what}"
    return repr(" ".join(text.split())[:limit])


def _error_message(raw: bytes) -> str:
    """The message of an HTTP error body: ``error.message`` of a JSON error, else an excerpt."""
    try:
        d = json.loads(raw)
    except (ValueError, RecursionError):
        return _preview(raw)
    err = d.get("error") if isinstance(d, dict) else None
    msg = err.get("message") if isinstance(err, dict) else err if isinstance(err, str) else None
    return " ".join(msg.split())[:300] if isinstance(msg, str) else _preview(raw)


def _content_text(message: Any) -> str | None:
    """``message.content`` as text (a string, or a list of text parts as some servers send), or
    ``None`` when there is no text in it."""
    content = message.get("content") if isinstance(message, dict) else None
    if isinstance(content, str):
        return content
    if isinstance(content, list):
        parts = [p if isinstance(p, str) else p.get("text") if isinstance(p, dict) else None for p in content]
        if parts and all(isinstance(t, str) for t in parts):
            return "".join(t for t in parts if isinstance(t, str))
    return None


def _utf8(text: str) -> str:
    """``text`` with what UTF-8 cannot encode (lone surrogates) replaced by ``?``."""
    return text.encode("utf-8", "replace").decode("utf-8")


def _token_count(usage: Mapping[str, Any], key: str, notes: list[str]) -> int | None:
    """``usage[key]`` when it is a believable token count; else ``None`` (with a note when it was
    there but unusable)."""
    v = usage.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, float) and not v.is_integer()) \
            or not 0 <= v <= MAX_USAGE_TOKENS:
        notes.append(f"usage.{key} is {v!r:.40}, not a token count: estimated from characters")
        return None
    return int(v)


class OpenAICompatibleClient:
    """``ChatClient`` over HTTP. ``sleep`` is injectable so tests need not wait for backoff."""

    def __init__(self, config: LLMConfig, recorder: Recorder | None = None, budget: Budget | None = None,
                 environ: Mapping[str, str] | None = None, sleep: Callable[[float], None] = time.sleep) -> None:
        env = os.environ if environ is None else environ
        self.config = config
        self.model = config.model
        self._key = env.get(config.api_key_env, "")
        self.budget = budget or Budget(config.max_calls, config.max_total_tokens, config.max_seconds)
        self.recorder = recorder
        self._sleep = sleep
        url = config.base_url.rstrip("/")
        self._url = url if url.endswith("/chat/completions") else url + "/chat/completions"
        handlers: list[urllib.request.BaseHandler] = [_WatchedHTTPHandler(), _WatchedHTTPSHandler()]
        if is_loopback(self._url):  # a local server is never reached through a proxy
            handlers.append(urllib.request.ProxyHandler({}))
        self._opener = urllib.request.build_opener(*handlers)
        if recorder is not None:
            recorder.add_secret(self._key)  # scrubbed from every line written
            recorder.header(config.model, config.temperature, config.max_tokens, config.base_url,
                            config.max_calls, config.max_total_tokens, config.max_seconds, config.max_response_bytes)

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
        where = safe_endpoint(self._url)
        last: LLMError | None = None
        for attempt in range(self.config.max_retries + 1):
            self.budget.check(prompt_estimate)
            self.budget.charge_attempt()
            left = self.budget.seconds_left()
            limit = self.config.timeout_s if left is None else max(0.001, min(self.config.timeout_s, left))
            t = time.monotonic()
            wait: float | None = None
            try:
                reply = self._try(body, headers, limit)
            except LLMError as e:
                attempts.append({"status": e.kind, "s": round(time.monotonic() - t, 4)})
                last = e
            else:
                attempts.append({"status": reply.status, "s": round(time.monotonic() - t, 4)})
                if 200 <= reply.status < 300:
                    self.budget.charge_seconds(time.monotonic() - t)
                    return self._parse(reply, req, attempt + 1)
                detail = _error_message(reply.body)
                if self._key:  # a server that echoes the request must not leak the key into logs
                    detail = detail.replace(self._key, "***REDACTED***")
                last = LLMError(f"HTTP {reply.status} from {where}: {detail}", "http", reply.status)
                if reply.status != 429 and reply.status < 500:
                    self.budget.charge_seconds(time.monotonic() - t)
                    raise last from None
                wait = _retry_after(reply.retry_after)
            self.budget.charge_seconds(time.monotonic() - t)
            if attempt < self.config.max_retries:
                backoff = self.config.backoff_s * (2 ** attempt)
                delay = min(self.config.max_backoff_s, wait if wait is not None else backoff)
                attempts[-1]["wait_s"] = round(delay, 3)
                left = self.budget.seconds_left()
                if left is not None and delay >= left:
                    raise BudgetExhausted(f"LLM time budget spent ({self.budget.seconds:.1f} s of "
                                          f"{self.budget.max_seconds:g} s; the next try would wait {delay:g} s); "
                                          f"last error: {last}")
                self._sleep(delay)
                self.budget.charge_seconds(delay)
        assert last is not None
        raise LLMError(f"{last} (gave up after {self.config.max_retries + 1} tries)", last.kind, last.status)

    def _try(self, body: bytes, headers: Mapping[str, str], limit: float) -> _Reply:
        """One HTTP try under a deadline of ``limit`` seconds; transport failures are ``LLMError``s
        of kind ``timeout`` or ``connection``, HTTP errors come back as replies."""
        where = safe_endpoint(self._url)
        http_req = urllib.request.Request(self._url, data=body, headers=dict(headers), method="POST")
        with _Deadline(limit) as deadline:
            _current.deadline = deadline
            try:
                try:
                    with self._opener.open(http_req, timeout=limit) as r:
                        data, cut = _read_capped(r, self.config.max_response_bytes)
                        reply = _Reply(r.status, data, cut, r.headers.get("Content-Type", ""))
                except urllib.error.HTTPError as e:
                    try:
                        data, _ = _read_capped(e, ERROR_BODY_BYTES)
                    finally:
                        e.close()
                    hdrs = e.headers
                    reply = _Reply(e.code, data, False, hdrs.get("Content-Type", "") if hdrs else "",
                                   hdrs.get("Retry-After") if hdrs else None)
            except (OSError, http.client.HTTPException) as e:  # URLError is an OSError
                if deadline.expired or isinstance(e, TimeoutError) or \
                        isinstance(getattr(e, "reason", None), TimeoutError):
                    raise LLMError(f"no complete answer from {where} within {limit:g} s", "timeout") from None
                reason = getattr(e, "reason", None) or e
                raise LLMError(f"connection to {where} failed: {type(reason).__name__}: {reason}",
                               "connection") from None
            finally:
                _current.deadline = None
            if deadline.expired and not reply.cut_off:  # the body may have ended only because the socket was shut
                raise LLMError(f"no complete answer from {where} within {limit:g} s", "timeout")
        return reply

    def _parse(self, reply: _Reply, req: ChatRequest, attempts: int) -> ChatResponse:
        """The answer of a 2xx reply, every field checked (see the module docstring)."""
        where = safe_endpoint(self._url)
        prompt_estimate = estimate_tokens("".join(m.content for m in req.messages))
        if reply.cut_off:
            cap = self.config.max_response_bytes
            usage = Usage(prompt_estimate, cap // 4, True)  # what was sent, roughly
            self.budget.charge_usage(usage)
            return ChatResponse("", usage, attempts=attempts,
                                cut_off=f"the response from {where} is larger than max_response_bytes ({cap} "
                                        f"bytes): cut off there and not read further")
        try:
            d = json.loads(reply.body)
        except RecursionError:
            raise LLMError(f"{where} sent JSON nested too deeply to decode ({len(reply.body)} bytes)",
                           "bad_response") from None
        except ValueError:
            raise LLMError(f"{where} sent no JSON but {_preview(reply.body)} ({len(reply.body)} bytes, "
                           f"Content-Type {reply.content_type or 'none'!r})", "bad_response") from None
        choices = d.get("choices") if isinstance(d, dict) else None
        if not isinstance(choices, list) or not choices or not isinstance(choices[0], dict):
            raise LLMError(f"{where} sent no chat-completions answer (no choices[0]): {_preview(reply.body)}",
                           "bad_response")
        choice = choices[0]
        text = _content_text(choice.get("message"))
        finish = choice.get("finish_reason")
        if text is None:
            msg = choice.get("message")
            content = msg.get("content", "missing") if isinstance(msg, dict) else "missing"
            what = "missing" if content == "missing" else f"a {type(content).__name__}"
            refusal = msg.get("refusal") if isinstance(msg, dict) else None
            extra = f"; refusal: {' '.join(refusal.split())[:200]!r}" if isinstance(refusal, str) else ""
            raise LLMError(f"{where} sent an answer whose choices[0].message.content is {what}, not text "
                           f"(finish_reason {finish!r:.40}){extra}", "bad_response")
        notes: list[str] = []
        if finish is not None and not isinstance(finish, str):
            notes.append(f"finish_reason is {finish!r:.40}, not a string: ignored")
            finish = None
        clean = _utf8(text)
        if clean != text:  # JSON may escape lone surrogates, which no UTF-8 file can hold
            notes.append("the answer holds characters that are not valid Unicode: replaced by '?'")
            text = clean
        u = d.get("usage")
        prompt = completion = None
        if isinstance(u, dict):
            prompt, completion = _token_count(u, "prompt_tokens", notes), _token_count(u, "completion_tokens", notes)
        elif u is not None:
            notes.append(f"usage is a {type(u).__name__}, not an object: estimated from characters")
        if prompt is not None and completion is not None:
            usage = Usage(prompt, completion)
        else:
            usage = Usage(prompt_estimate if prompt is None else prompt,
                          estimate_tokens(text) if completion is None else completion, True)
        self.budget.charge_usage(usage)
        model = d.get("model")
        return ChatResponse(text, usage, _utf8(model)[:200] if isinstance(model, str) else "",
                            _utf8(finish or "")[:100], attempts, notes=tuple(notes))
