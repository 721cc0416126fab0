"""Tests for irlkit.data.recording and `irlkit record`, headless (SDL dummy video driver).

A scripted :class:`Player` stands in for the person: called once per frame (the recorder's
``on_frame`` hook) with what the window shows, it posts pygame key events as a person would
press and release keys; the recorder reads them in the same frame.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest

pygame = pytest.importorskip("pygame")

from irlkit.data import load_demonstrations  # noqa: E402
from irlkit.data.recording import (  # noqa: E402
    Phase,
    RecordingStatus,
    record_demonstrations,
)


@pytest.fixture(autouse=True)
def _headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")


class CutAfter(gym.Wrapper[Any, Any, Any, Any]):
    """Truncates attempt ``k`` (the k-th reset) after ``lengths[k]`` steps; ``crash_at=(k, t)``
    raises inside step ``t`` of attempt ``k``."""

    def __init__(
        self, env: gym.Env[Any, Any], lengths: list[int], crash_at: tuple[int, int] | None = None
    ) -> None:
        super().__init__(env)
        self.lengths = lengths
        self.crash_at = crash_at
        self.attempt = -1
        self.t = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.attempt += 1
        self.t = 0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        if self.crash_at == (self.attempt, self.t):
            raise RuntimeError("env crashed")
        obs, rew, term, trunc, info = self.env.step(action)
        self.t += 1
        return obs, rew, term, trunc or self.t == self.lengths[self.attempt], info


class Player:
    """Holds the keys for ``attempts[k][t]`` at step ``t`` of attempt ``k`` (kept + discarded
    episodes so far); in the ready phase presses the first action's key (Space for a no-op),
    releasing it first if it is still held. ``extra(player, status)`` may post more events.
    Every status seen is kept in ``seen``; after ``max_frames`` frames the window is closed."""

    KEYS: ClassVar[dict[int, str]] = {0: "K_LEFT", 2: "K_RIGHT"}

    def __init__(
        self,
        attempts: list[list[int]],
        extra: Callable[[Player, RecordingStatus], bool] | None = None,
        max_frames: int = 5000,
    ) -> None:
        self.attempts = attempts
        self.extra = extra
        self.max_frames = max_frames
        self.down: set[int] = set()
        self.seen: list[RecordingStatus] = []

    def post(self, kind: int, key: int) -> None:
        pygame.event.post(pygame.event.Event(kind, key=key))
        if kind == pygame.KEYDOWN:
            self.down.add(key)
        else:
            self.down.discard(key)

    def tap(self, key: int) -> None:
        self.post(pygame.KEYDOWN, key)
        self.post(pygame.KEYUP, key)

    def hold(self, action: int) -> None:
        want = {getattr(pygame, self.KEYS[action])} if action in self.KEYS else set()
        for key in self.down - want:
            self.post(pygame.KEYUP, key)
        for key in want - self.down:
            self.post(pygame.KEYDOWN, key)

    def __call__(self, st: RecordingStatus) -> None:
        self.seen.append(st)
        if st.frame >= self.max_frames:
            pygame.event.post(pygame.event.Event(pygame.QUIT))
            return
        if self.extra is not None and self.extra(self, st):
            return
        k = st.kept + st.discarded
        if k >= len(self.attempts):
            return
        acts = self.attempts[k]
        if st.phase == Phase.ready:
            first = acts[0]
            if first not in self.KEYS:
                self.hold(1)
                self.tap(pygame.K_SPACE)
            elif getattr(pygame, self.KEYS[first]) in self.down:
                self.hold(1)  # a person lifts the key still held and presses it again
            else:
                self.hold(first)
        elif st.phase == Phase.play and st.step < len(acts):
            self.hold(acts[st.step])


def _env(name: str, lengths: list[int], **kw: Any) -> CutAfter:
    return CutAfter(gym.make(name, render_mode="rgb_array"), lengths, **kw)


def _replay(name: str, seed: int, script: list[list[int]]) -> list[dict[str, np.ndarray]]:
    """What a plain env run gives for the same actions: the reference for the recording."""
    env = gym.make(name)
    out = []
    obs, _ = env.reset(seed=seed)
    for k, actions in enumerate(script):
        if k:
            obs, _ = env.reset()
        observations, rewards = [obs], []
        for a in actions:
            obs, r, _, _, _ = env.step(a)
            observations.append(obs)
            rewards.append(r)
        out.append({"obs": np.array(observations), "rews": np.array(rewards)})
    return out


def _record(name: str, out: Any, player: Player, lengths: list[int], **kw: Any) -> Any:
    kw.setdefault("fps", 1000)
    kw.setdefault("countdown", 0.005)
    kw.setdefault("episodes", len(lengths))
    return record_demonstrations(_env(name, lengths), out, on_frame=player, **kw)


@pytest.mark.parametrize(
    ("name", "out"), [("MountainCar-v0", "mc.npz"), ("Acrobot-v1", "./acro-demo-v0")]
)
def test_scripted_keys_give_the_recorded_actions(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str, out: str
) -> None:
    monkeypatch.chdir(tmp_path)
    script = [[0, 0, 2, 1, 2, 0, 1], [2, 2, 1, 0, 0, 1, 2, 2, 0]]
    lines: list[str] = []
    player = Player(script)
    rec = _record(name, out, player, [7, 9], seed=3, echo=lines.append)
    assert [t.actions.tolist() for t in rec.trajectories] == script
    demos = load_demonstrations(out)
    assert demos.env_id == name
    assert demos.metadata["synthetic"] is False and demos.metadata["source"] == "keyboard"
    assert demos.metadata["key_map"] == {"left": 0, "right": 2, "none": 1}
    assert demos.metadata["fps"] == 1000 and demos.metadata["countdown"] == 0.005
    assert [t.actions.tolist() for t in demos] == script
    for traj, ref in zip(demos, _replay(name, 3, script), strict=True):
        np.testing.assert_array_equal(traj.observations, ref["obs"])
        np.testing.assert_array_equal(traj.rewards, ref["rews"])  # type: ignore[arg-type]
        assert traj.truncated and not traj.terminated
    assert len(lines) == 2 and lines[1].startswith("episode 2/2: 9 steps")
    assert not pygame.display.get_init()
    # the keys shown are the keys the next step takes
    shown = [s.keys for s in player.seen if s.phase == Phase.play and s.kept == 0]
    names = {0: ("left",), 1: (), 2: ("right",)}
    assert shown == [names[a] for a in script[0][:-1]]


@pytest.mark.parametrize("countdown", [0.05, 0.0])
def test_countdown_and_a_key_held_from_before_start_nothing(
    tmp_path: Path, countdown: float
) -> None:
    """Keys pressed during the countdown, or still held from the last episode, neither start
    the episode nor count as its actions; a fresh press after the countdown does."""
    waited: dict[int, int] = {}
    held: list[bool] = []

    def lazy(p: Player, st: RecordingStatus) -> bool:
        if st.phase == Phase.countdown and st.kept == 0:
            p.hold(2)  # pressed (and held) while counting down
            return True
        if st.phase == Phase.ready and (countdown or st.kept):
            waited[st.kept] = waited.get(st.kept, 0) + 1
            if waited[st.kept] <= 30:  # 30 frames holding the old key, then as scripted
                held.append(pygame.K_RIGHT in p.down)
                return True
        return False

    script = [[2, 2, 2], [2, 1, 2, 2]]  # episode 1 ends with the right arrow held
    player = Player(script, extra=lazy)
    rec = _record(
        "MountainCar-v0", tmp_path / "c.npz", player, [3, 4], fps=200, countdown=countdown
    )
    assert [t.actions.tolist() for t in rec.trajectories] == script
    assert len(held) == (60 if countdown else 30) and all(held)
    n = round(countdown * 200)  # 10 frames of countdown, or none
    for k in (0, 1):
        counting = [s for s in player.seen if s.kept == k and s.phase == Phase.countdown]
        assert [s.countdown_frames for s in counting] == list(range(n, 0, -1))
        ready = [s for s in player.seen if s.kept == k and s.phase == Phase.ready]
        assert all(s.step == 0 and s.keys == () for s in ready)
        assert len(ready) > 30 or (k == 0 and not countdown)


@pytest.mark.parametrize("countdown", [0.04, 0.0])
def test_the_last_state_stays_on_screen_before_the_next_countdown(
    tmp_path: Path, countdown: float
) -> None:
    """An episode's last state is shown for min(FINAL_HOLD, countdown) seconds (the finished
    phase; none without a countdown), after the last episode too; keys pressed meanwhile do not
    start the next episode or count."""
    from irlkit.data.recording import FINAL_HOLD
    from irlkit.data.recording_parts import PANEL_HEIGHT

    fps = 200
    games: list[tuple[RecordingStatus, np.ndarray]] = []

    def look(p: Player, st: RecordingStatus) -> bool:
        shot = pygame.surfarray.array3d(pygame.display.get_surface()).swapaxes(0, 1)
        games.append((st, shot[PANEL_HEIGHT:]))
        if st.phase == Phase.finished:
            for key in (pygame.K_p, pygame.K_BACKSPACE, pygame.K_SPACE):
                p.tap(key)  # would pause, discard, start: ignored while the last state is shown
            p.hold(0)  # Left pressed and held (the episodes end on Right)
            return True
        return False

    script = [[0, 0, 2], [2, 2, 2, 2]]
    player = Player(script, extra=look)
    rec = _record(
        "MountainCar-v0", tmp_path / "h.npz", player, [3, 4], fps=fps, countdown=countdown
    )
    assert [t.actions.tolist() for t in rec.trajectories] == script  # the held key did not count
    assert rec.summary.discarded == 0 and rec.summary.episodes == 2
    assert not any(st.phase == Phase.paused for st, _ in games)
    held = [st for st, _ in games if st.phase in (Phase.finished, Phase.countdown) and st.kept]
    assert all(st.keys == () for st in held)  # the keys held at the end count for nothing
    hold = round(min(FINAL_HOLD, countdown) * fps)  # 8 frames, or none
    # on_frame sees each frame's status and the picture the frame before drew: the step that
    # ends an episode draws its last state, which the next ``hold`` frames (the finished phase)
    # keep on screen
    reference = gym.make("MountainCar-v0", render_mode="rgb_array")
    reference.reset(seed=0)
    for k, trajectory in enumerate(rec.trajectories):
        finished = [
            i for i, (st, _) in enumerate(games) if st.phase == Phase.finished and st.kept == k + 1
        ]
        assert len(finished) == hold
        if not hold:
            continue
        assert all(games[i][0].episode == k + 1 for i in finished)
        assert all(games[i][0].step == len(trajectory) for i in finished)
        reference.unwrapped.state = np.asarray(trajectory.observations[-1], dtype=np.float64)
        final = reference.render()
        assert all(np.array_equal(games[i][1], final) for i in finished)
        if k == 0:  # then the next start, counting down
            after = games[finished[-1] + 1]
            assert after[0].phase == Phase.countdown and not np.array_equal(after[1], final)
    assert not any(st.phase == Phase.finished for st, _ in games) or hold
    reference.close()


def test_space_starts_with_no_key(tmp_path: Path) -> None:
    player = Player([[1, 1, 0]])
    rec = _record("Acrobot-v1", tmp_path / "s.npz", player, [3])
    assert rec.trajectories[0].actions.tolist() == [1, 1, 0]


def test_pause_takes_no_steps(tmp_path: Path) -> None:
    script = [[2, 2, 2, 0, 0, 0, 2, 2]]
    state = {"paused_at": -1, "resumed": False}

    def pauser(p: Player, st: RecordingStatus) -> bool:
        if st.phase == Phase.play and st.step == 3 and state["paused_at"] < 0:
            p.tap(pygame.K_p)
            state["paused_at"] = st.frame
            return True
        if st.phase == Phase.paused:
            if st.frame - int(state["paused_at"]) >= 25 and not state["resumed"]:
                p.hold(script[0][st.step])
                p.tap(pygame.K_p)
                state["resumed"] = True
            else:
                p.hold(0 if st.frame % 2 else 2)  # keys pressed while paused take no step
            return True
        return False

    player = Player(script, extra=pauser)
    rec = _record("MountainCar-v0", tmp_path / "p.npz", player, [8], seed=5)
    paused = [s for s in player.seen if s.phase == Phase.paused]
    assert len(paused) >= 24 and {s.step for s in paused} == {3}
    assert rec.trajectories[0].actions.tolist() == script[0]
    ref = _replay("MountainCar-v0", 5, script)[0]
    np.testing.assert_array_equal(rec.trajectories[0].observations, ref["obs"])


def test_losing_focus_pauses(tmp_path: Path) -> None:
    state = {"lost": False, "seen_paused": 0}

    def unfocus(p: Player, st: RecordingStatus) -> bool:
        if st.phase == Phase.play and st.step == 2 and not state["lost"]:
            pygame.event.post(pygame.event.Event(pygame.WINDOWFOCUSLOST))
            state["lost"] = True
            return True
        if st.phase == Phase.paused:
            state["seen_paused"] += 1
            if state["seen_paused"] == 5:
                p.tap(pygame.K_p)
            return True
        return False

    player = Player([[2, 2, 2, 2]], extra=unfocus)
    rec = _record("MountainCar-v0", tmp_path / "f.npz", player, [4])
    assert state["seen_paused"] == 5
    assert rec.trajectories[0].actions.tolist() == [2, 2, 2, 2]


def test_backspace_discards_the_episode_in_progress(tmp_path: Path) -> None:
    attempts = [[2, 2, 2, 2, 2, 2, 2, 2], [0, 0, 1], [2, 1, 2, 2], [0, 0]]
    discarded_at = {0: 4, 2: 1}  # attempt -> step at which Backspace is pressed

    def discarder(p: Player, st: RecordingStatus) -> bool:
        k = st.kept + st.discarded
        if st.phase == Phase.play and discarded_at.get(k) == st.step:
            p.tap(pygame.K_BACKSPACE)
            return True
        return False

    player = Player(attempts, extra=discarder)
    out = tmp_path / "d.npz"
    lines: list[str] = []
    rec = _record("Acrobot-v1", out, player, [8, 3, 4, 2], episodes=2, seed=7, echo=lines.append)
    assert [t.actions.tolist() for t in rec.trajectories] == [[0, 0, 1], [0, 0]]
    assert rec.summary.as_dict() == {"episodes": 2, "steps": 5, "successes": 0, "discarded": 2}
    demos = load_demonstrations(out)
    assert demos.metadata["summary"] == rec.summary.as_dict()
    assert [t.metadata["episode"] for t in demos] == [0, 1]
    # a discard draws a new start: the kept episodes are the 2nd and 4th resets of the stream
    ref = _replay("Acrobot-v1", 7, [[], [0, 0, 1], [], [0, 0]])
    np.testing.assert_array_equal(demos.trajectories[0].observations, ref[1]["obs"])
    np.testing.assert_array_equal(demos.trajectories[1].observations, ref[3]["obs"])
    assert any(line.startswith("episode 1/2 discarded after 4 steps") for line in lines)
    countdowns = [s for s in player.seen if s.phase == Phase.countdown]
    assert {s.kept + s.discarded for s in countdowns} == {0, 1, 2, 3}  # each attempt counts down


def test_escape_keeps_finished_episodes(tmp_path: Path) -> None:
    def quitter(p: Player, st: RecordingStatus) -> bool:
        if st.kept == 1 and st.phase == Phase.play and st.step == 2:
            p.post(pygame.KEYDOWN, pygame.K_ESCAPE)
            return True
        return False

    out = tmp_path / "e.npz"
    lines: list[str] = []
    player = Player([[2, 2], [0, 0, 0, 0]], extra=quitter)
    rec = _record("MountainCar-v0", out, player, [2, 4], episodes=3, echo=lines.append)
    assert [t.actions.tolist() for t in load_demonstrations(out)] == [[2, 2]]
    assert rec.summary.episodes == 1 and rec.summary.steps == 2
    assert lines[-1] == "the episode in progress (2 steps) was not kept"
    assert not pygame.display.get_init()


def test_discard_after_the_last_save_updates_the_metadata(tmp_path: Path) -> None:
    def late(p: Player, st: RecordingStatus) -> bool:
        if st.kept == 1 and st.phase == Phase.play and st.step == 1:
            if st.discarded == 0:
                p.tap(pygame.K_BACKSPACE)
            else:
                pygame.event.post(pygame.event.Event(pygame.QUIT))
            return True
        return False

    out = tmp_path / "l.npz"
    player = Player([[2, 2], [0, 0, 0], [0, 0, 0]], extra=late)
    _record("MountainCar-v0", out, player, [2, 3, 3], episodes=3)
    meta = load_demonstrations(out).metadata["summary"]
    assert meta == {"episodes": 1, "steps": 2, "successes": 0, "discarded": 1}


def test_overlay_is_drawn_and_text_rendered_once_per_change(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    counts = {"fonts": 0, "renders": 0}
    base = pygame.font.Font

    class CountingFont(base):  # type: ignore[misc, valid-type]
        def __init__(self, *a: Any) -> None:
            counts["fonts"] += 1
            super().__init__(*a)

        def render(self, *a: Any, **kw: Any) -> Any:
            counts["renders"] += 1
            return super().render(*a, **kw)

    monkeypatch.setattr(pygame.font, "Font", CountingFont)
    flip = pygame.display.flip

    def counting_flip() -> None:
        counts["flips"] = counts.get("flips", 0) + 1
        flip()

    monkeypatch.setattr(pygame.display, "flip", counting_flip)
    during: dict[str, int] = {}
    shots: list[np.ndarray] = []

    def watch(p: Player, st: RecordingStatus) -> bool:
        if st.phase == Phase.play and st.step == 2 and "pause" not in during:
            p.tap(pygame.K_p)
            during["pause"] = st.frame
            return True
        if st.phase == Phase.paused:
            if st.frame - during["pause"] == 2:
                during["before"] = counts["renders"]
                during["flips_before"] = counts["flips"]
            if st.frame - during["pause"] == 40:
                during["after"] = counts["renders"]
                during["flips_after"] = counts["flips"]
                shots.append(pygame.surfarray.array3d(pygame.display.get_surface()))
                p.tap(pygame.K_p)
            return True
        return False

    player = Player([[2, 2, 2, 2]], extra=watch)
    env = _env("MountainCar-v0", [4])
    record_demonstrations(
        env, tmp_path / "o.npz", episodes=1, fps=1000, countdown=0.005, on_frame=player
    )
    assert counts["fonts"] == 2  # the panel's font and the countdown's, made once
    assert during["after"] == during["before"]  # 38 paused frames with unchanged text: none
    assert during["flips_after"] == during["flips_before"]  # nor a redraw of the window
    assert counts["renders"] < 40
    shot = shots[0].swapaxes(0, 1)  # (height, width, 3)
    from irlkit.data.recording_parts import PANEL_HEIGHT, Overlay

    panel, image = shot[:PANEL_HEIGHT], shot[PANEL_HEIGHT:]
    assert image.shape[:2] == (400, 600)  # MountainCar's frame under the panel
    text = np.any(panel != np.array(Overlay.BACKGROUND), axis=-1)
    assert text.mean() > 0.02  # lines of text drawn in the panel
    assert np.any(image != image[0, 0])  # the game is drawn below it


def test_crash_mid_episode_keeps_finished_episodes(tmp_path: Path) -> None:
    out = tmp_path / "crash.npz"
    script = [[2, 2, 0, 1], [0, 0, 0, 0, 0, 0]]
    env = _env("MountainCar-v0", [4, 6], crash_at=(1, 3))
    with pytest.raises(RuntimeError, match="env crashed"):
        record_demonstrations(
            env, out, episodes=3, fps=1000, countdown=0.005, on_frame=Player(script)
        )
    demos = load_demonstrations(out)
    assert [t.actions.tolist() for t in demos] == [[2, 2, 0, 1]]
    assert demos.metadata["summary"]["episodes"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["crash.npz"]
    assert not pygame.display.get_init()


CHILD = """
import sys
import gymnasium as gym
import pygame
from irlkit.data.recording import Phase, record_demonstrations


