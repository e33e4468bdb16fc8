"""The LLM-in-the-loop proposer (the paper's "Unified FM-Bilevel Learning Framework").

1. **Completion**: the LLM completes the partial domain; the new predicates with their add /
   delete effects become the seed hypotheses (``no_completion``: the LLM is asked for predicates
   with effect patterns directly — a cold start).
2. **Refinement**, per seed predicate: the LLM sees the patterns tried for it with their scores
   (``no_feedback``: without scores) and proposes new patterns; the invention loop trains them and
   the next query sees the results. A predicate is finished once one of its patterns is accepted
   or after ``queries_per_predicate`` queries; the proposer stops when ``target_accepted``
   predicates are accepted, ``max_iterations`` refinement queries were made, or the LLM budget is
   spent (``single_shot``: no refinement at all).

A bad answer (no PDDL, truncated beyond repair, wrong arities, unknown types, changed actions, a
body over the client's size cap, text the readers refuse) is logged with its reason and the loop
goes on; an LLM error (timeout after retries, HTTP errors, a body that is no chat-completions
answer) is logged too, and ``max_consecutive_errors`` of them in a row end the proposer (a dead
endpoint is not asked for the rest of the run). Nothing trained is ever lost: the history and the
accepted pool belong to the invention loop, the proposer only adds proposals. The one error that
ends the loop is a replay's ``ReplayMiss`` (a question the recorded run never asked): past it the
run is no longer a replay.

Everything the proposer does is written to ``<log_dir>/llm_log.jsonl`` (one line per query: the
kind, the predicate, the outcome, the reason of a rejection, the proposed hypotheses).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from unipred_pddl.data import Dataset, Trajectory
from unipred_pddl.errors import UnipredError
from unipred_pddl.llm import BudgetExhausted, ChatClient, ChatMessage, ChatResponse, LLMError, ReplayMiss
from unipred_pddl.llm.prompts import (
    Demo,
    PromptDomain,
    TriedPattern,
    cold_start_messages,
    completion_messages,
    refinement_messages,
)
from unipred_pddl.logic import Domain, PredicateKind

from ..effects import EffectHypothesis
from .base import History, ProposerContext
from .pddl_extract import NamedHypothesis, ParseResult, parse_completion, parse_patterns, render_pattern


@dataclass(frozen=True)
class LLMProposerConfig:
    no_completion: bool = False  # ablation "w/o PDDL completion": cold start
    no_feedback: bool = False  # ablation "w/o loss feedback": history without scores
    single_shot: bool = False  # ablation "w/o unified bilevel learning": completion only
    no_semantics: bool = False  # ablation "w/o Semantic": neutral action / predicate names
    demos: int = 3  # demonstrations shown in a prompt
    demo_max_steps: int = 40  # steps of a demonstration shown at most
    patterns_per_query: int = 4  # effect patterns asked for per refinement query
    queries_per_predicate: int = 3  # refinement queries per seed predicate
    target_accepted: int = 0  # stop once this many predicates are accepted (0: no target)
    max_iterations: int = 12  # refinement (and cold-start) queries in all
    completion_attempts: int = 2  # completion queries before giving up on the warm start
    accept_score: float = 70.0  # the score of the acceptance threshold (for the prompt's wording)
    max_consecutive_errors: int = 3  # LLM calls in a row that failed (after retries) ending the proposer (0: never)

    def to_json(self) -> dict[str, Any]:
        from ..config_io import config_to_json

        out: dict[str, Any] = config_to_json(self)
        return out


def prompt_domain(context: ProposerContext, partial: Domain | None = None,
                  no_semantics: bool = False) -> PromptDomain:
    """The partial domain as shown: types, given predicates and controllers of the context (the
    partial PDDL file, when given, supplies its parameter names and its domain name)."""
    ops = {o.name: o for o in partial.operators} if partial is not None else {}
    actions = []
    for c in context.controllers:
        op = ops.get(c.name)
        names = tuple(v.name for v in op.parameters) if op is not None and len(op.parameters) == len(c.arg_types) \
            else tuple(c.arg_names)
        actions.append((c.name, names, tuple(c.arg_types)))
    preds = []
    for p in context.given_predicates:
        kind = p.kind.value if p.kind in (PredicateKind.GOAL, PredicateKind.STATIC) else "given"
        preds.append((p.name, tuple(v.name for v in p.parameters), tuple(v.types[0] for v in p.parameters), kind))
    types = [(t.name, t.parents[0] if t.parents else "object") for t in context.types if t.name != "object"]
    name = partial.name if partial is not None else (context.domain or "domain")
    return PromptDomain.build(name, types, actions, preds, no_semantics)


def prompt_domain_of_partial(partial: Domain, no_semantics: bool = False) -> PromptDomain:
    """The shown domain straight from a partial PDDL domain (types, given predicates, actions)."""
    actions = [(o.name, tuple(v.name for v in o.parameters), tuple(v.types[0] for v in o.parameters))
               for o in partial.operators]
    preds = [(p.name, tuple(v.name for v in p.parameters), tuple(v.types[0] for v in p.parameters), "given")
             for p in partial.predicates]
    types = [(t.name, t.parents[0] if t.parents else "object") for t in partial.types if t.name != "object"]
    return PromptDomain.build(partial.name, types, actions, preds, no_semantics)


def demos_from_dataset(dataset: Dataset, k: int = 3, max_steps: int = 40) -> list[Demo]:
    return demos_from_trajectories(dataset.trajectories, k, max_steps)


def demos_from_trajectories(trajectories: Sequence[Trajectory], k: int = 3, max_steps: int = 40) -> list[Demo]:
    """``k`` demonstrations that together use the most controllers (ties: shorter, then earlier)."""
    trajectories = list(trajectories)
    cands = []
    for i, tr in enumerate(trajectories):
        if len(tr.actions) == 0:
            continue
        cands.append((i, {a.controller for a in tr.actions}, tr))
    chosen: list[int] = []
    covered: set[str] = set()
    shown: set[tuple] = set()
    while cands and len(chosen) < k:
        fresh = [c for c in cands if _skeleton(c[2]) not in shown] or cands  # no repeated sequences
        best = max(fresh, key=lambda c: (len(c[1] - covered), -len(c[2].actions) if len(c[1] - covered) else 0,
                                         -c[0]))
        chosen.append(best[0])
        covered |= best[1]
        shown.add(_skeleton(best[2]))
        cands.remove(best)
    out = []
    for i in sorted(chosen):
        tr = trajectories[i]
        steps = tuple((a.controller, tuple(a.objects)) for a in tr.actions[:max_steps])
        out.append(Demo(tuple(tuple(g) for g in tr.goal), steps))
    return out


def _skeleton(tr: Trajectory) -> tuple:
    return tuple((a.controller, tuple(a.objects)) for a in tr.actions)


@dataclass
class _Family:
    """One seed predicate and everything proposed for it."""

    name: str
    seed: EffectHypothesis
    keys: list[str] = field(default_factory=list)
    queries: int = 0
    done: bool = False


class LLMProposer:
    """``Proposer`` backed by a ``ChatClient`` (HTTP, replay, or a caching wrapper)."""

    name = "llm"

    def __init__(self, client: ChatClient, config: LLMProposerConfig = LLMProposerConfig(),
                 partial_domain: Domain | None = None, demos: Sequence[Demo] = (),
                 log_dir: Path | str | None = None) -> None:
        self.client = client
        self.config = config
        self.partial = partial_domain
        self.demos = list(demos)
        self.log_path = Path(log_dir) / "llm_log.jsonl" if log_dir is not None else None
        self.events: list[dict[str, Any]] = []
        self._dom: PromptDomain | None = None
        self._families: list[_Family] = []
        self._names: dict[str, str] = {}  # hypothesis key -> predicate name given by the model
        self._seeded = False
        self._completion_tries = 0
        self._iterations = 0
        self._cold_failures = 0
        self._errors_in_a_row = 0
        self._exhausted = False
        self._stopped = ""
        self._proposed: set[str] = set()

    # -- public ---------------------------------------------------------------------------------
    @property
    def stop_reason(self) -> str:
        return self._stopped

    def predicate_name(self, h: EffectHypothesis) -> str | None:
        """The name the model gave this hypothesis (shown names map back only for actions)."""
        return self._names.get(h.key)

    def metrics(self) -> dict[str, Any]:
        bad = [e for e in self.events if e.get("outcome") == "bad_answer"]
        errs = [e for e in self.events if e.get("outcome") == "llm_error"]
        queries = sum(1 for e in self.events if e.get("kind") != "stop")
        return {"llm_proposer": self.name, **self.client.budget.to_json(), "llm_queries": queries,
                "llm_bad_answers": len(bad), "llm_errors": len(errs), "llm_seed_predicates": len(self._families),
                "llm_stop_reason": self._stopped, "llm_first_error": errs[0].get("reason") if errs else None,
                "llm_first_bad_answer": bad[0].get("reason") if bad else None}

    def propose(self, context: ProposerContext, history: History) -> list[EffectHypothesis]:
        if self._dom is None:
            self._dom = prompt_domain(context, self.partial, self.config.no_semantics)
            if not self.demos and context.trajectories:
                self.demos = demos_from_trajectories(context.trajectories, self.config.demos,
                                                     self.config.demo_max_steps)
        if self._exhausted or self._stopped:
            return []
        accepted_keys = {e.hypothesis.key for e in history.accepted}
        for f in self._families:
            if any(k in accepted_keys for k in f.keys):
                f.done = True
        target = self.config.target_accepted
        if target and len(history.accepted) >= target:
            return self._stop(f"target of {target} accepted predicates reached")
        if not self._seeded:
            seeds = self._seed(history)
            if seeds:
                return seeds
            if self._exhausted:
                return []
        if self.config.single_shot:
            return self._stop("single shot: completion only")
        while self._iterations < self.config.max_iterations and not self._exhausted:
            fam = self._next_family()
            if fam is None:
                if self._families:
                    return self._stop("every predicate is accepted or out of queries")
                fresh = self._cold_start(history)
                if not fresh and self._cold_failures >= self.config.completion_attempts:
                    return self._stop("the cold start gave no usable predicate")
            else:
                fresh = self._refine(fam, history)
            if fresh:
                return fresh
        if self._exhausted:
            return []
        return self._stop(f"iteration cap of {self.config.max_iterations} queries reached")

    # -- phases ---------------------------------------------------------------------------------
    def _seed(self, history: History) -> list[EffectHypothesis]:
        assert self._dom is not None
        if self.config.no_completion:
            self._seeded = True
            return self._cold_start(history)
        while self._completion_tries < self.config.completion_attempts and not self._exhausted:
            self._completion_tries += 1
            msgs = completion_messages(self._dom, self.demos)
            res = self._ask("completion", msgs, None, lambda text: parse_completion(text, self._dom, "llm:seed"))
            if res is None:
                continue
            fresh = self._register(res.hypotheses, history, None)
            if res.hypotheses:
                self._seeded = True
                if res.pddl is not None and self.log_path is not None:
                    (self.log_path.parent / "completion.pddl").write_text(res.pddl)
                return fresh
        self._seeded = True  # no usable completion: refinement starts cold
        return []

    def _cold_start(self, history: History) -> list[EffectHypothesis]:
        assert self._dom is not None
        self._iterations += 1
        tried = self._tried(history, None)
        msgs = cold_start_messages(self._dom, self.demos, tried, self.config.patterns_per_query,
                                   not self.config.no_feedback, self.config.accept_score)
        res = self._ask("cold_start", msgs, None,
                        lambda text: parse_patterns(text, self._dom, f"llm:cold:{self._iterations}"))
        fresh = self._register(res.hypotheses, history, None) if res is not None else []
        self._cold_failures = 0 if fresh else self._cold_failures + 1
        return fresh

    def _refine(self, fam: _Family, history: History) -> list[EffectHypothesis]:
        assert self._dom is not None
        self._iterations += 1
        fam.queries += 1
        tried = self._tried(history, fam)
        acc = [render_pattern(self._names.get(e.hypothesis.key, e.name or "p"), e.hypothesis, self._dom)
               for e in history.accepted]
        msgs = refinement_messages(self._dom, self.demos, fam.name, render_pattern(fam.name, fam.seed, self._dom),
                                   tried, acc, self.config.patterns_per_query, not self.config.no_feedback,
                                   self.config.accept_score)
        res = self._ask("refine", msgs, fam.name,
                        lambda text: parse_patterns(text, self._dom, f"llm:refine:{fam.name}:{fam.queries}"))
        if fam.queries >= self.config.queries_per_predicate:
            fam.done = True
        return self._register(res.hypotheses, history, fam) if res is not None else []

    # -- helpers --------------------------------------------------------------------------------
    def _next_family(self) -> _Family | None:
        open_ = [f for f in self._families if not f.done]
        return min(open_, key=lambda f: f.queries) if open_ else None

    def _tried(self, history: History, fam: _Family | None) -> list[TriedPattern]:
        assert self._dom is not None
        keys = set(fam.keys) if fam is not None else None
        out = []
        for e in history:
            if keys is not None and e.hypothesis.key not in keys:
                continue
            name = self._names.get(e.hypothesis.key, fam.name if fam else "p")
            out.append(TriedPattern(render_pattern(name, e.hypothesis, self._dom), e.score, e.accepted))
        return out

    def _register(self, hyps: Sequence[NamedHypothesis], history: History,
                  fam: _Family | None) -> list[EffectHypothesis]:
        fresh: list[EffectHypothesis] = []
        for nh in hyps:
            h = nh.hypothesis
            if h.key in self._proposed:
                continue
            self._proposed.add(h.key)
            self._names.setdefault(h.key, nh.name)
            target = fam
            if target is None:
                target = next((f for f in self._families if f.name == nh.name), None)
                if target is None:
                    target = _Family(nh.name, h)
                    self._families.append(target)
            target.keys.append(h.key)
            if h not in history:  # a resumed run re-derives its families from the same answers
                fresh.append(h)
        if self.events:
            self.events[-1]["proposed"] = [h.describe() for h in fresh]
            if hyps and not fresh:
                self.events[-1]["note"] = "every proposed hypothesis was tried or proposed before"
            self._flush_last()
        return fresh

    def _ask(self, kind: str, msgs: list[ChatMessage], family: str | None, parse: Any) -> ParseResult | None:
        """One query: the answer parsed, or ``None`` (an LLM error, a cut-off body or an answer the
        readers refuse; the event says why). Only a ``ReplayMiss`` leaves the proposer."""
        ev: dict[str, Any] = {"query": len(self.events) + 1, "kind": kind, "predicate": family,
                              "iteration": self._iterations}
        self.events.append(ev)
        try:
            resp = self.client.complete(msgs)
        except ReplayMiss as e:  # the replay left the recorded path: going on would not be a replay
            ev.update(outcome="llm_error", error_kind=e.kind, reason=str(e))
            self._flush_last()
            raise
        except BudgetExhausted as e:
            self._exhausted = True
            self._stopped = f"LLM budget spent: {e}"
            ev.update(outcome="llm_error", error_kind=e.kind, reason=str(e))
            self._flush_last()
            return None
        except LLMError as e:
            ev.update(outcome="llm_error", error_kind=e.kind, reason=str(e))
            self._errors_in_a_row += 1
            limit = self.config.max_consecutive_errors
            if limit and self._errors_in_a_row >= limit:
                self._exhausted = True
                self._stopped = f"{self._errors_in_a_row} LLM calls in a row failed; the last: {e}"
            self._flush_last()
            return None
        self._errors_in_a_row = 0
        ev.update(finish_reason=resp.finish_reason, tokens=resp.usage.total_tokens)
        if resp.notes:
            ev["response_notes"] = list(resp.notes)
        if resp.cut_off:
            ev.update(outcome="bad_answer", reason=resp.cut_off)
            self._flush_last()
            return None
        try:
            res: ParseResult = parse(resp.text)
        except (UnipredError, RecursionError) as e:  # the readers bound their depth; this is the last guard
            ev.update(outcome="bad_answer", reason=f"the answer cannot be read ({type(e).__name__}: {e})"[:2000])
            self._flush_last()
            return None
        ev.update(repairs=res.repairs, problems=res.problems, notes=res.notes)
        if res.ok:
            ev["outcome"] = "ok"
        else:
            ev.update(outcome="bad_answer", reason=res.reason() + _finish_note(resp))
        return res  # written by _register, once the proposals are known

    def _stop(self, why: str) -> list[EffectHypothesis]:
        if not self._stopped:
            self._stopped = why
            self.events.append({"query": None, "kind": "stop", "reason": why})
            self._flush_last()
        return []

    def _flush_last(self) -> None:
        """Append the last event to the log file."""
        if self.log_path is None or not self.events:
            return
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        with self.log_path.open("a", encoding="utf-8") as f:
            f.write(json.dumps(self.events[-1], sort_keys=True, default=str) + "\n")


def _finish_note(resp: ChatResponse) -> str:
    """Why the model stopped, when that explains a bad answer (it ran into ``max_tokens``, a filter)."""
    if resp.finish_reason in ("", "stop"):
        return ""
    if resp.finish_reason == "length":
        return " (finish_reason 'length': the answer hit the max_tokens limit and was cut off)"
    return f" (finish_reason {resp.finish_reason[:40]!r})"


# -- construction by name (``invention.make_proposer``) -------------------------------------------

_CLIENT_KEYS = ("base_url", "model", "temperature", "api_key_env", "timeout_s", "max_retries", "backoff_s",
                "max_backoff_s", "max_tokens", "max_calls", "max_total_tokens", "max_seconds", "max_response_bytes")
_UNLIMITED_AT_ZERO = ("max_calls", "max_total_tokens", "max_seconds")  # 0 in a config: no limit


def split_options(options: Mapping[str, Any]) -> tuple[dict[str, Any], LLMProposerConfig, dict[str, Any]]:
    """(client options, proposer config, the rest: ``log_dir``, ``partial_pddl``, ``transcript``)."""
    own = {f.name for f in fields(LLMProposerConfig)}
    rest_keys = {"log_dir", "partial_pddl", "transcript"}
    unknown = set(options) - own - set(_CLIENT_KEYS) - rest_keys
    if unknown:
        raise ValueError(f"LLM proposer: unknown options {sorted(unknown)} (known: "
                         f"{sorted(own | set(_CLIENT_KEYS) | rest_keys)})")
    client = {k: v for k, v in options.items() if k in _CLIENT_KEYS}
    cfg = LLMProposerConfig(**{k: v for k, v in options.items() if k in own})
    return client, cfg, {k: v for k, v in options.items() if k in rest_keys}


def _partial(path: Any) -> Domain | None:
    if not path:
        return None
    from unipred_pddl.pddl_io import read_domain

    return read_domain(Path(path))


def make_proposer(options: Mapping[str, Any] | None = None) -> LLMProposer:
    """The ``llm`` proposer: endpoint from ``base_url``/``model`` options or ``UNIPRED_LLM_BASE_URL``
    / ``UNIPRED_LLM_MODEL``; the API key from the variable ``api_key_env`` names. Every call is
    recorded in ``<log_dir>/llm_calls.jsonl``; answers already recorded there (a resumed run) are
    reused instead of asked again."""
    from unipred_pddl.llm import TRANSCRIPT_NAME, CachingClient, LLMConfig, OpenAICompatibleClient, Recorder

    client_opts, cfg, rest = split_options(options or {})
    client_opts = {k: None if k in _UNLIMITED_AT_ZERO and v == 0 else v for k, v in client_opts.items()}
    llm_cfg = LLMConfig.from_env(**client_opts)
    if llm_cfg is None:
        raise ValueError("no LLM endpoint configured: pass base_url (and model) in the proposer options or set "
                         "UNIPRED_LLM_BASE_URL / UNIPRED_LLM_MODEL; the 'offline' proposer needs none")
    if not rest.get("log_dir"):
        raise ValueError("the llm proposer needs log_dir (the run folder) to record its calls for replay")
    log_dir = Path(rest["log_dir"])
    transcript = log_dir / TRANSCRIPT_NAME
    earlier = transcript if transcript.is_file() else None
    client: ChatClient = OpenAICompatibleClient(llm_cfg, Recorder(transcript))
    if earlier is not None:
        client = CachingClient(client, earlier)
    return LLMProposer(client, cfg, _partial(rest.get("partial_pddl")), (), log_dir)


def default_proposer(environ: Mapping[str, str] | None = None) -> str:
    """``llm`` when an endpoint is configured (``UNIPRED_LLM_BASE_URL``), else ``offline``."""
    from unipred_pddl.llm import LLMConfig

    return "llm" if LLMConfig.from_env(environ) is not None else "offline"
