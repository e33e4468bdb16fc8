"""The ``unipred`` command. Each sub-command group lives in its own module and registers here.

Start-up stays light: ``unipred plan`` and ``unipred validate`` run on a plain-argparse fast
path (typer, click and rich alone cost more than a small task takes to plan), and every module
imports heavy dependencies (torch, pymunk) inside the command functions that need them. The typer
application, built on first use, lists, documents and runs every command, the fast ones included:
their argparse parser and their typer command are generated from one table each
(``cli/spec.py``), and their ``--help`` is the typer command's. ``unipred --version`` (and
``--version`` after a fast command) is answered without typer too. ``-h`` is ``--help`` everywhere.

Global options (before the command): ``-v`` / ``--verbose`` shows debug events (e.g. every
selection candidate's score), ``-q`` / ``--quiet`` only warnings and errors; they set the level of
the ``unipred`` logger, under which every part of the library logs (``unipred.learning.pipeline``,
``unipred.learning.invention``, ...). A module that an optional extra provides and that is not
installed is reported naming the extra (exit 1), not as a traceback.
"""

from __future__ import annotations

import sys
from typing import Any

_FAST = ("plan", "validate")
_GROUPS = ("plan", "envs", "learn", "plot", "experiment", "pretrain")
_app: Any = None
verbosity = 0  # set by the -v / -q options: -1 quiet, 0 normal, 1 verbose

# top-level module of an optional dependency -> the extra that installs it (pyproject.toml)
EXTRAS = {"torch": "learn", "pymunk": "learn", "matplotlib": "learn", "PIL": "learn", "pddl": "pddl", "ray": "dist"}


def version_line() -> str:
    """``unipred-pddl X.Y.Z``, with the git commit when running from a checkout."""
    from unipred_pddl import git_commit, version

    commit = git_commit()
    return f"unipred-pddl {version()}" + (f" (git {commit[:12]})" if commit else "")


def missing_dependency(err: ModuleNotFoundError) -> str:
    """What to tell a user whose installation lacks a module: the extra that provides it, when
    one does (``No module named 'PIL'`` -> install ``unipred-pddl[learn]``)."""
    top = (err.name or "").split(".")[0]
    extra = EXTRAS.get(top)
    if extra is None:
        return f"{err} (a dependency of this command is not installed)"
    return f"{err}: this command needs the '{extra}' extra: pip install 'unipred-pddl[{extra}]'"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``unipred`` console script."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args[:1] in (["--version"], ["-V"]) or (args[:1] and args[0] in _FAST and "--version" in args[1:]):
        print(version_line())
        return 0
    if args and args[0] in _FAST:
        from . import plan

        return plan.run(args[0], args[1:])
    try:
        get_app()(args=args, prog_name="unipred")
    except ModuleNotFoundError as e:  # an optional extra not installed (torch, pymunk, Pillow, pddl)
        print(f"error: {missing_dependency(e)}", file=sys.stderr)
        return 1
    return 0


def get_app() -> Any:
    """The typer application with every command group registered."""
    global _app
    if _app is None:
        import importlib

        import typer

        from .spec import HELP_FLAGS

        app = typer.Typer(no_args_is_help=True, add_completion=False,
                          context_settings={"help_option_names": list(HELP_FLAGS)},
                          help="unipred-pddl: learn symbolic world models from demonstrations; plan with PDDL.",
                          pretty_exceptions_show_locals=False)

        app.callback()(importlib.import_module(f"{__name__}.options").global_options)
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
