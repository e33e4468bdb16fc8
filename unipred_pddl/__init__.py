"""unipred-pddl: learn symbolic world models (predicates, operators, samplers) from demonstrations.

``__version__`` is the one place the version is written: ``pyproject.toml`` reads it
(``[tool.setuptools.dynamic]``). ``version()`` asks the installed distribution first, so a wheel
reports what was installed; ``git_commit()`` says which checkout the code runs from, if any. Both
are recorded in every run folder and evaluation (``versions()``). Nothing heavy is imported here:
``unipred plan`` imports this package.
"""

from __future__ import annotations

from functools import cache
from typing import Any

__version__ = "0.1.0"
DISTRIBUTION = "unipred-pddl"


@cache
def version() -> str:
    """The installed version of unipred-pddl (``importlib.metadata``), else ``__version__``."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version(DISTRIBUTION)
    except PackageNotFoundError:
        return __version__


@cache
def git_commit() -> str | None:
    """The commit of the git checkout this package runs from (``git rev-parse HEAD``, 2 s at most);
    None for an installed wheel, without git, or when git does not answer in time. Only a
    checkout whose root holds this package counts (not some repository the venv lies in)."""
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():  # a folder, or a file in a worktree
        return None
    try:
        proc = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=2.0, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    commit = proc.stdout.strip()
    return commit if proc.returncode == 0 and commit else None


def versions() -> dict[str, Any]:
    """What a run records of the code that produced it: unipred-pddl's version, its git commit
    (None outside a checkout) and the Python version."""
    import platform

    return {"unipred_pddl": version(), "git_commit": git_commit(), "python": platform.python_version()}
