"""Keyboard demonstrations in a pygame window, saved episode by episode.

:func:`record_demonstrations` plays an env made with ``render_mode="rgb_array"`` in its own pygame
loop with an explicit key map: left arrow = action 0 (push / torque left), right arrow = action 2,
no key = action 1 (no-op). The action of a step is the set of keys held when the step is taken (the
key events of the frame are read first), so the held keys are recorded to the frame. A set of keys
the map does not name (both arrows) gives the action of the mapped key pressed last: a person
rolling from one arrow to the other presses the new one before lifting the old, and means the new
one from then on (played through a real X display, a 0.25 s roll-over recorded 4 no-op steps per
change when both arrows counted as no key).

Each episode goes through four phases:

1. **countdown** (``countdown`` seconds): the start state is shown with the seconds left; keys
   pressed now are ignored;
2. **ready**: nothing moves until a key is pressed: an arrow (which is then the first step's
   action) or Space (a no-op start). A key still held from the countdown or from the previous
   episode does not start it and does not count until it is released and pressed again;
3. **play**: one step per frame at ``fps`` steps per second;
4. **finished**: the episode's last state (the goal reached, or where the time limit cut it)
   stays on screen for ``min(FINAL_HOLD, countdown)`` seconds (1 s by default; none with no
   countdown), with the episode's length and end in the panel; keys are ignored, as in the
   countdown. Then the next episode's countdown begins, or after the last episode the window
   closes.

P pauses and resumes (no step is taken while paused; losing the window's focus pauses too),
Backspace discards the episode in progress (its steps are dropped, a new start state is drawn
and the countdown begins again), Escape or closing the window ends the recording. A text panel
above the game image shows the episode (n of N), the step, the keys held, the goal, the phase and
the keys to use; each line is rendered once per change of its text, with fonts made once, and a
frame that would show nothing new is neither drawn nor flipped.

Each finished episode is saved at once through :func:`irlkit.data.save_demonstrations`, rewriting
the whole dataset atomically with every episode so far (an npz file is replaced by rename; a Minari
dataset is rebuilt under a temporary name and swapped in), so Escape, a crash, SIGTERM or SIGKILL
lose at most the episode in progress (SDL turns SIGTERM and SIGINT into a window close, so those
end the recording as Escape does, with its summary). The metadata holds a summary of what was kept
(:class:`RecordingSummary`: episodes, steps, successes, discarded count), the speed and the
countdown.

Speed: a person needs time to see the swing turn and press the other key; at Gymnasium's render
fps (30 for MountainCar, 15 for Acrobot) a 0.25 s reaction is 7.5 and 3.75 frames. The default,
:data:`PLAY_FPS`, makes a 0.25 s reaction (a person's simple visual reaction time) last the
frames the human-like demonstrator waits (:data:`irlkit.experts.HUMAN_DEFAULTS`: 4 frames on
MountainCar, 2 on Acrobot): 16 and 8 steps per second, so a recording and
``irlkit demos generate --expert human`` react on the same scale of frames. An episode then lasts
at most 200 / 16 = 12.5 s and 500 / 8 = 62.5 s.

Seeding: the first episode's reset gets ``seed``; later episodes (and the new start after a
discard) continue the env's random stream, so one seed gives one sequence of start states.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from irlkit.data.io import save_demonstrations
from irlkit.data.recording_parts import (
    GOALS,
    INSTALL_HINT,
    NOOP,
    NoDisplayError,
    Overlay,
    Phase,
    Recording,
    RecordingStatus,
    RecordingSummary,
    arrow_key_map,
    check_display,
    check_driver,
    import_pygame,
)
from irlkit.data.recording_state import Key, KeyState, PhaseMachine
from irlkit.data.trajectory import Demonstrations, Trajectory, demonstration_warnings

__all__ = [
    "COUNTDOWN",
    "ENV_IDS",
    "FINAL_HOLD",
    "GOALS",
    "INSTALL_HINT",
    "PLAY_FPS",
    "NoDisplayError",
    "Overlay",
    "Phase",
    "Recording",
    "RecordingStatus",
    "RecordingSummary",
    "arrow_key_map",
    "check_display",
    "import_pygame",
    "record_demonstrations",
]

ENV_IDS = {"mountaincar": "MountainCar-v0", "acrobot": "Acrobot-v1"}
#: Default steps per second, per env id: a 0.25 s reaction spans the human-like demonstrator's
#: delay (4 frames on MountainCar, 2 on Acrobot); see the module docstring.
PLAY_FPS = {"MountainCar-v0": 16, "Acrobot-v1": 8}
#: Default seconds of countdown before an episode waits for its start key.
COUNTDOWN = 3.0
#: Seconds an episode's last state stays on screen (at most the countdown's length).
FINAL_HOLD = 1.0


class _Recorder:
    """The play loop (module docstring): phases, keys, steps, saving."""

    def __init__(
        self,
        env: gym.Env[Any, Any],
        out: str | os.PathLike[str],
        *,
        episodes: int,
        seed: int | None,
        fps: int,
        countdown: float,
        keymap: dict[tuple[int, ...], int],
        noop: int,
        existing: Sequence[Trajectory],
        earlier_discarded: int,
        metadata: dict[str, Any],
        goal: str,
        echo: Callable[[str], None] | None,
        on_frame: Callable[[RecordingStatus], None] | None,
    ) -> None:
        self.pygame = import_pygame()
        self.env = env
        self.out = out
        self.env_id = env.spec.id if env.spec is not None else None
        self.episodes = episodes
        self.seed = seed
        self.fps = fps
        self.keys = KeyState(keymap, noop)
        self.machine = PhaseMachine(
            round(countdown * fps), round(min(FINAL_HOLD, countdown) * fps), self.keys
        )
        self.existing = list(existing)
        self.earlier_discarded = earlier_discarded
        self.metadata = metadata
        self.goal = goal
        self.echo = echo
        self.on_frame = on_frame
        self.action_space = (
            env.action_space if isinstance(env.action_space, gym.spaces.Discrete) else None
        )
        self.kept: list[Trajectory] = []
        self.discarded = 0
        self.saved_summary: RecordingSummary | None = None
        self.path: Path | None = None
        self.running = True
        self.frame_no = 0
        self.last_result = ""
        self._shown: tuple[Any, ...] | None = None
        self.image_no = 0
        self._new_episode_state()

    # -- state -------------------------------------------------------------------------------
    @property
    def phase(self) -> Phase:
        """The episode's phase (:class:`PhaseMachine`)."""
        return self.machine.phase

    def _new_episode_state(self) -> None:
        self.machine.new_episode()
        self.obs: list[Any] = []
        self.acts: list[Any] = []
        self.rews: list[float] = []

    def _reset(self) -> None:
        seed, self.seed = self.seed, None
        obs, _ = self.env.reset(seed=seed)
        self._new_episode_state()
        self.obs.append(np.asarray(obs))
        self._render_env()

    def status(self) -> RecordingStatus:
        """The current :class:`RecordingStatus`."""
        finished = self.phase == Phase.finished
        return RecordingStatus(
            phase=self.phase,
            episode=len(self.kept) if finished else min(len(self.kept) + 1, self.episodes),
            episodes=self.episodes,
            step=len(self.kept[-1]) if finished else len(self.acts),
            keys=tuple(sorted(self.pygame.key.name(k) for k in self.keys.pressed)),
            countdown_frames=self.machine.countdown_left,
            kept=len(self.kept),
            discarded=self.discarded,
            frame=self.frame_no,
        )

    # -- events ------------------------------------------------------------------------------
    def _event(self, event: Any) -> None:
        pg = self.pygame
        if event.type == pg.QUIT:
            self.running = False
        elif event.type == pg.KEYDOWN:
            self._keydown(event.key)
        elif event.type == pg.KEYUP:
            self.keys.release(event.key)
        elif event.type in (pg.VIDEOEXPOSE, getattr(pg, "WINDOWEXPOSED", pg.VIDEOEXPOSE)):
            self._shown = None  # uncovered: draw again
        elif event.type == getattr(pg, "WINDOWFOCUSLOST", None):
            self.machine.focus_lost()

    def _keydown(self, key: int) -> None:
        pg = self.pygame
        if key == pg.K_ESCAPE:
            self.running = False
            return
        kinds = {pg.K_SPACE: Key.start, pg.K_p: Key.pause, pg.K_BACKSPACE: Key.discard}
        if self.machine.press(key, kinds.get(key, Key.other)):
            self._discard()

    def _discard(self) -> None:
        self.discarded += 1
        if self.echo is not None:
            self.echo(
                f"episode {len(self.kept) + 1}/{self.episodes} discarded after {len(self.acts)} "
                f"steps ({self.discarded} discarded so far)"
            )
        self.last_result = f"episode discarded after {len(self.acts)} steps"
        self._reset()

    # -- stepping ----------------------------------------------------------------------------
    def _advance(self) -> None:
        what = self.machine.tick()
        if what == "next":
            self._next_or_end()
        elif what == "step":
            action = self.keys.action()
            obs, rew, terminated, truncated, _ = self.env.step(action)
            self.obs.append(np.asarray(obs))
            self.acts.append(action)
            self.rews.append(float(rew))
            self._render_env()
            if terminated or truncated:
                self._finish(bool(terminated), bool(truncated))

    def _finish(self, terminated: bool, truncated: bool) -> None:
        traj = Trajectory(
            observations=np.stack(self.obs),
            actions=np.asarray(self.acts),
            rewards=np.asarray(self.rews),
            terminated=terminated,
            truncated=truncated and not terminated,  # Gymnasium may set both; terminal wins
            metadata={"episode": len(self.existing) + len(self.kept)},
            action_space=self.action_space,
        )
        self.kept.append(traj)
        self.obs, self.acts, self.rews = [], [], []
        self._save()
        end = "reached the goal" if traj.terminated else "time limit"
        self.last_result = f"last episode: {len(traj)} steps, {end}"
        if self.echo is not None:
            ret = float(traj.rewards.sum()) if traj.rewards is not None else 0.0
            self.echo(
                f"episode {len(self.kept)}/{self.episodes}: {len(traj)} steps, return {ret:g}, "
                f"{'terminated' if traj.terminated else 'truncated'}; saved "
                f"{len(self.existing) + len(self.kept)} episode(s) to {self.path}"
            )
        if not self.machine.episode_over():  # else the last state stays on screen a while
            self._next_or_end()

    def _next_or_end(self) -> None:
        if len(self.kept) >= self.episodes:
            self.running = False
        else:
            self._reset()

    def dataset_summary(self) -> RecordingSummary:
        """The summary of every episode in the dataset (earlier ones with ``append``)."""
        return RecordingSummary.of(
            [*self.existing, *self.kept], self.earlier_discarded + self.discarded
        )

    def _save(self) -> None:
        summary = self.dataset_summary()
        meta = {**self.metadata, "summary": summary.as_dict()}
        self.path = save_demonstrations(
            self.out, [*self.existing, *self.kept], env_id=self.env_id, metadata=meta
        )
        self.saved_summary = summary

    # -- drawing -----------------------------------------------------------------------------
    def _render_env(self) -> None:
        rendered = self.env.render()
        if isinstance(rendered, list):
            rendered = rendered[-1]
        assert isinstance(rendered, np.ndarray) and rendered.dtype == np.uint8
        self.image = self.pygame.surfarray.make_surface(rendered.swapaxes(0, 1))
        self.image_no += 1

    def _lines(self) -> list[str]:
        st = self.status()
        keys = "+".join(st.keys) if st.keys else "none"
        head = f"episode {st.episode} of {st.episodes}   step {st.step}   keys: {keys}"
        if self.phase == Phase.countdown:
            secs = -(-self.machine.countdown_left // self.fps)
            phase = f"get ready: {secs}" + (f"   ({self.last_result})" if self.last_result else "")
        elif self.phase == Phase.ready:
            phase = "press an arrow key (or Space) to start"
        elif self.phase == Phase.paused:
            why = " (the window lost focus)" if self.machine.auto_paused else ""
            phase = f"PAUSED{why}: P resumes"
        elif self.phase == Phase.finished:
            phase = self.last_result
        else:
            phase = f"playing   kept {st.kept}, discarded {st.discarded}"
        return [
            head,
            f"goal: {self.goal}" if self.goal else "",
            phase,
            "arrows steer   P pause   Backspace discard   Esc quit",
        ]

    def _draw(self, screen: Any, overlay: Overlay) -> bool:
        """Draw the frame; False (nothing drawn) when it would be the frame already shown."""
        lines = self._lines()
        secs = -(-self.machine.countdown_left // self.fps) if self.phase == Phase.countdown else 0
        shown = (self.image_no, tuple(lines), secs)
        if shown == self._shown:
            return False
        self._shown = shown
        screen.blit(self.image, (0, overlay.height))
        overlay.draw_panel(screen, lines)
        if secs:
            w, h = self.image.get_size()
            overlay.draw_big(screen, str(secs), (w // 2, overlay.height + h // 2))
        return True

    # -- loop --------------------------------------------------------------------------------
    def run(self) -> None:
        pg = self.pygame
        pg.display.init()
        check_driver(pg.display.get_driver())  # SDL's offscreen fallback: no key ever comes
        self._reset()
        w, h = self.image.get_size()
        overlay = Overlay(w)
        screen = pg.display.set_mode((w, h + overlay.height))
        pg.display.set_caption(f"irlkit record {self.env_id}")
        clock = pg.time.Clock()
        try:
            while self.running:
                if self.on_frame is not None:
                    self.on_frame(self.status())
                for event in pg.event.get():
                    self._event(event)
                if not self.running:
                    break
                self._advance()
                if not self.running:
                    break
                if self._draw(screen, overlay):
                    pg.display.flip()
                clock.tick(self.fps)
                self.frame_no += 1
        except KeyboardInterrupt:  # Ctrl-C in the terminal ends like Escape
            pass
        if self.acts and self.echo is not None:
            self.echo(f"the episode in progress ({len(self.acts)} steps) was not kept")
        if self.kept and self.saved_summary != self.dataset_summary():
            self._save()  # a discard after the last save: the metadata's count follows


def record_demonstrations(
    env: gym.Env[Any, Any],
    out: str | os.PathLike[str],
    *,
    episodes: int,
    seed: int | None = None,
    fps: int | None = None,
    countdown: float = COUNTDOWN,
    keys_to_action: dict[tuple[int, ...], int] | None = None,
    noop: int = NOOP,
    append: bool = False,
    goal: str | None = None,
    echo: Callable[[str], None] | None = None,
    on_frame: Callable[[RecordingStatus], None] | None = None,
) -> Recording:
    """Record up to ``episodes`` keyboard episodes of ``env`` into ``out`` (npz or Minari, see
    :func:`irlkit.data.save_demonstrations`); the module docstring describes the window.

    ``env`` must render ``rgb_array``. ``fps`` defaults to :data:`PLAY_FPS` for the env (else
    its render fps, else 30); ``countdown`` is in seconds (0: wait for the start key at once).
    ``keys_to_action`` defaults to :func:`arrow_key_map`; ``goal`` to :data:`GOALS`. With
    ``append``, an existing dataset at ``out`` is kept and the new episodes are added to it;
    otherwise an existing ``out`` is an error. ``on_frame`` is called with the
    :class:`RecordingStatus` at the start of every frame (scripted input, progress displays).
    Metadata: ``synthetic: false``, ``source: "keyboard"``, the seed, the key map, ``fps``,
    ``countdown`` and the ``summary`` of the whole dataset.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if env.render_mode != "rgb_array":
        raise ValueError(f"env must be made with render_mode='rgb_array', got {env.render_mode!r}")
    if fps is not None and fps < 1:
        raise ValueError(f"fps must be >= 1, got {fps}")
    if not (math.isfinite(countdown) and countdown >= 0):
        raise ValueError(f"countdown must be a finite number of seconds >= 0, got {countdown}")
    pygame = import_pygame()
    env_id = env.spec.id if env.spec is not None else None
    existing: list[Trajectory] = []
    earlier: dict[str, Any] = {}
    if _exists(out):
        if not append:
            raise FileExistsError(f"{out} exists; pass append (--append) to add episodes to it")
        from irlkit.data.io import load_demonstrations

        old = load_demonstrations(out, env_id=env_id)
        existing = list(old.trajectories)
        earlier = old.metadata.get("summary") or {}
    if fps is None:
        fps = PLAY_FPS.get(env_id or "") or int(env.metadata.get("render_fps") or 30)
    keymap = keys_to_action if keys_to_action is not None else arrow_key_map()
    names = {"+".join(pygame.key.name(k) for k in keys): a for keys, a in keymap.items()}
    recorder = _Recorder(
        env,
        out,
        episodes=episodes,
        seed=seed,
        fps=fps,
        countdown=countdown,
        keymap=keymap,
        noop=noop,
        existing=existing,
        earlier_discarded=int(earlier.get("discarded", 0)) if isinstance(earlier, dict) else 0,
        metadata={
            "synthetic": False,
            "source": "keyboard",
            "seed": seed,
            "key_map": names | {"none": noop},
            "fps": fps,
            "countdown": countdown,
        },
        goal=GOALS.get(env_id or "", "") if goal is None else goal,
        echo=echo,
        on_frame=on_frame,
    )
    try:
        recorder.run()
    finally:
        pygame.quit()
    dataset = recorder.dataset_summary()
    warnings: list[str] = []
    if dataset.episodes:
        space = recorder.action_space
        n_actions = int(space.n) if space is not None else 0
        kept = Demonstrations(tuple([*existing, *recorder.kept]), env_id=env_id)
        warnings = demonstration_warnings(kept, n_actions)
    return Recording(
        trajectories=recorder.kept,
        summary=RecordingSummary.of(recorder.kept, recorder.discarded),
        dataset_summary=dataset,
        warnings=warnings,
        path=recorder.path,
    )


def _exists(out: str | os.PathLike[str]) -> bool:
    from irlkit.data import minari_io
    from irlkit.data.io import resolve_path

    kind, where = resolve_path(out)
    if kind == "id":
        return (minari_io.default_root() / where).exists()
    return Path(where).exists()
