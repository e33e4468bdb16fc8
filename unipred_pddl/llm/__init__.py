"""Chat clients for LLM proposers: the protocol, an OpenAI-compatible HTTP backend (standard
library only), JSONL recording of every call and a replay backend that needs no network.

Public API::

    ChatMessage(role, content); ChatRequest; ChatResponse(text, usage, ...); Usage; Budget
    ChatClient (protocol: .model, .budget, .complete(messages) -> ChatResponse)
    LLMConfig(base_url, model, temperature=0.2, api_key_env="OPENAI_API_KEY", timeout_s, max_seconds,
              max_response_bytes, ...); LLMConfig.from_env() -> LLMConfig | None
    OpenAICompatibleClient(config, recorder=None)
    Recorder(path); ReplayClient(path); CachingClient(inner, transcript); read_transcript(path)
    LLMError (.kind), BudgetExhausted, ReplayMiss, LLMConfigError, TranscriptError

Importing this package needs only the standard library.
"""

from .client import (
    Budget,
    BudgetExhausted,
    ChatClient,
    ChatMessage,
    ChatRequest,
    ChatResponse,
    LLMError,
    ReplayMiss,
    Usage,
    estimate_tokens,
)
from .http_client import LLMConfig, LLMConfigError, OpenAICompatibleClient, is_loopback
from .record import CachingClient, Recorder, ReplayClient, TranscriptError, read_transcript, safe_endpoint

TRANSCRIPT_NAME = "llm_calls.jsonl"

__all__ = [
    "TRANSCRIPT_NAME", "Budget", "BudgetExhausted", "CachingClient", "ChatClient", "ChatMessage", "ChatRequest",
    "ChatResponse",
    "LLMConfig", "LLMConfigError", "LLMError", "OpenAICompatibleClient", "Recorder", "ReplayClient", "ReplayMiss",
    "TranscriptError", "Usage",
    "estimate_tokens", "is_loopback", "read_transcript", "safe_endpoint",
]
