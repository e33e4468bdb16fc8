"""The ``unipred`` command. Each sub-command group lives in its own module and registers here.

Start-up stays light: modules import heavy dependencies (torch, pymunk) inside the command
functions that need them, so ``unipred plan`` never imports torch.
"""

from __future__ import annotations

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False, help=__doc__.splitlines()[0])


def _register() -> None:
    import importlib

    for name in ("plan", "envs", "learn"):
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as e:  # a group not written yet
            if e.name == f"{__name__}.{name}":
                continue
            raise
        mod.register(app)


_register()
