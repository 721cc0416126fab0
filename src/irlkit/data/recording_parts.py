"""The parts of a keyboard recording (:mod:`irlkit.data.recording`): the display check, the
lazy pygame import and the arrow-key map, the episode's phases and the status shown each frame,
the text overlay drawn with fonts made once, and the summary and result types of a recording."""

from __future__ import annotations

import os
import re
import socket
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from irlkit.data.trajectory import Trajectory

__all__ = [
    "GOALS",
    "HEADLESS_DRIVERS",
    "INSTALL_HINT",
    "LEFT",
    "NOOP",
    "PANEL_HEIGHT",
    "RIGHT",
    "NoDisplayError",
    "Overlay",
    "Phase",
    "Recording",
    "RecordingStatus",
    "RecordingSummary",
    "arrow_key_map",
    "check_display",
    "check_driver",
    "import_pygame",
    "x_server_answers",
]

INSTALL_HINT = "keyboard recording needs pygame: pip install 'irlkit[record]'"
LEFT, NOOP, RIGHT = 0, 1, 2
#: What the player is asked to do, shown in the window.
GOALS = {"MountainCar-v0": "reach the flag", "Acrobot-v1": "swing the tip above the line"}
#: Height in pixels of the text panel above the game image.
PANEL_HEIGHT = 92


class NoDisplayError(RuntimeError):
    """There is no display to open the play window on (recording would save no-op steps)."""


#: SDL video drivers that open no window a person can see or type into.
HEADLESS_DRIVERS = ("dummy", "offscreen", "evdev")


#: Where the X server of display N listens (``X11_DIR/XN``, also as a Linux abstract socket).
X11_DIR = "/tmp/.X11-unix"
#: Seconds to wait for an X server to accept a connection.
X_TIMEOUT = 1.0


def x_server_answers(display: str, timeout: float = X_TIMEOUT) -> bool:
    """Whether an X server accepts a connection at ``display`` (``[host]:N[.S]``): its local
    socket for ``:N`` and ``unix:N``, TCP port 6000 + N on ``host`` otherwise."""
    match = re.fullmatch(r"([^:]*):(\d+)(?:\.\d+)?", display.strip())
    if match is None:
        return False
    host, number = match.group(1), int(match.group(2))
    if host in ("", "unix"):
        path = f"{X11_DIR}/X{number}"
        for address in ("\0" + path, path):  # the abstract socket first, as Xlib on Linux
            try:
                with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
                    sock.settimeout(timeout)
                    sock.connect(address)
                    return True
            except OSError:
                continue
        return False
    try:
        socket.create_connection((host, 6000 + number), timeout=timeout).close()
    except OSError:
        return False
    return True


def _wayland_answers(env: Mapping[str, str]) -> bool:
    name = env.get("WAYLAND_DISPLAY", "")
    if not name:
        return False
    path = Path(name) if os.path.isabs(name) else Path(env.get("XDG_RUNTIME_DIR", "")) / name
    return path.is_socket()


def check_driver(driver: str, environ: Mapping[str, str] | None = None) -> None:
    """Refuse the video driver SDL chose when it opens no window (it falls back to
    ``offscreen`` when no display answers, and would wait for keys forever). A driver named in
    ``SDL_VIDEODRIVER`` was chosen, not fallen back to (:func:`check_display` judges it)."""
    env = os.environ if environ is None else environ
    if env.get("SDL_VIDEODRIVER", "").strip():
        return
    if driver.strip().lower() in HEADLESS_DRIVERS:
        raise NoDisplayError(
            f"no display: SDL could open no window and chose its {driver} driver, where no key "
            "can be pressed; run irlkit record where a display is available"
        )


def check_display(
    environ: Mapping[str, str] | None = None,
    platform: str | None = None,
    *,
    answers: Callable[[str], bool] = x_server_answers,
) -> None:
    """Refuse to record without a display, before a window or a file is made.

    Without one, the play window is invisible and never gets a key. Refused: ``SDL_VIDEODRIVER``
    set to a headless driver (``dummy``, ``offscreen``); on Linux and other X11/Wayland systems,
    neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` set (unless ``SDL_VIDEODRIVER`` names a console
    driver such as ``kmsdrm``), or ``DISPLAY`` set where no X server answers (``answers``, at
    most :data:`X_TIMEOUT` seconds) and no Wayland socket either. Raises
    :class:`NoDisplayError` naming the variable.
    """
    env = os.environ if environ is None else environ
    plat = sys.platform if platform is None else platform
    driver = env.get("SDL_VIDEODRIVER", "").strip().lower()
    if driver in HEADLESS_DRIVERS:
        raise NoDisplayError(
            f"no display: SDL_VIDEODRIVER={driver} opens no window to play in; unset it and run "
            "irlkit record where a display is available"
        )
    if plat.startswith(("win", "darwin", "cygwin")) or driver:
        return
    if not env.get("DISPLAY") and not env.get("WAYLAND_DISPLAY"):
        raise NoDisplayError(
            "no display: neither DISPLAY nor WAYLAND_DISPLAY is set, so the play window cannot "
            "open (over ssh, use ssh -X or run irlkit record on the machine's own screen)"
        )
    display = env.get("DISPLAY", "")
    if display and not _wayland_answers(env) and not answers(display):
        raise NoDisplayError(
            f"no display: DISPLAY={display} is set but no X server answers there, so the play "
            "window cannot open (is the X server running? over ssh, use ssh -X)"
        )


