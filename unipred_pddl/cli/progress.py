"""What a long command shows on stderr while it works: the ``unipred`` log records as a rich
progress bar per stage on a terminal, as plain lines (at most one progress line every few seconds
per stage) when stderr is a file or a pipe.

The library reports through stdlib ``logging`` under the ``unipred`` logger. A record may carry
two extra attributes (``log.info(msg, extra={"stage": ..., "progress": (done, total)})``):
``stage`` names the stage it belongs to (data, invention, selection, skills, eval) and
``progress`` says how far that stage is, ``total`` None where it is not known in advance. A
record with ``progress`` is a tick: it moves the stage's bar and is printed only with ``-v``
(terminal) or throttled (plain lines); every other record at or above the display level is
printed. ``finished=True`` closes the stage's bar; ``console=False`` keeps a record in the run's
log file only.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO, Any

from .options import LEVELS

ROOT = "unipred"


def _eta(seconds: float) -> str:
    seconds = max(0, round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 \
        else f"{seconds // 60}:{seconds % 60:02d}"


class ConsoleDisplay(logging.Handler):
    """A logging handler drawing progress bars (``live``) or writing plain lines to ``stream``.

    ``level`` is what gets printed; ticks below it still move the bars, so the handler itself
    accepts every record and the ``unipred`` logger must let DEBUG through (``console_display``
    sees to it)."""

    def __init__(self, stream: IO[str] | None = None, level: int = logging.INFO, live: bool | None = None,
                 interval: float = 5.0) -> None:
        super().__init__(logging.DEBUG)
        self.stream = stream if stream is not None else sys.stderr
        self.show_level = level
        self.live = self.stream.isatty() if live is None else live
        self.interval = interval
        self._last_line: dict[str, float] = {}
        self._first_tick: dict[str, tuple[float, int]] = {}
        self._tasks: dict[str, Any] = {}
        self._bars: Any = None
        if self.live and level <= logging.INFO:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                SpinnerColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bars = Progress(SpinnerColumn(), TextColumn("[bold]{task.fields[stage]:<9}[/]"),
                                  BarColumn(bar_width=24), MofNCompleteColumn(), TimeElapsedColumn(),
                                  TextColumn("eta"), TimeRemainingColumn(),
                                  TextColumn("{task.description}", markup=False),
                                  console=Console(file=self.stream), transient=False)
            self._bars.start()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            if getattr(record, "console", True) is False:
                return
            stage = str(getattr(record, "stage", "") or "")
            tick = getattr(record, "progress", None)
            if tick is not None and stage:
                self._tick(stage, record, int(tick[0]), None if tick[1] is None else int(tick[1]))
            elif record.levelno >= self.show_level:
                self._print(self._line(record, stage))
            if getattr(record, "finished", False) and stage in self._tasks and self._bars is not None:
                task = self._tasks.pop(stage)
                done = self._bars.tasks[task].completed if task < len(self._bars.tasks) else 0
                self._bars.update(task, total=max(done, 1), completed=max(done, 1))
                self._bars.stop_task(task)
        except Exception:
            self.handleError(record)

    def _line(self, record: logging.LogRecord, stage: str, suffix: str = "") -> str:
        level = f"{record.levelname.lower()}: " if record.levelno >= logging.WARNING else ""
        where = f"{stage}: " if stage else ""
        return f"{time.strftime('%H:%M:%S')} {level}{where}{record.getMessage()}{suffix}"

    def _print(self, line: str) -> None:
        if self._bars is not None:
            self._bars.console.print(line, markup=False, highlight=False)
        else:
            print(line, file=self.stream, flush=True)

    def _tick(self, stage: str, record: logging.LogRecord, done: int, total: int | None) -> None:
        now = time.monotonic()
        if self._bars is not None:
            if stage not in self._tasks:
                self._tasks[stage] = self._bars.add_task("", stage=stage, total=total)
            self._bars.update(self._tasks[stage], completed=done, total=total, description=record.getMessage())
            if record.levelno >= self.show_level and self.show_level <= logging.DEBUG:
                self._print(self._line(record, stage))
            return
        start = self._first_tick.get(stage)
        if start is None or done < start[1]:
            self._first_tick[stage] = start = (now, done)
        final = total is not None and done >= total
        if self.show_level > logging.INFO or now - self._last_line.get(stage, -1e9) < self.interval:
            return
        self._last_line[stage] = now
        count = f"[{done}/{total}" if total is not None else f"[{done}"
        elapsed = now - start[0]
        if total is not None and done > start[1] and not final:
            count += f", eta {_eta(elapsed / (done - start[1]) * (total - done))}"
        self._print(self._line(record, stage, f" {count}]"))

    def close(self) -> None:
        if self._bars is not None:
            self._bars.stop()
            self._bars = None
        super().close()


@contextmanager
def console_display(verbosity: int = 0, stream: IO[str] | None = None, live: bool | None = None,
                    interval: float = 5.0) -> Iterator[ConsoleDisplay]:
    """Show the ``unipred`` log on ``stream`` (stderr) while the block runs: ``verbosity`` -1 only
    warnings, 0 events and progress, 1 debug events too. The ``unipred`` logger passes every record
    meanwhile (ticks below the display level move the bars); its level is restored afterwards."""
    logger = logging.getLogger(ROOT)
    handler = ConsoleDisplay(stream, LEVELS[max(-1, min(1, verbosity))], live, interval)
    old_level, old_propagate = logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)
    logger.propagate = False  # shown here; not a second time by a root handler
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        logger.setLevel(old_level)
        logger.propagate = old_propagate
        handler.close()
