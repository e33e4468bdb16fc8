"""Experiment grids: methods x domains x seeds, each cell a resumable folder, results as CSV,
Markdown and plots (``unipred experiment``; docs/experiments.md).

``methods`` holds the ``Method`` interface and its registry (``register_method``), ``runner`` the
grid (in-process or on Ray), ``results`` the tables and plots.
"""

from .methods import Cell, Method, TaskResult, get_method, method_names, register_method

__all__ = ["Cell", "Method", "TaskResult", "get_method", "method_names", "register_method"]

from . import bc as _bc  # noqa: F401  (registers gnn-bc and transformer-bc)
