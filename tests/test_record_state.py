"""The recorder's phase machine, frame by frame, without pygame or a window."""

from __future__ import annotations

from irlkit.data.recording_parts import Phase
from irlkit.data.recording_state import Key, KeyState, PhaseMachine

LEFT, RIGHT, SPACE, P, BACK = 1, 2, 3, 4, 5


def _machine(countdown: int = 2, hold: int = 2) -> PhaseMachine:
    machine = PhaseMachine(countdown, hold, KeyState({(LEFT,): 0, (RIGHT,): 2}, noop=1))
    machine.new_episode()
    return machine


def test_countdown_then_ready_then_play_on_a_mapped_key() -> None:
    m = _machine()
    assert m.phase == Phase.countdown
    assert not m.press(LEFT, Key.other) and not m.keys.pressed  # ignored, not held
    assert m.tick() == "" and m.phase == Phase.countdown
    assert m.tick() == "" and m.phase == Phase.ready
    m.press(SPACE + 10, Key.other)  # an unmapped key does not start it
    assert m.phase == Phase.ready
    m.press(RIGHT, Key.other)
    assert m.phase == Phase.play and m.keys.action() == 2
    assert m.tick() == "step"


def test_space_starts_and_p_pauses_and_resumes() -> None:
    m = _machine(countdown=0)
    assert m.phase == Phase.ready  # no countdown: waits at once
    m.press(SPACE, Key.start)
    assert m.phase == Phase.play and m.keys.action() == 1
    m.press(P, Key.pause)
    assert m.phase == Phase.paused and m.tick() == ""
    m.press(P, Key.pause)
    assert m.phase == Phase.play


def test_losing_focus_pauses_only_play() -> None:
    m = _machine(countdown=0)
    m.focus_lost()
    assert m.phase == Phase.ready and not m.auto_paused
    m.press(SPACE, Key.start)
    m.focus_lost()
    assert m.phase == Phase.paused and m.auto_paused
    m.press(P, Key.pause)
    assert m.phase == Phase.play and not m.auto_paused


def test_backspace_discards_in_play_and_pause_but_not_in_the_countdown() -> None:
    m = _machine()
    assert not m.press(BACK, Key.discard)
    m.tick()
    m.tick()
    m.press(SPACE, Key.start)
    assert m.press(BACK, Key.discard)
    m.press(P, Key.pause)
    assert m.press(BACK, Key.discard)


def test_the_last_state_is_held_then_the_next_episode_comes() -> None:
    m = _machine(countdown=1, hold=2)
    m.tick()
    m.press(LEFT, Key.other)
    assert m.episode_over() and m.phase == Phase.finished and not m.keys.pressed
    m.press(RIGHT, Key.other)  # ignored while the last state is shown
    assert not m.keys.pressed
    assert m.tick() == "" and m.tick() == "next"
    m.new_episode()
    assert m.phase == Phase.countdown and m.countdown_left == 1


def test_without_a_hold_the_next_episode_comes_at_once() -> None:
    m = _machine(hold=0)
    assert not m.episode_over()
