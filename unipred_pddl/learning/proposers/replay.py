"""``replay``: the LLM proposer answered from a recorded transcript, with no network.

A run of the ``llm`` proposer records every call in ``<run>/llm_calls.jsonl``. Replaying it with the
same data, seed and proposer options asks the same questions in the same order and gets the
recorded answers (looked up by the hash of the request content), so it proposes the same
hypotheses and, with deterministic training, learns the same model. A question the recording does
not hold stops with a ``ReplayMiss`` naming it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from unipred_pddl.llm import TRANSCRIPT_NAME, Recorder, ReplayClient

from .llm import LLMProposer, _partial, split_options


class ReplayProposer(LLMProposer):
    name = "replay"

    def metrics(self) -> dict[str, Any]:
        """The LLM proposer's metrics, naming the transcript replayed (``llm_replay_of``)."""
        return {**super().metrics(), "llm_replay_of": str(getattr(self.client, "path", ""))}


def transcript_path(path: Path | str) -> Path:
    """A transcript file, or the run folder (or its invention checkpoint folder) holding one."""
    p = Path(path)
    if p.is_dir():
        for cand in (p / TRANSCRIPT_NAME, *sorted(p.rglob(TRANSCRIPT_NAME))):
            if cand.is_file():
                return cand
        raise FileNotFoundError(f"{p}: no {TRANSCRIPT_NAME} in this folder (was the run made with --proposer llm?)")
    return p


def make_proposer(options: Mapping[str, Any] | None = None) -> ReplayProposer:
    """Options: ``transcript`` (a transcript file or a recorded run folder; required), the
    ``LLMProposerConfig`` fields of the recorded run, ``log_dir`` (where the replayed run logs),
    ``partial_pddl``. Endpoint options are accepted and ignored (there is no network)."""
    client_opts, cfg, rest = split_options(options or {})
    if not rest.get("transcript"):
        raise ValueError("the replay proposer needs transcript: the llm_calls.jsonl of a recorded run "
                         "(or the run folder)")
    path = transcript_path(rest["transcript"])
    log_dir = Path(rest["log_dir"]) if rest.get("log_dir") else None
    recorder = Recorder(log_dir / TRANSCRIPT_NAME) if log_dir is not None and \
        (log_dir / TRANSCRIPT_NAME).resolve() != path.resolve() else None
    client = ReplayClient(path, client_opts.get("model"), client_opts.get("temperature"), recorder=recorder)
    return ReplayProposer(client, cfg, _partial(rest.get("partial_pddl")), (), log_dir)