class Cut(gym.Wrapper):
    resets = steps = 0

    def reset(self, **kw):
        self.resets, self.steps = self.resets + 1, 0
        return self.env.reset(**kw)

    def step(self, a):
        obs, r, term, trunc, info = self.env.step(a)
        self.steps += 1
        return obs, r, term, trunc or (self.resets == 1 and self.steps == 5), info


def press(st):
    if st.phase == Phase.ready:
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_RIGHT))


env = Cut(gym.make("MountainCar-v0", render_mode="rgb_array"))
rec = record_demonstrations(
    env, sys.argv[1], episodes=3, fps=50, countdown=0, on_frame=press, echo=print
)
print("returned", rec.summary.text(), flush=True)
"""


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_a_signal_mid_episode_keeps_the_finished_ones(tmp_path: Path, sig: str) -> None:
    """The recorder in its own process, signalled during its second episode: the first is in
    the file (SIGKILL: saved when it ended; SIGTERM: SDL turns it into a window close, so the
    recording ends as with Esc)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "sig.npz"
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(out)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120  # the child imports and starts in a few seconds
    while not out.exists() and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # 25 frames into the second episode (195 steps, 3.9 s at 50 fps)
    child.send_signal(getattr(signal, sig))
    stdout, stderr = child.communicate(timeout=60)
    assert out.exists(), stdout + stderr
    demos = load_demonstrations(out)
    assert [len(t) for t in demos] == [5], stdout + stderr
    assert demos.metadata["summary"]["episodes"] == 1
    if sig == "SIGTERM":
        assert child.returncode == 0, stderr
        assert "was not kept" in stdout and "returned kept 1 episode(s), 5 steps" in stdout
    else:
        assert child.returncode == -signal.SIGKILL
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sig.npz"]


