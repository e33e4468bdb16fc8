"""Prompts for PDDL completion and per-predicate effect proposals.

A prompt holds only what the method is given: the partial domain as PDDL text (types, the given
goal and static predicates, the controllers as actions with typed parameters), a few
demonstrations as ground controller sequences with their goals, the history of tried effect
patterns (with their scores unless feedback is off) and a concise task description. There are no
domain-specific hints.

``no_semantics=True`` (the paper's "w/o Semantic" ablation) shows actions as ``a1, a2, ...``, given
predicates as ``g1, g2, ...``, action parameters as ``?x1, ?x2, ...`` and the domain as ``domain``;
types stay. ``PromptDomain`` maps every shown name back to the original one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from .client import ChatMessage

SYSTEM = ("You help learn a symbolic world model, written in PDDL, of a robot domain from demonstrations. "
          "Think briefly if you need to, then give the requested PDDL in one ```pddl fenced block.")


@dataclass(frozen=True)
class ActionView:
    name: str  # as shown in prompts
    original: str
    params: tuple[str, ...]  # shown parameter names, with "?"
    types: tuple[str, ...]


@dataclass(frozen=True)
class PredicateView:
    name: str
    original: str
    params: tuple[str, ...]
    types: tuple[str, ...]
    kind: str  # "goal" | "static" | ...


@dataclass(frozen=True)
class Demo:
    """One demonstration: its goal atoms and ground controller steps, as names."""

    goal: tuple[tuple[str, ...], ...]
    steps: tuple[tuple[str, tuple[str, ...]], ...]


@dataclass(frozen=True)
class PromptDomain:
    """The partial domain as shown to the model, with the maps back to original names."""

    name: str
    types: tuple[tuple[str, str], ...]  # (type, parent) for every declared type
    actions: tuple[ActionView, ...]
    predicates: tuple[PredicateView, ...]
    no_semantics: bool = False

    @staticmethod
    def build(domain_name: str, types: Sequence[tuple[str, str]],
              actions: Sequence[tuple[str, Sequence[str], Sequence[str]]],
              predicates: Sequence[tuple[str, Sequence[str], Sequence[str], str]],
              no_semantics: bool = False) -> PromptDomain:
        """``actions``: (name, parameter names, parameter types); ``predicates``: (name, parameter
        names, types, kind)."""
        acts: list[ActionView] = []
        for i, (n, params, ts) in enumerate(actions, 1):
            if no_semantics:
                shown = tuple(f"?x{j}" for j in range(1, len(ts) + 1))
                acts.append(ActionView(f"a{i}", n, shown, tuple(ts)))
            else:
                names = tuple(p if p.startswith("?") else f"?{p}" for p in params) if params else ()
                if len(names) != len(ts) or len(set(names)) != len(names):
                    names = tuple(f"?{t[:1] or 'x'}{j}" for j, t in enumerate(ts))
                acts.append(ActionView(n, n, names, tuple(ts)))
        preds: list[PredicateView] = []
        for i, (n, params, ts, kind) in enumerate(predicates, 1):
            shown_params = tuple(f"?y{j}" for j in range(1, len(ts) + 1)) if no_semantics or len(params) != len(ts) \
                else tuple(p if p.startswith("?") else f"?{p}" for p in params)
            preds.append(PredicateView(f"g{i}" if no_semantics else n, n, shown_params, tuple(ts), kind))
        return PromptDomain("domain" if no_semantics else domain_name, tuple(types), tuple(acts), tuple(preds),
                            no_semantics)

    # -- name maps ----------------------------------------------------------------------------
    def action_shown(self, original: str) -> ActionView:
        for a in self.actions:
            if a.original == original:
                return a
        raise KeyError(original)

    def action_named(self, shown: str) -> ActionView | None:
        for a in self.actions:
            if a.name == shown:
                return a
        return None

    def predicate_named(self, shown: str) -> PredicateView | None:
        for p in self.predicates:
            if p.name == shown:
                return p
        return None

    def shown_predicate_name(self, original: str) -> str:
        for p in self.predicates:
            if p.original == original:
                return p.name
        return original

    @property
    def type_names(self) -> tuple[str, ...]:
        return tuple(t for t, _ in self.types)

    # -- rendering ------------------------------------------------------------------------------
    def to_pddl(self) -> str:
        """The partial domain as the prompts show it. Laid out here rather than by
        ``pddl_io.write_domain``: comments label the given predicates and every parameter carries its
        own type, which the writer's normal form does not do (it merges ``?a ?b - t``). It reads as
        the same domain as ``pddl_extract.completed_domain(self, [])`` (checked by the tests)."""
        by_parent: dict[str, list[str]] = {}
        for t, parent in self.types:
            by_parent.setdefault(parent or "object", []).append(t)
        type_line = " ".join(f"{' '.join(ts)} - {parent}" for parent, ts in by_parent.items())
        lines = [f"(define (domain {self.name})", "  (:requirements :strips :typing)", f"  (:types {type_line})"]
        lines.append("  (:predicates")
        for kind in sorted({p.kind for p in self.predicates}):
            label = "given predicates" if kind == "given" else f"given {kind} predicates"
            lines.append(f"    ; {label} (their truth values are observed)")
            for p in self.predicates:
                if p.kind == kind:
                    lines.append(f"    ({p.name}{_typed(p.params, p.types)})")
        lines[-1] += ")"
        if not self.predicates:
            lines[-1] = "  (:predicates)"
        for a in self.actions:
            lines += [f"  (:action {a.name}", f"    :parameters ({_typed(a.params, a.types).strip()})",
                      "    :precondition (and)", "    :effect (and))"]
        lines[-1] += ")"
        return "\n".join(lines) + "\n"

    def render_demo(self, demo: Demo, index: int) -> str:
        goal = " ".join(f"({' '.join((self.shown_predicate_name(g[0]), *g[1:]))})" for g in demo.goal)
        out = [f"Demonstration {index}" + (f" (goal: {goal})" if goal else "") + ":"]
        for k, (ctrl, objs) in enumerate(demo.steps, 1):
            out.append(f"  {k}. ({' '.join((self.action_shown(ctrl).name, *objs))})")
        return "\n".join(out)


def _typed(names: Sequence[str], types: Sequence[str]) -> str:
    """`` ?a - t ?b - u`` (one type annotation per parameter keeps argument positions obvious)."""
    return "".join(f" {n} - {t}" for n, t in zip(names, types, strict=True))


PATTERN_FORMAT = """\
(:pattern (NAME ?p1 - type1 ?p2 - type2)
  (ACTION-1 (NAME ?arg ?arg))
  (ACTION-2 (not (NAME ?arg ?arg))))

