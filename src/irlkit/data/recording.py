"""Keyboard demonstrations through Gymnasium's play window, saved episode by episode.

:func:`record_demonstrations` runs ``gymnasium.utils.play.play`` on an env made with
``render_mode="rgb_array"`` and an explicit key map (MountainCar's built-in map uses SDL1 key codes
that pygame 2 never reports; Acrobot has none): left arrow = action 0 (push / torque left), right
arrow = action 2, no key (or both) = action 1 (no-op). Escape or closing the window stops.

Each finished episode is saved at once through :func:`irlkit.data.save_demonstrations`, rewriting
the whole dataset atomically with every episode so far (an npz file is replaced by rename; a Minari
dataset is rebuilt under a temporary name and swapped in), so a crash or a closed window loses at
most the episode in progress. After ``episodes`` episodes a ``QUIT`` event is posted, which ends
``play``'s loop cleanly. The episode count is shown in the window caption and reported through
``echo``.

Seeding: ``play`` resets every episode with the same seed (all starts would be identical), so it is
given ``seed=None`` and a wrapper seeds the first episode's reset only (``reset(seed=seed)``, as a
plain Gymnasium run would); later episodes continue the env's random stream, so one seed gives one
sequence of start states.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from irlkit.data.io import save_demonstrations
from irlkit.data.trajectory import Trajectory

__all__ = [
    "ENV_IDS",
    "INSTALL_HINT",
    "EpisodeCollector",
    "arrow_key_map",
    "import_play",
    "import_pygame",
    "record_demonstrations",
]

INSTALL_HINT = "keyboard recording needs pygame: pip install 'irlkit[record]'"
LEFT, NOOP, RIGHT = 0, 1, 2
ENV_IDS = {"mountaincar": "MountainCar-v0", "acrobot": "Acrobot-v1"}


def import_pygame() -> Any:
    """Import pygame lazily, with an install hint when it is missing."""
    try:
        import pygame
    except ImportError as exc:
        raise ImportError(f"{INSTALL_HINT} ({exc})") from exc
    return pygame


def import_play() -> Callable[..., None]:
    """``gymnasium.utils.play.play``, imported without letting it switch matplotlib's backend.

    That module calls ``matplotlib.use("TkAgg")`` at import; the previous backend setting is put
    back afterwards.
    """
    import_pygame()
    import matplotlib

    before = dict.__getitem__(matplotlib.rcParams, "backend")  # raw value, not resolved
    try:
        from gymnasium.utils.play import play
    except gym.error.DependencyNotInstalled as exc:
        raise ImportError(f"{INSTALL_HINT} ({exc})") from exc
    finally:
        if dict.__getitem__(matplotlib.rcParams, "backend") != before:
            if "matplotlib.pyplot" in sys.modules:
                matplotlib.use(before)
            else:
                dict.__setitem__(matplotlib.rcParams, "backend", before)
    return play


def arrow_key_map() -> dict[tuple[int, ...], int]:
    """The key map for three-action tasks: left arrow -> 0, right arrow -> 2 (no key -> 1)."""
    pygame = import_pygame()
    return {(pygame.K_LEFT,): LEFT, (pygame.K_RIGHT,): RIGHT}


class _SeedFirstReset(gym.Wrapper[Any, Any, Any, Any]):
    """Seed only the first reset and show the episode count in the window caption."""

    def __init__(self, env: gym.Env[Any, Any], seed: int | None, caption: Callable[[], str]):
        super().__init__(env)
        self._seed = seed
        self._caption = caption

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        pygame = import_pygame()
        window = pygame.display.get_init()
        if self._seed is not None:
            seed = self._seed
            if window:  # play's extra reset before its window opens also gets the seed
                self._seed = None
        if window:
            pygame.display.set_caption(self._caption())
        return self.env.reset(seed=seed, options=options)


class EpisodeCollector:
    """``play`` callback that builds trajectories and saves the dataset after each episode."""

    def __init__(
        self,
        out: str | os.PathLike[str],
        *,
        env_id: str | None,
        episodes: int,
        metadata: dict[str, Any],
        existing: Sequence[Trajectory] = (),
        action_space: gym.spaces.Space[Any] | None = None,
        echo: Callable[[str], None] | None = None,
    ) -> None:
        self.out = out
        self.env_id = env_id
        self.episodes = episodes
        self.metadata = metadata
        self.trajectories: list[Trajectory] = list(existing)
        self.n_recorded = 0
        self.action_space = action_space
        self.echo = echo
        self._obs: list[Any] = []
        self._acts: list[Any] = []
        self._rews: list[float] = []

    @property
    def done(self) -> bool:
        """Whether the requested number of episodes has been recorded."""
        return self.n_recorded >= self.episodes

    def caption(self) -> str:
        """Window caption with the episode count."""
        return (
            f"irlkit record {self.env_id}: episode {min(self.n_recorded + 1, self.episodes)}"
            f"/{self.episodes} (arrows steer, Esc quits)"
        )

    def __call__(
        self,
        obs_t: Any,
        obs_tp1: Any,
        action: Any,
        rew: float,
        terminated: bool,
        truncated: bool,
        info: dict[str, Any],
    ) -> None:
        """Record one step; on the episode's last step, save every episode so far."""
        if self.done:
            return
        if not self._obs:
            # play passes reset()'s (obs, info) tuple as obs_t on an episode's first step
            self._obs.append(np.asarray(obs_t[0] if isinstance(obs_t, tuple) else obs_t))
        self._obs.append(np.asarray(obs_tp1))
        self._acts.append(action)
        self._rews.append(float(rew))
        if terminated or truncated:
            self._finish(bool(terminated), bool(truncated))

    def _finish(self, terminated: bool, truncated: bool) -> None:
        traj = Trajectory(
            observations=np.stack(self._obs),
            actions=np.asarray(self._acts),
            rewards=np.asarray(self._rews),
            terminated=terminated,
            truncated=truncated and not terminated,  # Gymnasium may set both; terminal wins
            metadata={"episode": len(self.trajectories)},
            action_space=self.action_space,
        )
        self._obs, self._acts, self._rews = [], [], []
        self.trajectories.append(traj)
        where = save_demonstrations(
            self.out, self.trajectories, env_id=self.env_id, metadata=self.metadata
        )
        self.n_recorded += 1
        if self.echo is not None:
            ret = float(traj.rewards.sum()) if traj.rewards is not None else 0.0
            end = "terminated" if traj.terminated else "truncated" if traj.truncated else "cut"
            self.echo(
                f"episode {self.n_recorded}/{self.episodes}: {len(traj)} steps, return {ret:g}, "
                f"{end}; saved {len(self.trajectories)} episode(s) to {where}"
            )
        if self.done:
            pygame = import_pygame()
            pygame.event.post(pygame.event.Event(pygame.QUIT))


