"""Oracle demonstrations vary the order of independent steps (and stay deterministic per seed)."""

from __future__ import annotations

from envs2d import make_env
from envs2d.oracle import OracleConfig, collect_demos


def _orders(config: OracleConfig | None, n: int = 12) -> list[tuple[str, ...]]:
    ds, _ = collect_demos(make_env("table_clean"), "train", n, seed=3, config=config)
    return [tuple(a.controller for a in t.actions) for t in ds.trajectories]


def test_demonstrations_show_several_valid_step_orders() -> None:
    varied = _orders(None)
    fixed = _orders(OracleConfig(reorder_swaps=0))
    assert len(set(fixed)) == 1  # the planner alone always demonstrates one order
    assert len(set(varied)) >= 3
    # the box is sometimes pulled near before a toy is placed, so "the box is far" is not a
    # precondition of placing toys that the demonstrations would falsely teach
    assert any(o.index("pull-box") < o.index("place-toy-in-box") for o in varied)
    assert _orders(None) == varied  # deterministic given the seed
