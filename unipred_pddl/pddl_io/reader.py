"""Translate PDDL s-expressions into the symbolic core (``unipred_pddl.logic``): the entry
points, over ``translate_domain``, ``translate_problem``, ``translate_formulas`` and
``translate_base``.

Leniency follows Fast Downward: missing or implied requirements, undeclared types (read as
subtypes of ``object``), problem objects that redeclare domain constants, a problem without
``:init`` and a domain-name mismatch only produce a ``PDDLWarning``. What the core cannot
represent (numeric fluents other than action costs, durative actions, object fluents) is a
located ``PDDLError`` that says so.

Normal forms, chosen so that ``read(write(x)) == x``:

- formulas keep the structure written (no flattening); an atom is a ``GroundAtom`` when all its
  arguments are constants, else an ``Atom`` (as ``Predicate.__call__`` does); effect atoms are
  always ``Atom``;
- an effect becomes one ``EffectClause`` per distinct (``forall`` variables, ``when``
  condition), in order of first appearance; nested ``forall``s concatenate their variables,
  nested ``when``s conjoin as ``And((outer, inner))``;
- requirements are the declared ones plus the fine-grained ones the domain uses, sorted;
- predicate kinds: ``derived`` for axiom heads, ``basic`` when some effect changes it,
  ``static`` otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from ..logic import Domain, Problem
from .errors import PDDLError
from .translate_base import MAX_DEPTH, PDDLWarning
from .translate_domain import DomainReader
from .translate_problem import ProblemReader

__all__ = ["MAX_DEPTH", "PDDLWarning", "read_domain_text", "read_problem_text"]

_T = TypeVar("_T")


def read_domain_text(text: str, filename: str) -> Domain:
    return _guard(lambda: DomainReader(filename).read(text), filename)


def read_problem_text(text: str, domain: Domain, filename: str) -> Problem:
    return _guard(lambda: ProblemReader(filename).read(text, domain), filename)


def _guard(fn: Callable[[], _T], filename: str) -> _T:
    """Run a translator. Only what is about the input leaves as a ``PDDLError``: the translators
    raise located ``PDDLError``s themselves, and input nested deeper than the interpreter's
    recursion limit is reported as such. Any other exception (``ValueError``, ``KeyError``, ...)
    is a bug of the translator and propagates unchanged, so the command line reports an internal
    error instead of blaming the user's file."""
    try:
        return fn()
    except RecursionError:
        raise PDDLError("input nested too deeply", filename, 1, 1) from None
