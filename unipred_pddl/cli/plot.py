"""``unipred plot``: learning-dynamics and hill-climbing plots of run folders (see eval.plots)."""

from __future__ import annotations

from typing import Any


def register(app: Any) -> None:
    from ..eval.plots import register as register_plot

    register_plot(app)
