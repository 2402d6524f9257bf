"""Progress of long CLI runs, on stderr: a rich bar on a terminal, plain lines otherwise.

One helper for every command. The library reports progress through ONE callback
signature (issue 14)::

    progress(done: int, total: int, info: Mapping[str, object]) -> None

``done`` of ``total`` units (members, chunks, batches, evaluations) are finished;
``info`` holds a few named figures of the latest step (``{"t": 0.4}``,
``{"found": 12}``, ``{"best": 0.031}``), shown beside the count. A
:class:`ProgressReporter` is such a callback.

Where it writes
    Always to **stderr**, so that a command's stdout can be piped (``carpus inspect
    ... --json | jq``); stdout is never wrapped by the bar unless it is the same
    terminal.

    * stderr is a terminal: a transient rich bar (description, bar, done/total,
      the info figures, elapsed and remaining time), erased when the run ends.
    * stderr is not a terminal (a log file, CI, a pipe): plain lines
      ``carpus: <description>: 40/100 chunks (40 %), found 12, 6.2 s``, the first
      after :data:`QUIET_S` seconds (a quick run prints nothing), then at most one
      every :data:`INTERVAL_S` seconds or at each 10 % step, and a last
      ``... done in 31.0 s`` line if any line was printed.

:func:`note` prints one ``carpus: <message>`` line on stderr (above a live bar), e.g.
``carpus: compiling the numba kernels (first run only; cached afterwards)``;
:func:`compile_notice` prints it only when a warm-up call lasts longer than
:data:`COMPILE_NOTICE_S`.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any, TextIO

from carpus.status import ProgressCallback  # the one definition, re-exported here

__all__ = ["COMPILE_NOTICE_S", "INTERVAL_S", "QUIET_S", "ProgressCallback", "ProgressReporter",
           "compile_notice", "format_info", "note", "progress_reporter"]

#: Seconds between two plain progress lines (stderr not a terminal).
INTERVAL_S = 5.0
#: Seconds before the first plain line: runs shorter than this print none.
QUIET_S = 5.0
#: A warm-up call still running after this many seconds is compiling the numba kernels
#: [DEFAULT]: measured on ``carpus tremor`` at a load of 10 on 2 cores, loading them from
#: numba's cache took 2.2 s and compiling them 200 s.
COMPILE_NOTICE_S = 3.0


def _stderr() -> TextIO:
    return sys.stderr


def format_info(info: Mapping[str, object], limit: int = 3) -> str:
    """``{"found": 12, "t": 0.41234}`` → ``"found 12, t 0.412"`` (the first ``limit`` items)."""
    parts = []
    for key, value in list(info.items())[:limit]:
        if isinstance(value, float):
            text = f"{value:.3g}" if math.isfinite(value) else str(value)
        else:
            text = str(value)
        parts.append(f"{key} {text}")
    return ", ".join(parts)


def note(message: str, stream: TextIO | None = None) -> None:
    """One ``carpus: <message>`` line on stderr (or ``stream``)."""
    out = stream if stream is not None else _stderr()
    print(f"carpus: {message}", file=out, flush=True)


@contextmanager
def compile_notice(after_s: float | None = None, stream: TextIO | None = None,
                   message: str = "compiling the numba kernels (first run only; cached "
                                  "afterwards)") -> Iterator[None]:
    """Print ``carpus: <message>`` once, on stderr, if the ``with`` block is still running
    after ``after_s`` seconds (default :data:`COMPILE_NOTICE_S`; a warm-up call that
    compiles); nothing for a quick block."""
    delay = COMPILE_NOTICE_S if after_s is None else after_s
    timer = threading.Timer(delay, note, args=(message, stream))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


class ProgressReporter:
    """A progress callback ``(done, total, info)`` that draws on stderr.

    Use it through :func:`progress_reporter`, which starts and stops the display.

    Parameters
    ----------
    description : str
        What runs, e.g. ``"static-opt"`` or the study's name.
    unit : str
        The unit counted, e.g. ``"chunks"``; shown after ``done/total``.
    stream : text stream, optional
        Where to draw (default ``sys.stderr``).
    live : bool, optional
        Rich bar (True) or plain lines (False); default: whether ``stream`` is a
        terminal.
    interval_s, quiet_s : float, optional
        Plain lines: seconds between two lines, and before the first (default: the
        module's :data:`INTERVAL_S`, :data:`QUIET_S`).
    """

    def __init__(self, description: str, *, unit: str = "", stream: TextIO | None = None,
                 live: bool | None = None, interval_s: float | None = None,
                 quiet_s: float | None = None) -> None:
        self.description = description
        self.unit = unit
        self.stream = stream if stream is not None else _stderr()
        isatty = getattr(self.stream, "isatty", None)
        self.live = bool(isatty and isatty()) if live is None else live
        # the module's defaults read at call time (tests and callers may change them)
        self.interval_s = INTERVAL_S if interval_s is None else interval_s
        self.quiet_s = QUIET_S if quiet_s is None else quiet_s
        self.done = 0
        self.total: int | None = None
        self.info: Mapping[str, object] = {}
        self.lines = 0  # plain lines printed
        self._t0 = time.perf_counter()
        self._last_line = -math.inf
        self._last_decile = 0
        self._bar: Any = None
        self._task: Any = None

    # -- display lifetime ---------------------------------------------------------------
    def start(self) -> None:
        """Start the clock (and the rich bar on a terminal)."""
        self._t0 = time.perf_counter()
        if self.live:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            console = Console(file=self.stream, stderr=self.stream is sys.stderr)
            stdout_tty = bool(getattr(sys.stdout, "isatty", None) and sys.stdout.isatty())
            self._bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                                 MofNCompleteColumn(), TextColumn(self.unit),
                                 TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                                 TimeRemainingColumn(), console=console, transient=True,
                                 redirect_stdout=stdout_tty, redirect_stderr=False)
            self._bar.start()
            self._task = self._bar.add_task(self.description, total=None, info="")

    def stop(self) -> None:
        """Remove the bar; after plain lines, print the closing ``done in`` line."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
        elif self.lines:
            note(f"{self.description}: {self._count()} done in {self.elapsed:.1f} s", self.stream)

    @property
    def elapsed(self) -> float:
        """Seconds since :meth:`start`."""
        return time.perf_counter() - self._t0

    # -- the callback -------------------------------------------------------------------
    def __call__(self, done: int, total: int, info: Mapping[str, object] | None = None) -> None:
        """Record that ``done`` of ``total`` units are finished (the library signature)."""
        self.done, self.total = int(done), int(total)
        self.info = info or {}
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done, total=self.total,
                             info=format_info(self.info))
            return
        now = self.elapsed
        decile = int(10 * self.done / self.total) if self.total else 0
        if now < self.quiet_s:
            self._last_decile = decile
            return
        if now - self._last_line >= self.interval_s or decile > self._last_decile:
            self._last_line = now
            self._last_decile = decile
            self.lines += 1
            extra = format_info(self.info)
            note(f"{self.description}: {self._count()}{', ' + extra if extra else ''}, "
                 f"{now:.1f} s", self.stream)

    def print(self, message: str) -> None:
        """One ``carpus: <message>`` line, above the bar when one is live."""
        if self._bar is not None:
            self._bar.console.print(f"carpus: {message}", markup=False, highlight=False)
        else:
            note(message, self.stream)

    def _count(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if not self.total:
            return f"{self.done}{unit}"
        return f"{self.done}/{self.total}{unit} ({100 * self.done / self.total:.0f} %)"


@contextmanager
def progress_reporter(description: str, *, unit: str = "", enabled: bool = True,
                      stream: TextIO | None = None, live: bool | None = None,
                      interval_s: float | None = None,
                      quiet_s: float | None = None) -> Iterator[ProgressReporter]:
    """A :class:`ProgressReporter` shown for the duration of the ``with`` block.

    ``enabled=False`` gives a reporter that never draws (plain lines only after
    ``quiet_s = inf``), so callers need no ``if``.

    Examples
    --------
    >>> with progress_reporter("simulate", unit="periods") as bar:   # doctest: +SKIP
    ...     sim = carpus.simulate(model, controls, (0, 10), progress=bar)
    """
    reporter = ProgressReporter(description, unit=unit, stream=stream,
                                live=False if not enabled else live, interval_s=interval_s,
                                quiet_s=quiet_s if enabled else math.inf)
    reporter.start()
    try:
        yield reporter
    finally:
        reporter.stop()
