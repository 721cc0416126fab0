"""The recorder's key state and phase machine (:mod:`irlkit.data.recording`), without pygame.

:class:`KeyState` is the mapped keys held, in the order they were pressed, and the action of
that set; :class:`PhaseMachine` is an episode's phases, frame by frame: the countdown, the
wait for a start key, play and pause, and the hold on the last state. Both take key codes and
key kinds (any integers and :class:`Key`), so their rules are testable without a display.
"""

from __future__ import annotations

from enum import StrEnum

from irlkit.data.recording_parts import Phase

__all__ = ["Key", "KeyState", "PhaseMachine"]


class Key(StrEnum):
    """What a pressed key means to the phases (the recorder maps pygame's codes to these)."""

    start = "start"  # Space: starts an episode without a key held
    pause = "pause"  # P
    discard = "discard"  # Backspace
    other = "other"  # an arrow, or anything else


class KeyState:
    """The mapped keys held and their action.

    Args:
        keymap: ``{keys: action}``; a set of keys held at once maps to its action (the keys in
            any order).
        noop: the action when no mapped key (or set) is held.
    """

    def __init__(self, keymap: dict[tuple[int, ...], int], noop: int) -> None:
        self.keymap = {tuple(sorted(k)): a for k, a in keymap.items()}
        self.relevant = frozenset(k for keys in keymap for k in keys)
        self.noop = noop
        self.pressed: set[int] = set()
        self.order: list[int] = []  # the held mapped keys, the last pressed last

    def press(self, key: int) -> bool:
        """``key`` went down; whether it is a mapped key (an unmapped one is not held)."""
        if key not in self.relevant:
            return False
        self.pressed.add(key)
        if key in self.order:
            self.order.remove(key)
        self.order.append(key)
        return True

    def release(self, key: int) -> None:
        """``key`` went up."""
        self.pressed.discard(key)
        if key in self.order:
            self.order.remove(key)

    def forget(self) -> None:
        """Keys held now count for nothing until they are released and pressed again."""
        self.pressed.clear()
        self.order.clear()

    def action(self) -> int:
        """The action of the keys held: the key map's for the set, else (a set it does not
        name, such as both arrows) the one of the mapped key pressed last, else the no-op."""
        held = tuple(sorted(self.pressed))
        if held in self.keymap:
            return self.keymap[held]
        for key in reversed(self.order):
            if key in self.pressed and (key,) in self.keymap:
                return self.keymap[(key,)]
        return self.noop


class PhaseMachine:
    """An episode's phases: countdown (``countdown`` frames) -> ready (until a mapped key or
    Space) -> play <-> paused (P, or the window losing focus) -> finished (the last state held
    ``hold`` frames) -> the next episode's countdown. Keys pressed in the countdown or while the
    last state is held are ignored and not held; the held keys are forgotten when an episode
    begins, when the countdown ends and when an episode ends.
    """

    def __init__(self, countdown: int, hold: int, keys: KeyState) -> None:
        self.countdown_total = countdown
        self.hold_total = hold
        self.keys = keys
        self.phase = Phase.countdown
        self.countdown_left = countdown
        self.hold_left = 0
        self.auto_paused = False

    def new_episode(self) -> None:
        """A new episode: its countdown (or, without one, the wait for a start key)."""
        self.phase = Phase.countdown if self.countdown_total > 0 else Phase.ready
        self.countdown_left = self.countdown_total
        self.keys.forget()  # keys held from before do not count until pressed again
        self.auto_paused = False

    def press(self, code: int, kind: Key) -> bool:
        """A key went down; True when it discards the episode in progress (Backspace)."""
        if self.phase in (Phase.countdown, Phase.finished):
            return False  # ignored, and not held: it must be pressed again after the countdown
        mapped = self.keys.press(code)
        if self.phase == Phase.ready:
            if mapped or kind == Key.start:
                self.phase = Phase.play
        elif kind == Key.pause:
            self.phase = Phase.play if self.phase == Phase.paused else Phase.paused
            self.auto_paused = False
        elif kind == Key.discard:
            return True
        return False

    def focus_lost(self) -> None:
        """The window lost focus: play pauses."""
        if self.phase == Phase.play:
            self.phase = Phase.paused
            self.auto_paused = True

    def tick(self) -> str:
        """One frame: ``"step"`` when the env is to take a step, ``"next"`` when the last
        state's hold is over (the next episode or the end), else ``""``."""
        if self.phase == Phase.finished:
            self.hold_left -= 1
            return "next" if self.hold_left <= 0 else ""
        if self.phase == Phase.countdown:
            self.countdown_left -= 1
            if self.countdown_left <= 0:
                self.phase = Phase.ready
                self.keys.forget()
            return ""
        return "step" if self.phase == Phase.play else ""

    def episode_over(self) -> bool:
        """The episode ended: True while its last state is to be held, False when the next
        episode (or the end) comes at once."""
        self.hold_left = self.hold_total
        if self.hold_left > 0:
            self.phase = Phase.finished  # the last state, just rendered, stays on screen
            self.keys.forget()  # keys still held count for nothing now, nor in the next one
            return True
        return False
