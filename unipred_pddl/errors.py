"""The exception tree of unipred-pddl: one root, and a line between bad input and bugs.

``UnipredError`` is the root of every error this package raises on purpose. ``InputError`` and its
subclasses mean *the user's input is wrong* (a PDDL file, a dataset, a flag, a run folder, an
LLM answer that cannot be used): the command line reports their message and exits with code 2.
Any other exception is an internal error (exit 1 with "internal error"): a bug is never
reported as bad input. Errors of the environment the package runs in (a planner binary that is
not installed, an LLM endpoint that does not answer) derive from ``UnipredError`` directly.

Subclasses keep the standard-library base they had (``ValueError``, ``KeyError``,
``RuntimeError``) so ``except ValueError`` in user code keeps working; the CLI itself catches
``InputError`` only.
"""

from __future__ import annotations


class UnipredError(Exception):
    """Root of every error raised on purpose by unipred-pddl."""


class InputError(UnipredError):
    """The user's input (file, dataset, flag, run folder) is wrong; the message says where and why.

    The command line prints the message and exits with code 2.
    """


class ToolMissingError(UnipredError):
    """An external tool or optional dependency that a command needs is not installed."""


EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
"""Exit codes of every ``unipred`` command: done, not done (no plan, a stage failed, an internal
error), bad input."""