def test_append_and_refuse_existing(tmp_path: Path) -> None:
    out = tmp_path / "a.npz"

    def rec(script: list[list[int]], **kw: Any) -> Any:
        lengths = [len(s) for s in script]
        return _record("Acrobot-v1", out, Player(script), lengths, **kw)

    rec([[0, 2]])
    with pytest.raises(FileExistsError, match="--append"):
        rec([[1]])
    second = rec([[1, 1, 0]], append=True)
    demos = load_demonstrations(out)
    assert [t.actions.tolist() for t in demos] == [[0, 2], [1, 1, 0]]
    assert [t.metadata["episode"] for t in demos] == [0, 1]
    assert second.summary.episodes == 1 and second.dataset_summary.episodes == 2
    assert demos.metadata["summary"]["steps"] == 5


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        record_demonstrations(gym.make("Acrobot-v1"), tmp_path / "x.npz", episodes=1)
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        record_demonstrations(_env("Acrobot-v1", [1]), tmp_path / "x.npz", episodes=0)
    with pytest.raises(ValueError, match="countdown must be a finite number of seconds >= 0"):
        record_demonstrations(
            _env("Acrobot-v1", [1]), tmp_path / "x.npz", episodes=1, countdown=float("inf")
        )
    with pytest.raises(ValueError, match="countdown must be a finite number"):
        record_demonstrations(_env("Acrobot-v1", [1]), tmp_path / "x.npz", episodes=1, countdown=-1)


