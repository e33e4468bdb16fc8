"""One wall-clock deadline per planning call, passed down to every phase that can take long.

Modelled on Fast Downward's ``--overall-time-limit``: the caller creates one :class:`Deadline`
when the command starts (monotonic clock, so clock changes do not matter) and hands the same
object to reading, grounding (reachability fixpoint, operator and axiom instantiation, closure
compilation), heuristic set-up and search. Each inner loop calls :meth:`Deadline.check` at a
cheap stride (every few hundred or thousand iterations, where one iteration costs microseconds;
once per state evaluation in search, where one evaluation can cost milliseconds), so the overrun
past the limit is one stride of work. On expiry ``check`` raises :class:`DeadlineExceeded`
naming the phase; ``planning.search.plan`` turns it into a ``timeout`` result, never a traceback.

Bridges to external planners ask :meth:`Deadline.remaining` and pass it on (Fast Downward's own
limit, a subprocess kill).
"""

from __future__ import annotations

import math
import time

from ..errors import UnipredError

CHECK_STRIDE = 1024
"""Iterations between two clock reads in loops whose iterations cost microseconds (a power of two:
callers test ``count & (CHECK_STRIDE - 1) == 0``)."""


class DeadlineExceeded(UnipredError):
    """The time limit passed while ``phase`` (reading, grounding, heuristic set-up, search) ran."""

    def __init__(self, limit: float, phase: str) -> None:
        super().__init__(f"time limit {limit:g} s reached during {phase}")
        self.limit = limit
        self.phase = phase


class Deadline:
    """A time limit in seconds from now (``None``: no limit); :meth:`check` raises once it passed."""

    __slots__ = ("_end", "limit", "start")

    def __init__(self, limit: float | None) -> None:
        if limit is not None and (math.isnan(limit) or limit < 0):
            raise ValueError(f"a time limit must be a non-negative number of seconds, not {limit!r}")
        self.limit = None if limit is None or math.isinf(limit) else float(limit)
        self.start = time.monotonic()
        self._end = math.inf if self.limit is None else self.start + self.limit

    @classmethod
    def unlimited(cls) -> Deadline:
        return cls(None)

    def elapsed(self) -> float:
        return time.monotonic() - self.start

    def remaining(self) -> float | None:
        """Seconds left (never negative), or ``None`` without a limit."""
        if self.limit is None:
            return None
        return max(0.0, self._end - time.monotonic())

    def expired(self) -> bool:
        return time.monotonic() >= self._end

    def check(self, phase: str) -> None:
        """Raise :class:`DeadlineExceeded` for ``phase`` once the limit has passed."""
        if time.monotonic() >= self._end:
            assert self.limit is not None  # an unlimited deadline never expires
            raise DeadlineExceeded(self.limit, phase)

    def exceeded(self, phase: str) -> DeadlineExceeded:
        """The error to raise for ``phase`` when a caller found the limit passed itself."""
        return DeadlineExceeded(self.limit if self.limit is not None else math.inf, phase)
