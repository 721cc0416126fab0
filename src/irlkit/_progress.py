"""The progress bar of irlkit's long loops: a transient rich bar, or nothing when not shown."""

from __future__ import annotations

from typing import Any

__all__ = ["ProgressBar"]


class ProgressBar:
    """A transient rich progress bar over the steps of a loop, started at once when ``show``
    (rich is imported only then); otherwise every call does nothing.

    ``bar.step()`` advances it by one (``bar.step(description)`` also rewrites its text) and
    ``bar.close()`` removes it: call it in a ``finally``.
    """

    def __init__(self, show: bool, description: str, total: float | None = None) -> None:
        self._bar: Any = None
        if show:
            from rich.progress import Progress

            self._bar = Progress(transient=True)
            self._bar.start()
            self._task = self._bar.add_task(description, total=total)

    def step(self, description: str | None = None) -> None:
        """One step done (and the bar's text, if given)."""
        if self._bar is None:
            return
        if description is None:
            self._bar.advance(self._task)
        else:
            self._bar.update(self._task, advance=1, description=description)

    def close(self) -> None:
        """Stop the bar (a bar not shown has nothing to stop)."""
        if self._bar is not None:
            self._bar.stop()
