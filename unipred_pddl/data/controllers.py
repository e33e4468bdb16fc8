"""Controller signatures: typed object arguments and a box of continuous parameters."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class ParamSpace:
    """A box ``low <= omega <= high`` with one name per dimension (possibly zero dimensions)."""

    names: tuple[str, ...] = ()
    low: tuple[float, ...] = ()
    high: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not (len(self.names) == len(self.low) == len(self.high)):
            raise ValueError("a parameter space needs one name, low and high per dimension")
        if any(lo > hi for lo, hi in zip(self.low, self.high, strict=True)):
            raise ValueError(f"parameter space with low > high: {self.low} / {self.high}")

    @staticmethod
    def of(**bounds: tuple[float, float]) -> ParamSpace:
        """``ParamSpace.of(dx=(-1, 1), dy=(0, 2))``."""
        return ParamSpace(tuple(bounds), tuple(float(b[0]) for b in bounds.values()),
                          tuple(float(b[1]) for b in bounds.values()))

    @property
    def dim(self) -> int:
        return len(self.names)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(np.asarray(self.low), np.asarray(self.high)) if self.dim else np.zeros(0)

    def contains(self, x: Sequence[float], tol: float = 1e-6) -> bool:
        a = np.asarray(x, dtype=np.float64).reshape(-1)
        return a.shape[0] == self.dim and bool(
            np.all(a >= np.asarray(self.low) - tol) and np.all(a <= np.asarray(self.high) + tol))

    def clip(self, x: Sequence[float] | np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(x, dtype=np.float64).reshape(-1), self.low, self.high)


@dataclass(frozen=True, slots=True)
class ControllerSpec:
    """A parameterised controller ``C(?a - t1, ?b - t2, ...; omega in params)``."""

    name: str
    arg_types: tuple[str, ...]
    params: ParamSpace = ParamSpace()
    arg_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.arg_names:
            object.__setattr__(self, "arg_names", tuple(f"?{t}{i}" for i, t in enumerate(self.arg_types)))
        if len(self.arg_names) != len(self.arg_types):
            raise ValueError(f"controller {self.name}: one argument name per argument type")

    def to_json(self) -> dict:
        return {"arg_types": list(self.arg_types), "arg_names": list(self.arg_names),
                "param_names": list(self.params.names), "low": list(self.params.low),
                "high": list(self.params.high)}

    @staticmethod
    def from_json(name: str, d: dict) -> ControllerSpec:
        return ControllerSpec(name, tuple(d["arg_types"]),
                              ParamSpace(tuple(d["param_names"]), tuple(d["low"]), tuple(d["high"])),
                              tuple(d.get("arg_names", ())))