def record_demonstrations(
    env: gym.Env[Any, Any],
    out: str | os.PathLike[str],
    *,
    episodes: int,
    seed: int | None = None,
    fps: int | None = None,
    keys_to_action: dict[tuple[int, ...], int] | None = None,
    noop: int = NOOP,
    append: bool = False,
    echo: Callable[[str], None] | None = None,
) -> list[Trajectory]:
    """Record ``episodes`` keyboard episodes of ``env`` into ``out`` (npz or Minari, see
    :func:`irlkit.data.save_demonstrations`); returns the episodes saved by this call.

    ``env`` must render ``rgb_array``. ``keys_to_action`` defaults to :func:`arrow_key_map`.
    With ``append``, an existing dataset at ``out`` is kept and the new episodes are added to it;
    otherwise an existing ``out`` is an error. Metadata: ``synthetic: false``,
    ``source: "keyboard"``, the seed and the key map.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if env.render_mode != "rgb_array":
        raise ValueError(f"env must be made with render_mode='rgb_array', got {env.render_mode!r}")
    play = import_play()
    pygame = import_pygame()
    env_id = env.spec.id if env.spec is not None else None
    existing: list[Trajectory] = []
    if _exists(out):
        if not append:
            raise FileExistsError(f"{out} exists; pass append (--append) to add episodes to it")
        from irlkit.data.io import load_demonstrations

        existing = list(load_demonstrations(out, env_id=env_id).trajectories)
    keymap = keys_to_action if keys_to_action is not None else arrow_key_map()
    collector = EpisodeCollector(
        out,
        env_id=env_id,
        episodes=episodes,
        metadata={
            "synthetic": False,
            "source": "keyboard",
            "seed": seed,
            "key_map": {"+".join(pygame.key.name(k) for k in keys): a for keys, a in keymap.items()}
            | {"none": noop},
        },
        existing=existing,
        action_space=env.action_space
        if isinstance(env.action_space, gym.spaces.Discrete)
        else None,
        echo=echo,
    )
    wrapped = _SeedFirstReset(env, seed, collector.caption)
    try:
        play(wrapped, fps=fps, callback=collector, keys_to_action=keymap, noop=noop, seed=None)
    finally:
        pygame.quit()
    return collector.trajectories[len(existing) :]


def _exists(out: str | os.PathLike[str]) -> bool:
    from irlkit.data import minari_io
    from irlkit.data.io import resolve_path

    kind, where = resolve_path(out)
    if kind == "id":
        return (minari_io.default_root() / where).exists()
    return Path(where).exists()
