"""Tests for scripts/play_window.py, the closed-loop player that sees only the recorder's window.

The X side (Xvfb, xdotool, mss) is exercised by running the script; here, on SDL's dummy driver,
its eyes and decisions (:class:`ScreenPlayer`) play the real recorder window from its pixels
(the display surface, read at every frame through the recorder's ``on_frame`` hook), with the
keys it wants posted as pygame events.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest

pygame = pytest.importorskip("pygame")

from irlkit.data.recording import PLAY_FPS, Overlay, record_demonstrations  # noqa: E402
from irlkit.data.recording_parts import PANEL_HEIGHT  # noqa: E402
from irlkit.experts import strategy_keys  # noqa: E402

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "play_window.py"


def _load() -> Any:
    spec = importlib.util.spec_from_file_location("play_window", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["play_window"] = module
    spec.loader.exec_module(module)
    return module


pw = _load()


@pytest.fixture(autouse=True)
def _headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")


def test_the_player_reads_the_recorders_own_layout() -> None:
    assert pw.PANEL == PANEL_HEIGHT
    assert pw.PANEL_COLOUR == Overlay.BACKGROUND
    assert {pw.FPS[k] for k in ("mountaincar", "acrobot")} == {
        PLAY_FPS["MountainCar-v0"],
        PLAY_FPS["Acrobot-v1"],
    }
    assert pw.FPS["mountaincar"] == PLAY_FPS["MountainCar-v0"]
    assert pw.FPS["acrobot"] == PLAY_FPS["Acrobot-v1"]


@pytest.mark.parametrize("task", ["mountaincar", "acrobot"])
def test_decide_is_the_human_like_strategy(task: str) -> None:
    moves = np.array([-0.5, -1e-4, 0.0, 1e-4, 0.5])
    states = np.zeros((moves.size, 4 if task == "acrobot" else 2))  # the env states
    states[:, -1] = moves  # MountainCar's velocity, Acrobot's dtheta2
    assert [pw.decide(task, m) for m in moves] == strategy_keys(task, states).tolist()


def test_car_position_from_the_picture() -> None:
    env = gym.make("MountainCar-v0", render_mode="rgb_array")
    env.reset(seed=0)
    errors = []
    for x in np.linspace(-1.2, 0.5, 120):
        env.unwrapped.state = np.array([x, 0.0])
        errors.append(pw.car_position(env.render()) - x)
    env.close()
    assert np.max(np.abs(errors)) < 0.006  # 2 pixels of 600
    assert pw.car_position(np.full((400, 600, 3), 255, np.uint8)) is None


def test_acrobot_angles_from_the_picture() -> None:
    env = gym.make("Acrobot-v1", render_mode="rgb_array")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    e1, e2 = [], []
    for th1, th2 in rng.uniform(-math.pi, math.pi, (300, 2)):
        env.unwrapped.state = np.array([th1, th2, 0.0, 0.0])
        got = pw.acrobot_angles(env.render())
        assert got is not None
        e1.append(pw.wrap(got[0] - th1))
        e2.append(pw.wrap(got[1] - th2))
    env.close()
    e1, e2 = np.abs(e1), np.abs(e2)
    assert e1.max() < 0.02
    assert np.median(e2) < 0.02 and np.percentile(e2, 95) < 0.1 and e2.max() < 0.4
    assert pw.acrobot_angles(np.full((500, 500, 3), 255, np.uint8)) is None


class WindowPlayer:
    """Reads the recorder's display surface at every frame, hands it to the script's
    ScreenPlayer and posts the keys it wants; checks what it read against the env's state."""

    KEYS: ClassVar[dict[str, int]] = {"Left": pygame.K_LEFT, "Right": pygame.K_RIGHT}

    def __init__(self, task: str, env: gym.Env[Any, Any], delay: int = 0) -> None:
        self.player = pw.ScreenPlayer(task, delay)
        self.env = env.unwrapped
        self.held: str | None = None
        self.countdown_seen: list[tuple[bool, bool]] = []
        self.errors: list[float] = []

    def __call__(self, status: Any) -> None:
        surface = pygame.display.get_surface()
        if surface is None:
            return
        rgb = pygame.surfarray.array3d(surface).swapaxes(0, 1)
        bgra = np.dstack([rgb[:, :, ::-1], np.full(rgb.shape[:2], 255, np.uint8)])
        bgra = np.ascontiguousarray(bgra)
        if not self.player.look(bgra, status.frame / 100):
            return
        game = rgb[PANEL_HEIGHT:]
        self.countdown_seen.append((status.phase == "countdown", pw.countdown_visible(game)))
        seen = pw.estimate(self.player.task, game)
        if status.phase == "play" and seen is not None:
            true = np.asarray(self.env.state)[: seen.size]
            self.errors.append(float(np.max(np.abs(pw.wrap(seen - true)))))
        if self.player.want != self.held:
            if self.held:
                pygame.event.post(pygame.event.Event(pygame.KEYUP, key=self.KEYS[self.held]))
            if self.player.want:
                key = self.KEYS[self.player.want]
                pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key))
            self.held = self.player.want


