"""Recording every chat call of a run as JSONL, and replaying a recording with no network.

The file starts with one ``header`` line (model, sampling, endpoint without credentials), then one
``call`` line per logical call: the request (messages, model, temperature), its content hash, the
outcome (the answer with usage, or the error that ended the call) and the HTTP attempts it took.
Credentials never reach the file: headers are not recorded, the endpoint is stored without user
info and query string, and every line is scrubbed of the key's text as a last guard.

``ReplayClient`` answers a request by its content hash (repeats of the same request replay in
recorded order) and raises the recorded error where the run got one, so a replayed run takes the
same path as the recorded one. A request that was never recorded is a ``ReplayMiss`` naming it.

An answer is recorded as received, which is at most the client's ``max_response_bytes``: a larger
body was never read, and its row says so (``response.cut_off``, with an empty text), so a replay
meets the same bad answer. Rows of earlier versions, without ``cut_off``, ``notes`` or the
header's time and size limits, read with those fields empty.
"""

from __future__ import annotations

import json
import threading
import time
import urllib.parse
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import InputError
from .client import (
    Budget,
    BudgetExhausted,
    ChatMessage,
    ChatRequest,
    ChatResponse,
    LLMError,
    ReplayMiss,
)

REDACTED = "***REDACTED***"


class TranscriptError(InputError, ValueError):
    """A transcript line that is not what a recorder writes (a damaged or hand-edited file)."""

FORMAT = "unipred-llm-transcript/1"


def safe_endpoint(url: str) -> str:
    """The URL without user info, query and fragment (where some providers put keys)."""
    p = urllib.parse.urlsplit(url)
    host = p.hostname or ""
    if p.port:
        host = f"{host}:{p.port}"
    return urllib.parse.urlunsplit((p.scheme, host, p.path, "", ""))


