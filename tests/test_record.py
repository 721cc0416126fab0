"""Tests for irlkit.data.recording and `irlkit record`, headless (SDL dummy video driver)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest

pygame = pytest.importorskip("pygame")

from irlkit.data import load_demonstrations  # noqa: E402
from irlkit.data.recording import record_demonstrations  # noqa: E402


@pytest.fixture(autouse=True)
def _headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")


class ScriptedKeys(gym.Wrapper[Any, Any, Any, Any]):
    """Posts pygame key events so that ``play`` sees the keys for the scripted actions.

    ``play`` steps with the keys pressed so far, then processes events; so the events for step
    ``t`` are posted by the reset / step that comes just before it. Episode ``k`` is cut
    (truncated) after ``len(script[k])`` steps. ``crash_at=(k, t)`` raises inside step ``t`` of
    episode ``k``.
    """

    KEYS: ClassVar[dict[int, str]] = {0: "K_LEFT", 2: "K_RIGHT"}

    def __init__(
        self,
        env: gym.Env[Any, Any],
        script: list[list[int]],
        crash_at: tuple[int, int] | None = None,
    ) -> None:
        super().__init__(env)
        self.script = script
        self.crash_at = crash_at
        self.episode = -1
        self.t = 0
        self.down: int | None = None

    def _press_for(self, action: int) -> None:
        want = getattr(pygame, self.KEYS[action]) if action in self.KEYS else None
        if self.down is not None and self.down != want:
            pygame.event.post(pygame.event.Event(pygame.KEYUP, key=self.down))
            self.down = None
        if want is not None and self.down is None:
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=want))
            self.down = want

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        out = self.env.reset(**kwargs)
        if pygame.display.get_init():  # play's very first reset happens before the window
            self.episode += 1
            self.t = 0
            self._press_for(self.script[self.episode][0])
        return out

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        if self.crash_at == (self.episode, self.t):
            raise RuntimeError("env crashed")
        obs, rew, term, trunc, info = self.env.step(action)
        self.t += 1
        steps = self.script[self.episode]
        self._press_for(steps[self.t] if self.t < len(steps) else 1)
        return obs, rew, term, trunc or self.t == len(steps), info


def _env(name: str, script: list[list[int]], **kw: Any) -> ScriptedKeys:
    return ScriptedKeys(gym.make(name, render_mode="rgb_array"), script, **kw)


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


@pytest.mark.parametrize(
    ("name", "out"), [("MountainCar-v0", "mc.npz"), ("Acrobot-v1", "./acro-demo-v0")]
)
def test_scripted_keys_give_the_recorded_actions(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str, out: str
) -> None:
    monkeypatch.chdir(tmp_path)
    script = [[0, 0, 2, 1, 2, 0, 1], [2, 2, 1, 0, 0, 1, 2, 2, 0]]
    lines: list[str] = []
    new = record_demonstrations(
        _env(name, script), out, episodes=2, seed=3, fps=1000, echo=lines.append
    )
    assert [t.actions.tolist() for t in new] == script
    demos = load_demonstrations(out)
    assert demos.env_id == name
    assert demos.metadata["synthetic"] is False and demos.metadata["source"] == "keyboard"
    assert demos.metadata["key_map"] == {"left": 0, "right": 2, "none": 1}
    assert [t.actions.tolist() for t in demos] == script
    for traj, ref in zip(demos, _replay(name, 3, script), strict=True):
        np.testing.assert_array_equal(traj.observations, ref["obs"])
        np.testing.assert_array_equal(traj.rewards, ref["rews"])  # type: ignore[arg-type]
        assert traj.truncated and not traj.terminated
    assert len(lines) == 2 and lines[1].startswith("episode 2/2: 9 steps")
    assert not pygame.display.get_init()


def test_crash_mid_episode_keeps_finished_episodes(tmp_path: Path) -> None:
    out = tmp_path / "crash.npz"
    script = [[2, 2, 0, 1], [0, 0, 0, 0, 0, 0]]
    with pytest.raises(RuntimeError, match="env crashed"):
        record_demonstrations(
            _env("MountainCar-v0", script, crash_at=(1, 3)), out, episodes=3, fps=1000
        )
    demos = load_demonstrations(out)
    assert [t.actions.tolist() for t in demos] == [[2, 2, 0, 1]]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["crash.npz"]
    assert not pygame.display.get_init()


def test_append_and_refuse_existing(tmp_path: Path) -> None:
    out = tmp_path / "a.npz"
    record_demonstrations(_env("Acrobot-v1", [[0, 2]]), out, episodes=1, fps=1000)
    with pytest.raises(FileExistsError, match="--append"):
        record_demonstrations(_env("Acrobot-v1", [[1]]), out, episodes=1, fps=1000)
    record_demonstrations(_env("Acrobot-v1", [[1, 1, 0]]), out, episodes=1, fps=1000, append=True)
    demos = load_demonstrations(out)
    assert [t.actions.tolist() for t in demos] == [[0, 2], [1, 1, 0]]
    assert [t.metadata["episode"] for t in demos] == [0, 1]


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        record_demonstrations(gym.make("Acrobot-v1"), tmp_path / "x.npz", episodes=1)
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        record_demonstrations(_env("Acrobot-v1", [[1]]), tmp_path / "x.npz", episodes=0)


def test_importing_play_keeps_matplotlib_backend() -> None:
    """gymnasium.utils.play calls matplotlib.use("TkAgg") at import; import_play undoes it."""
    import subprocess
    import sys

    probe = "import matplotlib\n{imp}\nprint(dict.__getitem__(matplotlib.rcParams, 'backend'))\n"
    env = {**os.environ, "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy"}

    def backend_after(imp: str) -> str:
        code = probe.format(imp=imp)
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        assert run.returncode == 0, run.stderr
        return run.stdout.strip().splitlines()[-1]

    assert backend_after("import gymnasium.utils.play").lower() == "tkagg"  # the problem
    guarded = "from irlkit.data.recording import import_play; import_play()"
    assert backend_after(guarded).lower() == "agg"


def test_cli_record_noop_episodes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from typer.testing import CliRunner

    from irlkit.cli import app
    from irlkit.data import recording

    monkeypatch.setattr(recording, "check_display", lambda: None)  # the dummy driver stands in

    out = tmp_path / "cli.npz"
    result = CliRunner().invoke(
        app,
        [
            *("record", "acrobot", "--episodes", "2", "--out", str(out)),
            *("--seed", "1", "--fps", "1000", "--max-steps", "4"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "episode 2/2" in result.output
    demos = load_demonstrations(out, env_id="Acrobot-v1")
    assert [t.actions.tolist() for t in demos] == [[1, 1, 1, 1], [1, 1, 1, 1]]
    assert all(t.truncated for t in demos)
    bad = CliRunner().invoke(app, ["record", "cartpole", "--out", str(tmp_path / "c.npz")])
    assert bad.exit_code != 0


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


def test_check_display_rules() -> None:
    from irlkit.data.recording import NoDisplayError, check_display

    check_display({"DISPLAY": ":0"}, "linux")
    check_display({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    check_display({}, "darwin")
    check_display({"SDL_VIDEODRIVER": "kmsdrm"}, "linux")
    with pytest.raises(NoDisplayError, match="neither DISPLAY nor WAYLAND_DISPLAY"):
        check_display({}, "linux")
    with pytest.raises(NoDisplayError, match="SDL_VIDEODRIVER=offscreen"):
        check_display({"SDL_VIDEODRIVER": "offscreen", "DISPLAY": ":0"}, "linux")
