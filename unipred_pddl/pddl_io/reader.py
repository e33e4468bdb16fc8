"""Translate PDDL s-expressions into the symbolic core (``unipred_pddl.logic``): the entry
points, over ``translate_domain``, ``translate_problem``, ``translate_formulas`` and
``translate_base``.

Leniency follows Fast Downward: missing or implied requirements, undeclared types (read as
subtypes of ``object``), problem objects that redeclare domain constants, a problem without
``:init`` and a domain-name mismatch only produce a ``PDDLWarning``. What the core cannot
represent (numeric fluents other than action costs, durative actions, object fluents) is a
located ``PDDLError`` that says so.

Error or warning, case by case (Fast Downward's translator and VAL as the measure; where both
accept input whose only effect is a silent "unsolvable", it is an error here, and no file of the
benchmark set that Fast Downward reads is rejected):

- a type declared nowhere (neither a type nor a parent in ``:types``) as the type of an action
  parameter, an axiom head parameter or a constant: error, with "did you mean". FD and VAL read
  it, but no object can have it, so the action or axiom can never apply;
- the same in a predicate or function declaration, a ``forall``/``exists`` variable or a parent in
  ``:types``: warning (FD ignores predicate argument types; a quantifier over no object is
  harmless, and IPC's spider domain has one);
- a problem object of a type the domain never mentions: error (FD's translator fails on it);
- an atom of ``:init`` or ``:goal`` whose object does not have the parameter's type: error (VAL
  rejects it; FD ignores predicate types and makes the fact useless or the goal unreachable);
- ``object`` declared as a subtype of something: error (the root has no parent);
- a type listed twice in ``:types``: warning (FD and VAL accept it; the parents add up);
- ``:requirements``, ``:types``, ``:constants``, ``:predicates`` or ``:functions`` given twice in a
  domain: error (FD: "two ':predicates' specifications");
- a variable repeated in an action's ``:parameters`` or a quantifier's list: error at the repeat;
  repeated in an axiom head: warning, read as an equality (FD accepts it);
- an axiom head not declared in ``:predicates``: warning, declared from the head (FD accepts it),
  except when it is a near miss of a declared predicate that no axiom defines (a misspelt head,
  which would leave that predicate always false): error, with "did you mean";
- axioms that are not stratifiable: error at an axiom on the negative cycle, naming the cycle (FD
  rejects them too; checked when reading, so the planners never meet them).

Only errors about the input become ``PDDLError``; an unexpected exception inside a translator is
a bug and propagates as it is (the command line reports it as an internal error, exit 1).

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
