"""The one error type of PDDL I/O: a located, readable complaint about the input."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from ..errors import InputError


class PDDLError(InputError, ValueError):
    """Bad PDDL input, with where it is and what was expected there.

    ``str(err)`` reads like a compiler message:
    ``domain.pddl:12:5: error: expected ':parameters' or ':precondition', got 'foo'``.
    ``line`` and ``column`` are 1-based; ``expected`` lists what would have been accepted
    (empty when the problem is not a missing alternative, e.g. an unknown predicate).
    """

    def __init__(
        self,
        message: str,
        file: str = "<string>",
        line: int = 1,
        column: int = 1,
        expected: tuple[str, ...] = (),
    ) -> None:
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.expected = tuple(expected)
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}: error: {self.message}"

    def __reduce__(self) -> tuple[type, tuple[str, str, int, int, tuple[str, ...]]]:
        return (type(self), (self.message, self.file, self.line, self.column, self.expected))


def quote(token: object) -> str:
    """A token as it should appear in a message: quoted, control bytes escaped, truncated."""
    text = str(token)
    if len(text) > 40:
        text = text[:37] + "..."
    return repr(text) if any(ord(c) < 32 or ord(c) == 127 for c in text) else f"'{text}'"


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for a close known name, else nothing.

    ``difflib`` indexes every character of ``name``, which costs seconds for a multi-megabyte
    token; a similarity ratio ``2 * matches / (len(a) + len(b))`` of 0.75 needs the lengths
    within a factor 1.6 of each other, so names outside that range are not compared at all.
    """
    candidates = [k for k in known if 5 * len(k) >= 3 * len(name) and 5 * len(name) >= 3 * len(k)]
    if not candidates:
        return ""
    close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.75)
    return f" (did you mean '{close[0]}'?)" if close else ""


def alternatives(expected: tuple[str, ...]) -> str:
    """``'a'``, ``'a' or 'b'``, ``'a', 'b' or 'c'``."""
    items = [f"'{e}'" if not e.startswith(("'", "a ", "an ", "the ")) else e for e in expected]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " or " + items[-1]
