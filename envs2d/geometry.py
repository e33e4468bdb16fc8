"""Axis-aligned rectangles and the static pymunk spaces that decide placements.

One rectangle type for every env: ``Rect`` is stored as centre and size, because that is how the
envs define their shapes (an item of size ``w x d`` at pose ``(x, y)``, a tool made of parts
centred in its own frame); the bounds ``x0 .. x1`` are computed from them. Corner-defined areas
(the table top, a drawing window) use ``Rect.from_corners``.

Placement checks in Packing and Tools are pymunk bounding-box queries against a static space of
rectangles (``static_space`` + ``is_clear``); pymunk is imported only when a space is built, so
importing this module (and ``envs2d``) stays light.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pymunk

__all__ = ["Rect", "is_clear", "static_space"]


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle of ``width x height`` centred at ``(cx, cy)`` (world units, y up)."""

    cx: float
    cy: float
    width: float
    height: float

    @staticmethod
    def from_corners(x0: float, y0: float, x1: float, y1: float) -> Rect:
        """The rectangle spanning ``x0 .. x1`` and ``y0 .. y1``."""
        return Rect((x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0)

    @staticmethod
    def bounding(points: np.ndarray) -> Rect:
        """The smallest rectangle holding every point of an ``(n, 2)`` array."""
        return Rect.from_corners(float(points[:, 0].min()), float(points[:, 1].min()),
                                 float(points[:, 0].max()), float(points[:, 1].max()))

    @property
    def x0(self) -> float:
        return self.cx - self.width / 2

    @property
    def y0(self) -> float:
        return self.cy - self.height / 2

    @property
    def x1(self) -> float:
        return self.cx + self.width / 2

    @property
    def y1(self) -> float:
        return self.cy + self.height / 2

    def bounds(self, grow: float = 0.0) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)``, each side moved out by ``grow`` (in by a negative ``grow``)."""
        return (self.x0 - grow, self.y0 - grow, self.x1 + grow, self.y1 + grow)

    def corners(self) -> list[tuple[float, float]]:
        """The four corners, counter-clockwise from the lower left."""
        x0, y0, x1, y1 = self.bounds()
        return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]

    def shifted(self, dx: float, dy: float) -> Rect:
        """The same rectangle moved by ``(dx, dy)`` (e.g. from an object's frame into the world)."""
        return Rect(self.cx + dx, self.cy + dy, self.width, self.height)

    def contains(self, other: Rect, tol: float = 0.0) -> bool:
        """``other`` lies inside this rectangle (sides may touch; ``tol`` widens this one)."""
        return (self.x0 - tol <= other.x0 and other.x1 <= self.x1 + tol
                and self.y0 - tol <= other.y0 and other.y1 <= self.y1 + tol)

    def contains_point(self, x: float, y: float, margin: float = 0.0) -> bool:
        """``(x, y)`` lies inside, at least ``margin`` away from every side (on a side counts when 0)."""
        return self.x0 + margin <= x <= self.x1 - margin and self.y0 + margin <= y <= self.y1 - margin

    def bb(self, grow: float = 0.0) -> pymunk.BB:
        """The pymunk bounding box of ``bounds(grow)``."""
        import pymunk

        return pymunk.BB(*self.bounds(grow))


def static_space(rects: Iterable[Rect]) -> pymunk.Space:
    """A pymunk space holding each rectangle as a static box, for bounding-box queries."""
    import pymunk

    space = pymunk.Space()
    for r in rects:
        space.add(pymunk.Poly(space.static_body, r.corners()))
    return space


def is_clear(space: pymunk.Space, rects: Iterable[Rect], margin: float) -> bool:
    """No shape of ``space`` comes within ``margin`` of any of ``rects`` (a pymunk BB query each)."""
    import pymunk

    return not any(space.bb_query(r.bb(margin), pymunk.ShapeFilter()) for r in rects)
