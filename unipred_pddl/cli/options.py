"""The global options of the ``unipred`` app (``-v``, ``-q``, ``--version``), before any command."""

from __future__ import annotations

import logging
from typing import Annotated

import typer

from . import version_line

LEVELS = {-1: logging.WARNING, 0: logging.INFO, 1: logging.DEBUG}


def set_verbosity(verbose: int, quiet: bool) -> None:
    """Record the verbosity (``unipred_pddl.cli.verbosity``) and set the ``unipred`` logger's level."""
    from unipred_pddl import cli

    cli.verbosity = -1 if quiet else min(verbose, 1)
    logging.getLogger("unipred").setLevel(LEVELS[cli.verbosity])


def _show_version(value: bool) -> None:
    if value:
        print(version_line())
        raise typer.Exit(0)


def global_options(
    verbose: Annotated[int, typer.Option("--verbose", "-v", count=True, show_default=False,
                                         help="show debug events too (every selection candidate, ...)")] = 0,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="show only warnings and errors")] = False,
    version: Annotated[bool, typer.Option("--version", "-V", callback=_show_version, is_eager=True,
                                          help="print the version and exit")] = False,
) -> None:
    """Global options come before the command: ``unipred -v learn ...``."""
    set_verbosity(verbose, quiet)