Inside a pattern, each line names one action and the effect it has on the predicate: `(NAME ...)`
means the action makes that atom true (add), `(not (NAME ...))` makes it false (delete); the atom's
arguments are that action's own parameter names from the domain. Actions not listed leave the
predicate unchanged. Use each action at most once per pattern."""


def completion_messages(dom: PromptDomain, demos: Sequence[Demo]) -> list[ChatMessage]:
    demo_text = "\n".join(dom.render_demo(d, i) for i, d in enumerate(demos, 1)) or "(none)"
    user = f"""Task: complete the partial PDDL domain below.
Its actions are the robot's controllers. Only the listed predicates are given; nothing says yet how the
actions change the world. Invent the predicates needed to describe that: declare each new predicate with
typed parameters (types from the domain), and write for every action its precondition and its effect
(which atoms of the new predicates it makes true or false). Rules: keep the types, the action names and
the action parameters exactly as they are; an effect atom uses only the action's parameters; a predicate
appears at most once in an action's effect.

Partial domain:
```pddl
{dom.to_pddl()}```

Demonstrations (ground action sequences that reach their goals):
{demo_text}

Answer with the complete domain as one (define (domain {dom.name}) ...) block."""
    return [ChatMessage("system", SYSTEM), ChatMessage("user", user)]


@dataclass(frozen=True)
class TriedPattern:
    text: str  # the pattern in the answer format, with shown names
    score: float
    accepted: bool


def history_text(tried: Sequence[TriedPattern], feedback: bool) -> str:
    if not tried:
        return "(none yet)"
    if not feedback:
        return "\n".join(t.text for t in tried)
    rows = sorted(tried, key=lambda t: -t.score)
    return "\n".join(f"; score {t.score:.1f}{' (accepted)' if t.accepted else ''}\n{t.text}" for t in rows)


def refinement_messages(dom: PromptDomain, demos: Sequence[Demo], predicate: str, seed_text: str,
                        tried: Sequence[TriedPattern], accepted: Sequence[str], count: int, feedback: bool,
                        accept_score: float) -> list[ChatMessage]:
    """Ask for ``count`` new effect patterns of one predicate, given the patterns tried so far."""
    demo_text = "\n".join(dom.render_demo(d, i) for i, d in enumerate(demos, 1)) or "(none)"
    if feedback:
        how = (f"Each pattern is tested by training a classifier of the predicate on the demonstration data so "
               f"that it changes exactly as the pattern says. The score (0 to 100) says how well the data "
               f"supports the pattern: 100 fully consistent, 0 contradicted. Patterns scoring at least "
               f"{accept_score:.0f} are accepted.")
        tried_hdr = "Patterns tried so far for this predicate, with their scores:"
        ask = "that you expect to score higher than those tried"
    else:
        how = ("Each pattern is tested by training a classifier of the predicate on the demonstration data so "
               "that it changes exactly as the pattern says.")
        tried_hdr = "Patterns tried so far for this predicate:"
        ask = "that are consistent with the demonstrations"
    acc = "\n".join(accepted) or "(none yet)"
    user = f"""Task: propose effect patterns for one predicate of a PDDL domain.
{how}

Domain:
```pddl
{dom.to_pddl()}```

{demo_text}

Predicate under study: {predicate}, first proposed as
{seed_text}

{tried_hdr}
{history_text(tried, feedback)}

Predicates accepted so far (all predicates):
{acc}

Propose up to {count} new patterns for {predicate} (same name; you may change its parameters) {ask},
each different from the ones tried. Format:
{PATTERN_FORMAT}

Answer with the patterns only, in one ```pddl block."""
    return [ChatMessage("system", SYSTEM), ChatMessage("user", user)]


def cold_start_messages(dom: PromptDomain, demos: Sequence[Demo], tried: Sequence[TriedPattern], count: int,
                        feedback: bool, accept_score: float) -> list[ChatMessage]:
    """Without PDDL completion: ask directly for predicates with effect patterns."""
    demo_text = "\n".join(dom.render_demo(d, i) for i, d in enumerate(demos, 1)) or "(none)"
    how = (f" The score (0 to 100) says how well the data supports a pattern; at least {accept_score:.0f} "
           f"is accepted." if feedback else "")
    user = f"""Task: propose predicates for the PDDL domain below, each with an effect pattern saying which actions
make its atoms true or false. Each pattern is tested by training a classifier of the predicate on the
demonstration data.{how}

Domain:
```pddl
{dom.to_pddl()}```

{demo_text}

Patterns tried so far:
{history_text(tried, feedback)}

Propose up to {count} new patterns, each different from the ones tried. Format:
{PATTERN_FORMAT}

Answer with the patterns only, in one ```pddl block."""
    return [ChatMessage("system", SYSTEM), ChatMessage("user", user)]

