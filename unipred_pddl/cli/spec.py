"""One declarative table per fast command, from which both of its parsers are built.

``unipred plan`` and ``unipred validate`` are parsed by argparse when run (importing typer, click
and rich costs more than planning a small task takes), yet they are listed, documented and runnable
in the typer application like every other command. A :class:`Command` table (names, kinds,
defaults, metavars, help texts) generates both the argparse parser (:func:`argparse_parser`) and
the typer command (:func:`add_typer_command`), so flags, defaults and help cannot drift apart.
``--help`` on the argparse path shows the typer command's help, in the style of every other
command. This module imports neither typer, click nor rich until a typer command is built or help
is shown.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal, NamedTuple, NoReturn

HELP_TEXT = "Show this message and exit."  # click's, for the argparse -h / --help too
HELP_FLAGS = ("--help", "-h")  # the typer app's help_option_names (click names the first in errors)


class Param(NamedTuple):
    """A parameter of a fast command: a positional argument when ``flag`` is None, else an option.

    ``kind`` says what it holds: ``text`` (a string), ``path`` (a :class:`~pathlib.Path`) or
    ``flag`` (an option without a value: ``True`` when given, else ``False``). ``name`` is the
    keyword the command function receives. Positional arguments are required; options default to
    ``default`` (``False`` for flags) and show ``metavar`` for their value. (Named tuples, not
    dataclasses: they cost a fraction of the start-up.)"""

    name: str
    help: str
    flag: str | None = None
    kind: Literal["text", "path", "flag"] = "text"
    default: str | None = None
    metavar: str | None = None

    @property
    def takes_value(self) -> bool:
        return self.flag is not None and self.kind != "flag"

    @property
    def value_name(self) -> str:
        """The metavar both parsers show: an argument's name in capitals (as click's usage line
        writes it), an option's metavar (default ``TEXT`` or ``PATH``, as click names the types)."""
        if self.flag is None:
            return self.name.upper()
        return self.metavar or ("PATH" if self.kind == "path" else "TEXT")


class Command(NamedTuple):
    """A fast command: its name under ``unipred``, a one-line help, its parameters in order."""

    name: str
    help: str
    params: tuple[Param, ...]


class _Parser(argparse.ArgumentParser):
    """argparse whose ``-h`` / ``--help`` shows the typer command's help and whose usage errors
    point at it, as click's do (exit 2)."""

    def __init__(self, command: Command) -> None:
        super().__init__(prog=f"unipred {command.name}", description=command.help, add_help=False,
                         allow_abbrev=False)  # click accepts no abbreviated options either
        self.command = command

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        self.exit(2, f"Try '{self.prog} --help' for help.\n{self.prog}: error: {message}\n")


class _TyperHelp(argparse.Action):
    """``-h`` / ``--help`` on the argparse path: the typer command's help (imports typer)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=kwargs.get("help"))

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: str | Sequence[Any] | None, option_string: str | None = None) -> None:
        assert isinstance(parser, _Parser)
        show_typer_help(parser.command.name)


def show_typer_help(command: str) -> NoReturn:
    """Print ``unipred COMMAND --help`` as the typer application renders it; exit 0."""
    from . import get_app

    get_app()(args=[command, "--help"], prog_name="unipred")  # click exits after the help
    raise SystemExit(0)


def argparse_parser(command: Command) -> argparse.ArgumentParser:
    """The argparse parser of ``command``: one destination per parameter name. Run it through
    :func:`parse_args`, which reads the words as click does."""
    ap = _Parser(command)
    ap.add_argument(*HELP_FLAGS, action=_TyperHelp, help=HELP_TEXT)
    for p in command.params:
        if p.flag is None:
            ap.add_argument(p.name, type=Path if p.kind == "path" else str, metavar=p.value_name, help=p.help)
        elif p.kind == "flag":
            ap.add_argument(p.flag, dest=p.name, action="store_true", help=p.help)
        else:
            ap.add_argument(p.flag, dest=p.name, type=Path if p.kind == "path" else str, default=p.default,
                            metavar=p.value_name, help=p.help)
    return ap


def parse_args(command: Command, argv: Sequence[str]) -> dict[str, Any]:
    """The values of ``argv`` for ``command``, keyed by parameter name; ``SystemExit`` 0 after
    ``--help``, 2 on a usage error.

    click takes the word after an option that takes a value as that value whatever it looks like;
    argparse refuses one that starts with ``-`` (``--timeout -5``). Each such pair is handed to
    argparse attached (``--timeout=-5``), so both parsers accept the same words and the command
    judges the value (``--timeout -5``: bad input, exit 2, on either path)."""
    valued = {p.flag for p in command.params if p.takes_value}
    words: list[str] = []
    i = 0
    while i < len(argv):
        word = argv[i]
        if word == "--":
            words.extend(argv[i:])
            break
        if word in valued and i + 1 < len(argv) and argv[i + 1] != "--":
            words.append(f"{word}={argv[i + 1]}")
            i += 2
        else:
            words.append(word)
            i += 1
    ap = argparse_parser(command)
    values = vars(ap.parse_args(words))
    for p in command.params:
        if isinstance(values.get(p.name), list):  # argparse reads `--timeout=--` as no value at all
            ap.error(f"argument {p.flag}: expected one argument")
    return values


def add_typer_command(app: Any, command: Command, execute: Callable[[str, dict[str, Any]], int]) -> None:
    """Register ``command`` in the typer ``app``: the same parameters as :func:`argparse_parser`,
    and running it calls ``execute(name, values)`` (values keyed by parameter name) as the
    argparse path does, exiting with its code."""
    import inspect

    import click
    import typer
    from rich.markup import escape  # typer renders help texts as rich markup: `[ff()]` is no tag
    from typer.core import TyperCommand

    def run(**values: Any) -> None:
        raise typer.Exit(execute(command.name, values))

    params = []
    for p in command.params:
        base: type = Path if p.kind == "path" else str
        info: Any
        annotation: Any
        default: Any
        if p.flag is None:
            info, annotation, default = typer.Argument(help=escape(p.help)), base, inspect.Parameter.empty
        elif p.kind == "flag":
            info, annotation, default = typer.Option(p.flag, help=escape(p.help)), bool, False
        else:
            info = typer.Option(p.flag, help=escape(p.help), metavar=p.value_name)
            annotation, default = (base if p.default is not None else base | None), p.default
        params.append(inspect.Parameter(p.name, inspect.Parameter.KEYWORD_ONLY, default=default,
                                        annotation=Annotated[annotation, info]))
    run.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    run.__annotations__ = {q.name: q.annotation for q in params} | {"return": None}  # typer reads these
    run.__doc__ = command.help
    arguments = {p.name: escape(p.help) for p in command.params if p.flag is None}

    class TableCommand(TyperCommand):
        """A typer command that keeps its arguments' help (click 8.5 resets what typer 0.20 sets)."""

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            for param in self.params:
                if isinstance(param, click.Argument) and param.name in arguments:
                    param.help = arguments[param.name]

    app.command(command.name, help=command.help, cls=TableCommand)(run)
