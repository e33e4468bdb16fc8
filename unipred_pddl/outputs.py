"""Writing results: atomically, and only where writing is possible.

``write_text`` / ``write_bytes`` write to a temporary file in the destination's folder and rename it
over the destination (``os.replace`` is atomic on POSIX and Windows), so a reader never sees a
half-written file and an interrupted command leaves the previous version in place.
``check_writable(folder)`` is called by every command before it computes anything: it creates the
folder if needed and proves that a file can be written there, so a read-only destination is
reported at once (``OutputError``, bad input, exit 2) instead of after minutes of work.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import InputError


class OutputError(InputError, OSError):
    """A destination that cannot be written."""


def check_writable(folder: Path | str) -> Path:
    """``folder``, created if missing, after proving a file can be written in it."""
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-check-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise OutputError(f"{path}: cannot write there ({e.strerror or e})") from None
    return path


def write_bytes(path: Path | str, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as e:
        raise OutputError(f"{path}: cannot write ({e.strerror or e})") from None
    return path


def write_text(path: Path | str, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))
