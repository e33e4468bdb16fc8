"""The ``unipred`` command. Each sub-command group lives in its own module and registers here.

Start-up stays light: ``unipred plan`` and ``unipred validate`` run on a plain-argparse fast
path (typer/click alone cost more than a small task takes to plan), and every module imports
heavy dependencies (torch, pymunk) inside the command functions that need them. The typer
application, built on first use, lists and runs every command, the fast ones included.
"""

from __future__ import annotations

import sys
from typing import Any

_FAST = ("plan", "validate")
_GROUPS = ("plan", "envs", "learn", "plot")
_app: Any = None


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``unipred`` console script."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args and args[0] in _FAST:
        from . import plan

        return plan.run(args[0], args[1:])
    get_app()(args=args, prog_name="unipred")
    return 0


def get_app() -> Any:
    """The typer application with every command group registered."""
    global _app
    if _app is None:
        import importlib

        import typer

        app = typer.Typer(no_args_is_help=True, add_completion=False,
                          help="unipred-pddl: learn symbolic world models from demonstrations; plan with PDDL.",
                          pretty_exceptions_show_locals=False)
        for name in _GROUPS:
            try:
                mod = importlib.import_module(f"{__name__}.{name}")
            except ModuleNotFoundError as e:  # a group not written yet
                if e.name == f"{__name__}.{name}":
                    continue
                raise
            mod.register(app)
        _app = app
    return _app


def __getattr__(name: str) -> Any:
    if name == "app":
        return get_app()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
