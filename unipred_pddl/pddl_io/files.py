"""Reading PDDL files from disk: decoding errors become located ``PDDLError``s too."""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from ..logic import Domain, Object, Operator, Problem, Task
from .errors import PDDLError

StrPath = str | PathLike[str]


def read_text(path: StrPath) -> str:
    """The file's text (UTF-8; a BOM is dropped). Undecodable bytes and unreadable files are
    reported as ``PDDLError`` at the offending position."""
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise PDDLError(f"cannot read file: {e.strerror or e}", name, 1, 1) from None
    return decode(data, name)


def decode(data: bytes | str, name: str) -> str:
    """UTF-8 text of ``data`` (a ``str`` passes through); bad bytes are a located ``PDDLError``."""
    if isinstance(data, str):
        return data
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"expected PDDL text (str or bytes), got {type(data).__name__}")
    data = bytes(data)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        start = e.start
        line = data.count(b"\n", 0, start) + 1
        col = start - (data.rfind(b"\n", 0, start) + 1) + 1
        raise PDDLError(f"not UTF-8 text: byte 0x{data[start]:02x} cannot be decoded", name, line,
                        col) from None


def read_domain(path: StrPath) -> Domain:
    from . import parse_domain

    return parse_domain(read_text(path), str(path))


def read_problem(path: StrPath, domain: Domain) -> Problem:
    from . import parse_problem

    return parse_problem(read_text(path), domain, str(path))


def read_task(domain_path: StrPath, problem_path: StrPath) -> Task:
    domain = read_domain(domain_path)
    return Task(domain, read_problem(problem_path, domain))


def read_plan(path: StrPath, task: Task) -> list[tuple[Operator, tuple[Object, ...]]]:
    from .plans import parse_plan

    return parse_plan(read_text(path), task, str(path))