def import_pygame() -> Any:
    """Import pygame lazily, with an install hint when it is missing."""
    try:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame
    except ImportError as exc:
        raise ImportError(f"{INSTALL_HINT} ({exc})") from exc
    return pygame


def arrow_key_map() -> dict[tuple[int, ...], int]:
    """The key map for three-action tasks: left arrow -> 0, right arrow -> 2 (no key -> 1)."""
    pygame = import_pygame()
    return {(pygame.K_LEFT,): LEFT, (pygame.K_RIGHT,): RIGHT}


class Phase(StrEnum):
    """Where an episode is: counting down, waiting for its start key, playing, paused, or
    finished (its last state held on screen before the next countdown or the end)."""

    countdown = "countdown"
    ready = "ready"
    play = "play"
    paused = "paused"
    finished = "finished"


@dataclass(frozen=True)
class RecordingStatus:
    """What the window shows, passed to ``on_frame`` once per frame before its events are read.

    ``episode`` counts from 1 (the episode in progress, or in the ``finished`` phase the one
    that just ended); ``step`` is its number of recorded steps;
    ``keys`` the names of the mapped keys held (as they count for the next step; none in the
    ``finished`` phase, where keys are ignored); ``countdown_frames`` the frames of countdown
    left (0 outside the countdown); ``kept`` and ``discarded`` count this
    recording's episodes.
    """

    phase: Phase
    episode: int
    episodes: int
    step: int
    keys: tuple[str, ...]
    countdown_frames: int
    kept: int
    discarded: int
    frame: int


@dataclass(frozen=True)
class RecordingSummary:
    """What was kept: ``episodes``, their ``steps`` and ``successes`` (episodes that reached the
    goal, i.e. terminated), and the ``discarded`` count (Backspace)."""

    episodes: int
    steps: int
    successes: int
    discarded: int

    @classmethod
    def of(cls, trajectories: Sequence[Trajectory], discarded: int) -> RecordingSummary:
        """The summary of ``trajectories`` with ``discarded`` episodes thrown away."""
        return cls(
            episodes=len(trajectories),
            steps=sum(len(t) for t in trajectories),
            successes=sum(bool(t.terminated) for t in trajectories),
            discarded=discarded,
        )

    def as_dict(self) -> dict[str, int]:
        """JSON-able form (the ``summary`` entry of the dataset's metadata)."""
        return {
            "episodes": self.episodes,
            "steps": self.steps,
            "successes": self.successes,
            "discarded": self.discarded,
        }

    def text(self) -> str:
        """One line: ``kept 3 episode(s), 412 steps, 2 reached the goal; 1 discarded``."""
        return (
            f"kept {self.episodes} episode(s), {self.steps} steps, {self.successes} reached the "
            f"goal; {self.discarded} discarded"
        )


@dataclass
class Recording:
    """What :func:`record_demonstrations` returns.

    Attributes:
        trajectories: the episodes recorded by this call (kept and saved), in order.
        summary: this call's :class:`RecordingSummary`.
        dataset_summary: the summary of the whole saved dataset (with ``--append``, the earlier
            episodes too); the metadata's ``summary``.
        warnings: why ``irlkit run --demos`` would refuse the saved dataset (none of its episodes
            reaches the goal, or it holds a single action), from the same check
            (:func:`irlkit.data.trajectory.demonstration_warnings`); empty when it would not.
        path: the file or folder written, or None when nothing was kept.
    """

    trajectories: list[Trajectory]
    summary: RecordingSummary
    dataset_summary: RecordingSummary
    warnings: list[str] = field(default_factory=list)
    path: Path | None = None


class Overlay:
    """The text panel and the countdown number, drawn with fonts made once.

    Each panel line keeps its rendered surface until its text changes, so a frame whose text is
    unchanged renders nothing. ``renders`` counts the texts rendered (for tests and profiling).
    """

    BACKGROUND = (24, 24, 32)
    COLOURS = ((240, 240, 240), (255, 214, 90), (140, 220, 140), (170, 170, 180))

    def __init__(self, width: int, height: int = PANEL_HEIGHT) -> None:
        pygame = import_pygame()
        pygame.font.init()
        self._pygame = pygame
        self.width = width
        self.height = height
        self.font = pygame.font.Font(None, 22)
        self.big = pygame.font.Font(None, 120)
        self._lines: dict[int, tuple[str, Any]] = {}
        self._big: tuple[str, Any] | None = None
        self.renders = 0

    def _text(self, i: int, text: str) -> Any:
        cached = self._lines.get(i)
        if cached is None or cached[0] != text:
            colour = self.COLOURS[min(i, len(self.COLOURS) - 1)]
            cached = (text, self.font.render(text, True, colour))
            self._lines[i] = cached
            self.renders += 1
        return cached[1]

    def draw_panel(self, screen: Any, lines: Sequence[str]) -> None:
        """Fill the panel (the top ``height`` pixels) and draw ``lines`` in it."""
        screen.fill(self.BACKGROUND, (0, 0, self.width, self.height))
        y = 6
        for i, text in enumerate(lines):
            screen.blit(self._text(i, text), (10, y))
            y += 21

    def draw_big(self, screen: Any, text: str, centre: tuple[int, int]) -> None:
        """Draw ``text`` large (the countdown's seconds), centred on ``centre``."""
        if self._big is None or self._big[0] != text:
            surf = self.big.render(text, True, (255, 214, 90))
            self._big = (text, surf)
            self.renders += 1
        surf = self._big[1]
        screen.blit(surf, surf.get_rect(center=centre))