@pytest.mark.parametrize(
    ("task", "env_id", "episodes"),
    [("mountaincar", "MountainCar-v0", 2), ("acrobot", "Acrobot-v1", 1)],
)
def test_the_screen_player_plays_the_recorder_window_to_the_goal(
    tmp_path: Path, task: str, env_id: str, episodes: int
) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    player = WindowPlayer(task, env)
    rec = record_demonstrations(
        env,
        tmp_path / "play.npz",
        episodes=episodes,
        seed=0,
        fps=200,
        countdown=0.1,
        on_frame=player,
    )
    env.close()
    assert rec.summary.episodes == episodes
    assert rec.summary.successes == episodes  # the strategy from the pixels reaches the goal
    assert not rec.warnings
    log = player.player.log
    assert log.episodes_started == episodes and log.unreadable_frames == 0
    # every picture of play was seen, the last step's too (held on screen before the next
    # countdown); the last episode's count is still open when the window closes
    seen = [*log.play_frames, player.player.frames]
    assert seen == [len(t) for t in rec.trajectories]
    # frame intervals only between pictures of play, none across the hold or the countdown
    assert len(log.frame_intervals) == sum(len(t) - 1 for t in rec.trajectories)
    assert all(shown == read for shown, read in player.countdown_seen)
    assert any(shown for shown, _ in player.countdown_seen)
    assert max(player.errors) < (0.006 if task == "mountaincar" else 0.4)
    # more than one key was used, and held for runs of frames as a person does
    acts = np.concatenate([t.actions for t in rec.trajectories])
    assert set(np.unique(acts).tolist()) == {0, 2}
    assert np.count_nonzero(np.diff(acts)) < acts.size / 3


RECORDINGS = Path(__file__).resolve().parents[1] / "data" / "recordings"


@pytest.mark.parametrize(
    ("name", "env_id"),
    [
        ("mountaincar-window", "MountainCar-v0"),
        ("acrobot-window", "Acrobot-v1"),
        ("acrobot-window-delay2", "Acrobot-v1"),
    ],
)
def test_the_committed_window_recordings(name: str, env_id: str) -> None:
    """data/recordings: what scripts/play_window.py recorded through the real window (the
    README's numbers come from its report beside each file)."""
    import json

    from irlkit.data import load_demonstrations
    from irlkit.data.recording import COUNTDOWN, RecordingSummary
    from irlkit.data.trajectory import demonstration_warnings

    demos = load_demonstrations(RECORDINGS / f"{name}.npz", env_id=env_id)
    report = json.loads((RECORDINGS / f"{name}.play.json").read_text())
    meta = demos.metadata
    assert meta["synthetic"] is False and meta["source"] == "keyboard"
    assert meta["fps"] == PLAY_FPS[env_id] == report["fps"]  # the recorder's default speed
    assert meta["countdown"] == COUNTDOWN and meta["seed"] == 0
    summary = RecordingSummary.of(demos.trajectories, 0).as_dict()
    assert meta["summary"] == summary == report["summary"]
    assert demonstration_warnings(demos, 3) == [] == report["warnings"]
    lengths = [len(t) for t in demos.trajectories]
    assert lengths == report["lengths"] and len(lengths) == report["episodes"]
    assert summary["successes"] == report["successes"]
    assert np.mean(lengths) == pytest.approx(report["mean_length"])
    # the player saw every picture of play but each episode's last (replaced by the next start)
    assert report["player"]["steps_recorded_minus_seen"] == [1] * len(lengths)


def test_a_delayed_player_reacts_that_many_steps_late(tmp_path: Path) -> None:
    """--delay 2: decisions on the picture 2 frames old; the recording shows it (the steps after
    each change of the strategy's key before the recording follows), and Acrobot still swings
    up (Acrobot: its angles read to a hundredth of a radian, MountainCar's car to a pixel)."""
    from irlkit.data import load_demonstrations

    env = gym.make("Acrobot-v1", render_mode="rgb_array")
    player = WindowPlayer("acrobot", env, delay=2)
    rec = record_demonstrations(
        env, tmp_path / "late.npz", episodes=1, seed=0, fps=200, countdown=0.1, on_frame=player
    )
    env.close()
    assert rec.summary.successes == 1
    delays = pw.reaction_delays("acrobot", load_demonstrations(tmp_path / "late.npz"))
    assert len(delays) >= 5 and np.median(delays) == 2
    with pytest.raises(ValueError, match="delay"):
        pw.ScreenPlayer("acrobot", -1)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--delay", "-1"], "--delay must be >= 0 frames; got -1"),
        (["--episodes", "0"], "--episodes must be >= 1; got 0"),
        (["--analyse"], "--out: "),
    ],
)
def test_bad_arguments_exit_2_with_a_line_naming_the_flag(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Bad arguments stop the player before any display, recorder or file is made."""
    out = tmp_path / "missing.npz"
    with pytest.raises(SystemExit) as exc:
        pw.main(["mountaincar", "--out", str(out), *args])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