def test_default_speed_is_the_documented_one(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    from typer.testing import CliRunner

    from irlkit.cli import app
    from irlkit.data.recording import PLAY_FPS
    from irlkit.experts import HUMAN_DEFAULTS

    # a 0.25 s reaction spans the human-like demonstrator's delay
    for task, env_id in (("mountaincar", "MountainCar-v0"), ("acrobot", "Acrobot-v1")):
        assert PLAY_FPS[env_id] * 0.25 == HUMAN_DEFAULTS[task].delay
    raw = CliRunner().invoke(app, ["record", "--help"]).output
    help_text = " ".join(raw.replace("│", " ").split())
    assert "16 for mountaincar" in help_text and "8 for acrobot" in help_text
    seen: list[int] = []

    class Clock:
        def tick(self, fps: int = 0) -> int:
            seen.append(fps)
            return 0

    monkeypatch.setattr(pygame.time, "Clock", Clock)
    rec = record_demonstrations(
        _env("Acrobot-v1", [3]),
        tmp_path / "v.npz",
        episodes=1,
        countdown=0,
        on_frame=Player([[2] * 3]),
    )
    assert set(seen) == {8} and load_demonstrations(tmp_path / "v.npz").metadata["fps"] == 8
    assert rec.trajectories[0].actions.tolist() == [2, 2, 2]


def _scripted_cli(monkeypatch: pytest.MonkeyPatch, attempts: list[list[int]]) -> None:
    """`irlkit record` with the display check passed (the dummy driver stands in) and the
    scripted player at the keyboard."""
    from irlkit.data import recording

    monkeypatch.setattr(recording, "check_display", lambda: None)
    real = recording.record_demonstrations
    monkeypatch.setattr(
        recording,
        "record_demonstrations",
        lambda *a, **kw: real(*a, **kw, on_frame=Player(attempts)),
    )


def test_cli_record_noop_episodes_warns_as_run_refuses(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from typer.testing import CliRunner

    from irlkit.cli import app

    _scripted_cli(monkeypatch, [[1, 1, 1, 1], [1, 1, 1, 1]])
    out = tmp_path / "cli.npz"
    result = CliRunner().invoke(
        app,
        [
            *("record", "acrobot", "--episodes", "2", "--out", str(out)),
            *("--seed", "1", "--fps", "1000", "--max-steps", "4", "--countdown", "0"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "episode 2/2" in result.output
    assert "summary: kept 2 episode(s), 8 steps, 0 reached the goal; 0 discarded" in result.output
    demos = load_demonstrations(out, env_id="Acrobot-v1")
    assert [t.actions.tolist() for t in demos] == [[1, 1, 1, 1], [1, 1, 1, 1]]
    assert all(t.truncated for t in demos)
    assert demos.metadata["summary"] == {
        "episodes": 2,
        "steps": 8,
        "successes": 0,
        "discarded": 0,
    }
    expected = [
        "none of the 2 demonstrated episodes reaches the goal",
        "the demonstrations hold a single action (1) in all 8 steps",
    ]
    for text in expected:
        assert f"warning: {text}" in result.output
    assert "refuses these demonstrations unless --force" in result.output
    # irlkit run --demos refuses them with the same words
    run = CliRunner().invoke(app, ["run", "acrobot", "--demos", str(out)])
    assert run.exit_code != 0
    flat = " ".join(run.output.split())
    for text in expected:
        assert text in flat
    bad = CliRunner().invoke(app, ["record", "cartpole", "--out", str(tmp_path / "c.npz")])
    assert bad.exit_code != 0


def test_cli_record_good_play_names_the_next_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from typer.testing import CliRunner

    from irlkit.cli import app

    _scripted_cli(monkeypatch, [[2, 0, 2]])
    out = tmp_path / "good.npz"
    args = ["record", "mountaincar", "--episodes", "1", "--out", str(out), "--fps", "1000"]
    result = CliRunner().invoke(app, [*args, "--max-steps", "3", "--countdown", "0"])
    assert result.exit_code == 0, result.output
    # never reaching the goal is still warned about; the held action is not
    assert "single action" not in result.output
    assert "none of the 1 demonstrated episodes reaches the goal" in result.output


def test_cli_record_nothing_kept(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from typer.testing import CliRunner

    from irlkit.cli import app
    from irlkit.data import recording

    def escape(st: RecordingStatus) -> None:
        if st.phase == Phase.ready:
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE))

    monkeypatch.setattr(recording, "check_display", lambda: None)
    real = recording.record_demonstrations
    monkeypatch.setattr(
        recording, "record_demonstrations", lambda *a, **kw: real(*a, **kw, on_frame=escape)
    )
    out = tmp_path / "n.npz"
    args = ["record", "acrobot", "--out", str(out), "--fps", "1000", "--countdown", "0.01"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "summary: kept 0 episode(s), 0 steps" in result.output
    assert "nothing was saved" in result.output and not out.exists()


def test_missing_pygame_gives_install_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from irlkit.data.recording import import_pygame

    monkeypatch.setitem(sys.modules, "pygame", None)
    with pytest.raises(ImportError, match=r"pip install 'irlkit\[record\]'"):
        import_pygame()


def test_cli_record_refuses_to_start_without_a_display(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from irlkit.cli import app

    out = tmp_path / "none.npz"
    result = CliRunner().invoke(app, ["record", "acrobot", "--out", str(out)])
    assert result.exit_code == 2
    assert "error: no display: SDL_VIDEODRIVER=dummy" in result.output
    assert not out.exists()
    inf = CliRunner().invoke(app, ["record", "acrobot", "--out", str(out), "--countdown", "inf"])
    assert inf.exit_code == 2 and "error: --countdown must be a finite number" in inf.output


def test_check_display_rules() -> None:
    from irlkit.data.recording import NoDisplayError, check_display

    check_display({"DISPLAY": ":0"}, "linux", answers=lambda display: True)
    check_display({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    check_display({}, "darwin")
    check_display({"SDL_VIDEODRIVER": "kmsdrm"}, "linux")
    with pytest.raises(NoDisplayError, match="neither DISPLAY nor WAYLAND_DISPLAY"):
        check_display({}, "linux")
    with pytest.raises(NoDisplayError, match="SDL_VIDEODRIVER=offscreen"):
        check_display({"SDL_VIDEODRIVER": "offscreen", "DISPLAY": ":0"}, "linux")


def test_a_roll_over_from_one_arrow_to_the_other_records_the_new_one(tmp_path: Path) -> None:
    """Both arrows held: the one pressed last counts (a person presses the new arrow before
    lifting the old one); no key still gives the no-op."""
    left, right = pygame.K_LEFT, pygame.K_RIGHT
    plan = {3: [(pygame.KEYDOWN, right)], 6: [(pygame.KEYUP, left)], 8: [(pygame.KEYDOWN, left)]}
    plan |= {10: [(pygame.KEYUP, right)], 12: [(pygame.KEYUP, left)]}

    def roll(p: Player, st: RecordingStatus) -> bool:
        if st.phase != Phase.play:
            return False
        for kind, key in plan.get(st.step, []):
            p.post(kind, key)
        return True

    player = Player([[0]], extra=roll)
    rec = _record("MountainCar-v0", tmp_path / "r.npz", player, [14])
    # L held; R pressed over it at step 3, L lifted at 6; L pressed over R at 8, R lifted at 10
    assert rec.trajectories[0].actions.tolist() == [0] * 3 + [2] * 5 + [0] * 4 + [1] * 2
