"""The chat-client protocol, its request/response types, errors and the per-run budget.

A client turns a list of chat messages into one answer text. Backends: ``OpenAICompatibleClient``
(any ``/chat/completions`` endpoint, standard library only) and ``ReplayClient`` (answers from a
recorded run, no network). Everything here is plain data so that a request can be hashed and
recorded, and a recorded run can be replayed exactly.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from ..errors import InputError, UnipredError


@dataclass(frozen=True, slots=True)
class ChatMessage:
    role: str  # "system" | "user" | "assistant"
    content: str

    def to_json(self) -> dict[str, str]:
        return {"role": self.role, "content": self.content}


@dataclass(frozen=True, slots=True)
class ChatRequest:
    """What is sent (minus transport details): the replay key is the hash of exactly this."""

    model: str
    messages: tuple[ChatMessage, ...]
    temperature: float = 0.2
    max_tokens: int | None = None

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {"model": self.model, "messages": [m.to_json() for m in self.messages],
                             "temperature": self.temperature}
        if self.max_tokens is not None:
            d["max_tokens"] = self.max_tokens
        return d

    @property
    def digest(self) -> str:
        """sha256 of the canonical JSON of the request content (model, messages, sampling)."""
        text = json.dumps(self.to_json(), sort_keys=True, separators=(",", ":"), ensure_ascii=False)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def prompt_chars(self) -> int:
        return sum(len(m.content) for m in self.messages)


@dataclass(frozen=True, slots=True)
class Usage:
    prompt_tokens: int = 0
    completion_tokens: int = 0
    estimated: bool = False  # True when the server sent no usage and we counted characters

    @property
    def total_tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens

    def to_json(self) -> dict[str, Any]:
        return {"prompt_tokens": self.prompt_tokens, "completion_tokens": self.completion_tokens,
                "estimated": self.estimated}

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> Usage:
        return Usage(int(d.get("prompt_tokens", 0)), int(d.get("completion_tokens", 0)),
                     bool(d.get("estimated", False)))


@dataclass(frozen=True, slots=True)
class ChatResponse:
    """One answer. ``cut_off`` is set (to the reason) when the server sent more than the client's
    ``max_response_bytes``: the body was not read to its end, ``text`` is empty and the answer counts
    as a bad one. ``notes`` are remarks on fields of the response that were unusable and replaced
    (a usage count that is not an integer, a finish reason that is not a string)."""

    text: str
    usage: Usage = Usage()
    model: str = ""
    finish_reason: str = ""  # "length" means the answer was cut off (truncated output)
    attempts: int = 1
    cut_off: str = ""
    notes: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {"text": self.text, "usage": self.usage.to_json(), "model": self.model,
                             "finish_reason": self.finish_reason, "attempts": self.attempts}
        if self.cut_off:  # written only when set: transcripts of earlier versions read the same
            d["cut_off"] = self.cut_off
        if self.notes:
            d["notes"] = list(self.notes)
        return d

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> ChatResponse:
        return ChatResponse(str(d.get("text", "")), Usage.from_json(d.get("usage", {})), str(d.get("model", "")),
                            str(d.get("finish_reason", "")), int(d.get("attempts", 1)), str(d.get("cut_off", "")),
                            tuple(str(n) for n in d.get("notes", ())))


def estimate_tokens(text: str) -> int:
    """A rough count for servers that report no usage: about four characters per token."""
    return max(1, math.ceil(len(text) / 4)) if text else 0


class LLMError(UnipredError, RuntimeError):
    """A chat call that gave no answer (after retries). ``kind`` says why: ``timeout``, ``http``,
    ``connection``, ``bad_response`` (a body that is no chat-completions answer), ``budget``,
    ``replay_miss``."""

    kind = "error"

    def __init__(self, message: str, kind: str | None = None, status: int | None = None) -> None:
        super().__init__(message)
        if kind is not None:
            self.kind = kind
        self.status = status


class BudgetExhausted(LLMError):
    """The run's call, token or time budget is spent (a limit the run was given, not an error in it)."""

    kind = "budget"


class ReplayMiss(LLMError, InputError):
    """A replayed run asked for an answer its transcript does not hold: the transcript does not
    match the run (another domain, data or code version), which is bad input."""

    kind = "replay_miss"


@dataclass
class Budget:
    """Per-run limits: HTTP attempts (every try counts, retries included), tokens and seconds.

    ``None`` means unlimited. ``check`` raises ``BudgetExhausted`` before a request that would go
    over; ``charge_*`` book what a request used. ``seconds`` is the wall-clock time spent in HTTP
    tries and in the waits between them (backoff), so a slow or dead server ends the run's LLM use
    after ``max_seconds`` whatever the per-try timeout and retry count are.
    """

    max_calls: int | None = None
    max_tokens: int | None = None
    max_seconds: float | None = None
    calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    estimated_tokens: bool = False
    answers: int = 0  # calls that returned an answer
    seconds: float = 0.0

    @property
    def tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens

    def seconds_left(self) -> float | None:
        return None if self.max_seconds is None else max(0.0, self.max_seconds - self.seconds)

    def check(self, prompt_estimate: int = 0) -> None:
        if self.max_calls is not None and self.calls >= self.max_calls:
            raise BudgetExhausted(f"LLM call budget spent ({self.calls} of {self.max_calls} calls)")
        if self.max_tokens is not None and self.tokens + prompt_estimate > self.max_tokens:
            raise BudgetExhausted(f"LLM token budget spent ({self.tokens} used + about {prompt_estimate} for "
                                  f"the next prompt > {self.max_tokens})")
        if self.max_seconds is not None and self.seconds >= self.max_seconds:
            raise BudgetExhausted(f"LLM time budget spent ({self.seconds:.1f} s of {self.max_seconds:g} s)")

    def charge_attempt(self) -> None:
        self.calls += 1

    def charge_seconds(self, seconds: float) -> None:
        self.seconds += max(0.0, seconds)

    def charge_usage(self, usage: Usage) -> None:
        self.prompt_tokens += usage.prompt_tokens
        self.completion_tokens += usage.completion_tokens
        self.estimated_tokens |= usage.estimated
        self.answers += 1

    def to_json(self) -> dict[str, Any]:
        return {"llm_calls": self.calls, "llm_answers": self.answers, "llm_prompt_tokens": self.prompt_tokens,
                "llm_completion_tokens": self.completion_tokens, "llm_tokens": self.tokens,
                "llm_tokens_estimated": self.estimated_tokens, "llm_max_calls": self.max_calls,
                "llm_max_tokens": self.max_tokens, "llm_seconds": round(self.seconds, 3),
                "llm_max_seconds": self.max_seconds}


@runtime_checkable
class ChatClient(Protocol):
    """Turns messages into one answer; raises ``LLMError`` when there is none."""

    model: str
    budget: Budget

    def complete(self, messages: Sequence[ChatMessage]) -> ChatResponse: ...
