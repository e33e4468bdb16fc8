"""Readable names for learned predicates, made from what the data shows about them.

A basic predicate is named by the controllers that change it, as its effect hypothesis says:
``after-pick-toy-from-table-until-place-toy-in-box`` is made true by ``pick-toy-from-table`` and
false by ``place-toy-in-box``; a predicate that only becomes true reads ``after-<controller>``, one
that only becomes false ``until-<controller>``. Where several controllers add (or delete) it, two
are named, joined by ``or`` (``after-pick-towel-from-box-or-pick-toy-from-table-until-...``), and
``etc`` stands for more. Its parameters are named after their types, so
``(after-pick-toy-from-table-until-place-toy-in-box ?toy - toy)`` reads as "the toy has been picked
from the table and not yet placed in the box".

A derived form is named by its definition over its base predicate ``P``: ``not-P`` (¬P),
``not-any-<type>-P`` (∀x ¬P: no object of that type stands in P), ``every-<type>-P`` (∀x P),
``some-<type>-P`` (∃x P) and ``not-every-<type>-P`` (∃x ¬P), where ``<type>`` is the type of the
quantified argument — with its position appended (``block0``) when the base has several arguments
of that type. ``not-any-toy-on(?tab)`` is "no toy is on the table".

Names are deterministic (the same hypothesis gets the same name in every run), valid PDDL names,
and unique: hypotheses of one pool that would share a name, or whose name a given predicate has,
get their digest appended. A name a proposer gives (an LLM's ``holding``) is used when it is a
valid PDDL name.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Collection, Mapping, Sequence

from .effects import EffectHypothesis, EffectKind

_VALID = re.compile(r"[a-z][a-z0-9_-]*\Z")
_RESERVED = frozenset({"and", "or", "not", "imply", "forall", "exists", "when", "either", "object", "define",
                       "domain", "problem", "increase", "decrease", "assign", "scale-up", "scale-down",
                       "at", "over", "start", "end", "all", "preference", "total-cost"})
MAX_LENGTH = 120


def is_valid_name(name: str) -> bool:
    """A PDDL name: a letter, then letters, digits, ``-`` or ``_``; no keyword."""
    return bool(_VALID.match(name)) and name not in _RESERVED and not name.endswith("-")


def pddl_name(text: str) -> str:
    """``text`` lower-cased with every other character replaced by ``-`` (and a leading letter)."""
    out = re.sub(r"-+", "-", "".join(c if c.isalnum() or c in "-_" else "-" for c in text.lower())).strip("-")
    return out if out and out[0].isalpha() else "p-" + out


def _alternatives(controllers: list[str]) -> str:
    names = sorted(dict.fromkeys(controllers))
    return "-or-".join(names[:2]) + ("-etc" if len(names) > 2 else "")


def basic_name(h: EffectHypothesis) -> str:
    """The readable name of a hypothesis (before clash handling; see the module docstring)."""
    adds = _alternatives([e.controller for e in h.effects if e.kind is EffectKind.ADD])
    dels = _alternatives([e.controller for e in h.effects if e.kind is EffectKind.DELETE])
    if adds and dels:
        name = f"after-{adds}-until-{dels}"
    elif adds:
        name = f"after-{adds}"
    elif dels:
        name = f"until-{dels}"
    else:
        name = "-".join(("unchanged", *h.types))
    return pddl_name(name)[:MAX_LENGTH].rstrip("-")


def parameter_names(types: Sequence[str]) -> tuple[str, ...]:
    """PDDL variables named after their types: ``?robot ?toy``; ``?block0 ?block1`` for repeats."""
    out = []
    for i, t in enumerate(types):
        base = pddl_name(t)
        out.append(f"?{base}{i}" if list(types).count(t) > 1 else f"?{base}")
    return tuple(out)


def unique_name(preferred: str, h: EffectHypothesis, taken: Collection[str]) -> str:
    """``preferred`` if it is free, else it with a counter."""
    name, k = preferred, 2
    while name in taken:
        name = f"{preferred}-{k}"
        k += 1
    return name


def learned_predicate_names(hypotheses: Sequence[EffectHypothesis], taken: Collection[str],
                            proposed: Mapping[str, str] | None = None) -> list[str]:
    """Names for a pool of accepted hypotheses, one each, in their order.

    Each hypothesis prefers the name a proposer gave it (``proposed[h.key]``, e.g. an LLM's) when
    that is a valid PDDL name, else its readable name (``basic_name``). A preferred name that is
    unique in the pool and not ``taken`` is used as it is; hypotheses that share one all get their
    digest appended. The result depends only on the set of hypotheses, not on the order in which
    they were accepted, so a resumed run names its predicates like an uninterrupted one.
    """
    proposed = proposed or {}

    def preferred(h: EffectHypothesis) -> str:
        p = proposed.get(h.key, "").strip().lower()
        return p if is_valid_name(p) else basic_name(h)

    wanted = [preferred(h) for h in hypotheses]
    counts = Counter(wanted)
    out: list[str] = []
    used = set(taken)
    for h, w in zip(hypotheses, wanted, strict=True):
        name = w if counts[w] == 1 and w not in taken else unique_name(f"{w}-{h.digest}", h, used)
        used.add(name)
        out.append(name)
    return out


FORM_PREFIX = {"forall-not": "not-any", "forall": "every", "exists": "some", "exists-not": "not-every"}


def derived_name(base: str, form: str, argument: int | None, types: tuple[str, ...]) -> str:
    """The name of a derived form of ``base`` whose parameters have ``types`` (see the module docstring)."""
    if form == "not":
        return f"not-{base}"
    if argument is None:
        raise ValueError(f"form {form} of {base} needs an argument position")
    t = types[argument]
    qualifier = f"{t}{argument}" if types.count(t) > 1 else t
    return f"{FORM_PREFIX[form]}-{qualifier}-{base}"
