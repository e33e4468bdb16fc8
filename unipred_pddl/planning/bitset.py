"""Python ints as bitsets of atom indices: the state representation of the hot path."""

from __future__ import annotations


def bits(x: int) -> list[int]:
    """Indices of the set bits of ``x``, ascending."""
    out = []
    while x:
        low = x & -x
        out.append(low.bit_length() - 1)
        x ^= low
    return out