class Recorder:
    """Appends call records to ``path`` (thread-safe; the file is flushed after every line)."""

    def __init__(self, path: Path | str, secrets: Sequence[str] = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._secrets = [s for s in secrets if s]
        self._lock = threading.Lock()
        self._seq = 0

    def add_secret(self, secret: str) -> None:
        if secret:
            self._secrets.append(secret)

    def _write(self, row: Mapping[str, Any]) -> None:
        line = json.dumps(row, sort_keys=True, ensure_ascii=False)
        for s in self._secrets:
            line = line.replace(s, REDACTED)
            line = line.replace(json.dumps(s)[1:-1], REDACTED)
        with self._lock, self.path.open("a", encoding="utf-8") as f:
            f.write(line + "\n")

    def header(self, model: str, temperature: float, max_tokens: int | None, endpoint: str,
               max_calls: int | None, max_total_tokens: int | None, max_seconds: float | None = None,
               max_response_bytes: int | None = None) -> None:
        self._write({"type": "header", "format": FORMAT, "model": model, "temperature": temperature,
                     "max_tokens": max_tokens, "endpoint": safe_endpoint(endpoint), "max_calls": max_calls,
                     "max_total_tokens": max_total_tokens, "max_seconds": max_seconds,
                     "max_response_bytes": max_response_bytes, "time": time.time()})

    def call(self, request: ChatRequest, response: ChatResponse | None, error: LLMError | None,
             attempts: Sequence[Mapping[str, Any]], elapsed_s: float) -> None:
        self._seq += 1
        row: dict[str, Any] = {"type": "call", "seq": self._seq, "digest": request.digest,
                               "request": request.to_json(), "ok": response is not None,
                               "attempts": list(attempts), "elapsed_s": round(elapsed_s, 4)}
        if response is not None:
            row["response"] = response.to_json()
        if error is not None:
            row["error"] = {"kind": error.kind, "message": str(error), "status": error.status}
        self._write(row)


def read_transcript(path: Path | str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The header and call rows of a transcript; a clear ``ValueError`` for a damaged file."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no LLM transcript here (a recorded run writes llm_calls.jsonl)")
    header: dict[str, Any] = {}
    calls: list[dict[str, Any]] = []
    for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            raise TranscriptError(f"{p}:{i}: not a JSON line ({e.msg})") from None
        except RecursionError:
            raise TranscriptError(f"{p}:{i}: JSON nested too deeply to be a transcript line") from None
        if not isinstance(row, dict):
            raise TranscriptError(f"{p}:{i}: not a transcript row (a JSON {type(row).__name__})")
        if row.get("type") == "call" and not isinstance(row.get("digest"), str):
            raise TranscriptError(f"{p}:{i}: a call row without its request digest")
        if row.get("type") == "header" and not header:
            header = row
        elif row.get("type") == "call":
            calls.append(row)
    return header, calls


class ReplayClient:
    """A ``ChatClient`` that answers from a transcript, keyed by request content hash."""

    def __init__(self, path: Path | str, model: str | None = None, temperature: float | None = None,
                 max_tokens: int | None = None, recorder: Recorder | None = None) -> None:
        self.path = Path(path)
        header, calls = read_transcript(self.path)
        self.model = model if model is not None else str(header.get("model", ""))
        self.temperature = temperature if temperature is not None else float(header.get("temperature", 0.2))
        self.max_tokens = max_tokens if max_tokens is not None else header.get("max_tokens")
        self.budget = Budget(header.get("max_calls"), header.get("max_total_tokens"), header.get("max_seconds"))
        self._queue: dict[str, deque[dict[str, Any]]] = {}
        for row in calls:
            self._queue.setdefault(row["digest"], deque()).append(row)
        self._recorded = {d: len(q) for d, q in self._queue.items()}
        self._recorder = recorder
        if recorder is not None:
            recorder.header(self.model, self.temperature, self.max_tokens, f"replay:{self.path.name}",
                            self.budget.max_calls, self.budget.max_tokens, self.budget.max_seconds,
                            header.get("max_response_bytes"))

    def request(self, messages: Sequence[ChatMessage]) -> ChatRequest:
        return ChatRequest(self.model, tuple(messages), self.temperature, self.max_tokens)

    def complete(self, messages: Sequence[ChatMessage]) -> ChatResponse:
        req = self.request(messages)
        q = self._queue.get(req.digest)
        if not q:
            last_user = next((m.content for m in reversed(req.messages) if m.role == "user"), "")
            seen = self._recorded.get(req.digest, 0)
            why = (f"it was recorded {seen} time(s) and is asked again" if seen else "it was never recorded")
            raise ReplayMiss(f"{self.path}: no recorded answer for request {req.digest[:12]} ({why}); "
                             f"its last user message starts {last_user[:80]!r}. Replay needs the same data, "
                             f"seed and proposer options as the recorded run.")
        row = q.popleft()
        attempts = row.get("attempts", [])
        for a in attempts:  # every HTTP try of the recorded call (none for a budget refusal)
            self.budget.charge_attempt()
            if isinstance(a, dict):
                self.budget.charge_seconds(_number(a.get("s")) + _number(a.get("wait_s")))
        if row.get("ok"):
            resp = _response(row, self.path)
            self.budget.charge_usage(resp.usage)
            if self._recorder is not None:
                self._recorder.call(req, resp, None, attempts, 0.0)
            return resp
        err = row.get("error", {})
        kind = str(err.get("kind", "error"))
        cls = BudgetExhausted if kind == "budget" else LLMError
        exc = cls(str(err.get("message", "recorded error")), kind, err.get("status"))
        if self._recorder is not None:
            self._recorder.call(req, None, exc, attempts, 0.0)
        raise exc


class CachingClient:
    """Answers a request from an earlier transcript when it holds one (a resumed run asks the same
    questions again), else asks ``inner``. Errors are never cached: they are asked again."""

    def __init__(self, inner: Any, transcript: Path | str) -> None:
        self.inner = inner
        self.model = inner.model
        self.budget: Budget = inner.budget
        self.path = Path(transcript)
        _, calls = read_transcript(transcript)
        self._queue: dict[str, deque[dict[str, Any]]] = {}
        for row in calls:
            if row.get("ok"):
                self._queue.setdefault(row["digest"], deque()).append(row)
        self.hits = 0

    def complete(self, messages: Sequence[ChatMessage]) -> ChatResponse:
        req: ChatRequest = self.inner.request(messages)
        q = self._queue.get(req.digest)
        if q:
            self.hits += 1
            return _response(q.popleft(), self.path)
        return self.inner.complete(messages)


def _number(x: Any) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else 0.0


def _response(row: Mapping[str, Any], path: Path) -> ChatResponse:
    """The recorded answer of a call row; a ``TranscriptError`` naming the row when it is damaged."""
    try:
        return ChatResponse.from_json(row["response"])
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise TranscriptError(f"{path}: call {row.get('seq')} holds no readable answer "
                              f"({type(e).__name__}: {e})") from None
