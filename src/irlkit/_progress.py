"""The progress bar of irlkit's long loops: a transient rich bar on a terminal, one line every
few seconds when the output is piped (or a log file), or nothing when not shown."""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TextIO

__all__ = ["PIPED_INTERVAL", "PipedProgress", "ProgressBar", "piped_stage"]

#: Seconds between two lines of a piped progress report.
PIPED_INTERVAL = 5.0


def _count(done: float, total: float | None) -> str:
    shown = f"{done:g}"
    if total is None:
        return shown
    share = 100.0 * done / total if total else 100.0
    return f"{shown}/{total:g} ({share:.0f}%)"


class PipedProgress:
    """Progress as plain lines, for output that is not a terminal: the first step's line at
    once, then at most one line every ``interval`` seconds, and a last line when closed.

    Args:
        stream: where the lines go (default standard error).
        clock: seconds, monotonic (default :func:`time.monotonic`; a test passes its own).
    """

    def __init__(
        self,
        description: str,
        total: float | None = None,
        *,
        stream: TextIO | None = None,
        interval: float = PIPED_INTERVAL,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.description = description
        self.total = total
        self.done = 0.0
        self.stream = stream if stream is not None else sys.stderr
        self.interval = interval
        self.clock = clock
        self.start = clock()
        self._last: float | None = None

    def _line(self, tag: str = "") -> None:
        elapsed = self.clock() - self.start
        text = f"{self.description}: {_count(self.done, self.total)}{tag}, {elapsed:.0f} s"
        self.stream.write(text + "\n")
        self.stream.flush()

    def advance(self, steps: float = 1, description: str | None = None) -> None:
        """``steps`` more done (and the text, if given); a line when one is due."""
        self.done += steps
        if description is not None:
            self.description = description
        now = self.clock()
        if self._last is None or now - self._last >= self.interval:
            self._last = now
            self._line()

    def close(self) -> None:
        """The last line: how far it got."""
        self._line(" done" if self.total is not None and self.done >= self.total else "")


class ProgressBar:
    """A progress bar over the steps of a loop, started at once when ``show``; otherwise every
    call does nothing. On a terminal it is a transient rich bar (rich is imported only then);
    piped, it is a :class:`PipedProgress` (one line every few seconds, with the counts).

    ``bar.step()`` advances it by one (``bar.step(description)`` also rewrites its text) and
    ``bar.close()`` removes it: call it in a ``finally``.

    Args:
        stream: the output the bar goes to (default standard error), which decides between the
            two kinds.
    """

    def __init__(
        self,
        show: bool,
        description: str,
        total: float | None = None,
        *,
        stream: TextIO | None = None,
    ) -> None:
        self._bar: Any = None
        self._piped: PipedProgress | None = None
        if not show:
            return
        out = stream if stream is not None else sys.stderr
        if not _is_terminal(out):
            self._piped = PipedProgress(description, total, stream=out)
            self._bar = self._piped
            return
        from rich.console import Console
        from rich.progress import MofNCompleteColumn, Progress

        self._bar = Progress(
            *Progress.get_default_columns(),
            MofNCompleteColumn(),
            transient=True,
            console=Console(file=out),
        )
        self._bar.start()
        self._task = self._bar.add_task(description, total=total)

    def step(self, description: str | None = None) -> None:
        """One step done (and the bar's text, if given)."""
        if self._bar is None:
            return
        if self._piped is not None:
            self._piped.advance(1, description)
        elif description is None:
            self._bar.advance(self._task)
        else:
            self._bar.update(self._task, advance=1, description=description)

    def close(self) -> None:
        """Stop the bar (a bar not shown has nothing to stop)."""
        if self._piped is not None:
            self._piped.close()
        elif self._bar is not None:
            self._bar.stop()


def _is_terminal(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


@contextmanager
def piped_stage(
    name: str, stream: TextIO | None = None, interval: float | None = None
) -> Iterator[None]:
    """A stage of unknown length on piped output: a line ``"name ..."`` when it starts, then
    ``"name: 12 s so far"`` every ``interval`` seconds (default :data:`PIPED_INTERVAL`) while it
    runs, so a log shows it is alive; the caller reports the stage's end."""
    out = sys.stderr if stream is None else stream
    every = PIPED_INTERVAL if interval is None else float(interval)
    print(f"{name} ...", file=out, flush=True)
    t0, stop = time.perf_counter(), threading.Event()

    def beat() -> None:
        while not stop.wait(every):
            print(f"{name}: {time.perf_counter() - t0:.0f} s so far", file=out, flush=True)

    thread = threading.Thread(target=beat, name="irlkit-stage", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
