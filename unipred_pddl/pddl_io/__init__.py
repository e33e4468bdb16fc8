"""PDDL I/O: read domain, problem and plan files into the symbolic core, and write them back.

Design. Files are read with our own lark LALR grammar for s-expressions (``sexpr``: comments
anywhere, everything lowercased as Fast Downward does, positions on every token) and translated
straight into the core (``reader``), which gives located errors for everything. The ``pddl``
library is not used for reading: measured on the benchmark set (benchmarks/pddl), ``pddl`` 0.5.1
parses only 62 of the 110 pairs, and its validation rejects input Fast Downward accepts (a type
named ``object``, names that are keywords, missing requirements); a front end that repaired text
for it would have to re-implement most of a parser and would still lose positions. It serves as
an independent cross-check in the tests: wherever it parses an original file, it must also parse
what ``write_domain``/``write_problem`` produce for it (it does for 85 of the 104 pairs we read,
against 62 of 110 originals), and Fast Downward's translator must produce the same task from our
output as from the original (all 98 pairs it translates). ``pddl_lib`` converts between the core
and the library's objects, for code built on that library.

Public API::

    parse_domain(text, filename="<string>") -> Domain
    parse_problem(text, domain, filename="<string>") -> Problem
    read_domain(path) -> Domain;  read_problem(path, domain) -> Problem
    read_task(domain_path, problem_path) -> Task
    write_domain(domain) -> str;  write_problem(problem, domain=None) -> str
    parse_plan(text, task, filename="<string>") -> list[(Operator, tuple[Object, ...])]
    read_plan(path, task);  write_plan(steps, cost=None) -> str
    PDDLError (a ValueError with file, line, column, expected, message); PDDLWarning
    to_pddl_lib(domain) / from_pddl_lib(lib_domain);  problem_to_pddl_lib(problem, domain=None) /
    problem_from_pddl_lib(lib_problem, domain): the ``pddl`` library's objects (``pddl_lib``;
    the library is imported on first use); PDDLLibUnsupported for what one side cannot express

Any bad input raises ``PDDLError`` (never another exception type: any other exception is a bug
of the reader, not the input's fault); lenient readings (missing requirements, undeclared types,
...) emit a ``PDDLWarning`` via ``warnings``. Which input is an error and which a warning is
listed in ``reader``.
``parse(write(x)) == x`` holds for every domain and problem the reader produces (see the normal
forms in ``reader``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..logic import Domain, Problem
from .errors import PDDLError
from .files import decode as _decode
from .files import read_domain, read_plan, read_problem, read_task
from .plans import parse_plan, write_plan
from .reader import PDDLWarning
from .reader import read_domain_text as _read_domain_text
from .reader import read_problem_text as _read_problem_text
from .writer import write_domain, write_problem

if TYPE_CHECKING:
    from .pddl_lib import (
        PDDLLibUnsupported,
        from_pddl_lib,
        pddl_lib_normal_form,
        problem_from_pddl_lib,
        problem_to_pddl_lib,
        to_pddl_lib,
    )

PDDLError.__module__ = PDDLWarning.__module__ = __name__  # shown (and pickled) as unipred_pddl.pddl_io.X


# the interop with the ``pddl`` library loads on first use: ``unipred plan`` never needs it
_PDDL_LIB = ("PDDLLibUnsupported", "from_pddl_lib", "pddl_lib_normal_form", "problem_from_pddl_lib",
             "problem_to_pddl_lib", "to_pddl_lib")


def __getattr__(name: str) -> Any:
    if name in _PDDL_LIB:
        from . import pddl_lib

        return getattr(pddl_lib, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def parse_domain(text: str | bytes, filename: str = "<string>") -> Domain:
    """The domain in ``text`` (bytes are decoded as UTF-8); ``filename`` is only used in messages."""
    return _read_domain_text(_decode(text, filename), filename)


def parse_problem(text: str | bytes, domain: Domain, filename: str = "<string>") -> Problem:
    """The problem in ``text``; predicates, types and constants are resolved against ``domain``."""
    if not isinstance(domain, Domain):
        raise TypeError(f"parse_problem needs the problem's Domain, got {type(domain).__name__}")
    return _read_problem_text(_decode(text, filename), domain, filename)


__all__ = [
    "PDDLError", "PDDLLibUnsupported", "PDDLWarning", "from_pddl_lib", "parse_domain", "parse_plan",
    "parse_problem", "pddl_lib_normal_form", "problem_from_pddl_lib", "problem_to_pddl_lib",
    "read_domain", "read_plan", "read_problem", "read_task", "to_pddl_lib", "write_domain",
    "write_plan", "write_problem",
]
