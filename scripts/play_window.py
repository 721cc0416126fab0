"""A closed-loop player of `irlkit record` that sees only the window's pixels.

It is the nearest thing to a person playing the recorder that can run without one, and no more:
a script, not a person. It starts the recorder at its default speed (16 steps per second on
MountainCar, 8 on Acrobot, 3 s countdown), finds its window, and plays each episode from what the
window shows:

- **reading the screen**: the window's pixels are grabbed from the X display with mss, through
  one connection kept open (every ``--poll`` seconds; pillow's ``ImageGrab`` opens a connection
  per grab, 35 ms each on a loaded machine, and Xvfb refused a third of them); a grab that
  differs from the last one is a new frame;
- **the phase**: the countdown's large yellow number in the game image means "wait"; when it is
  gone the episode waits for a fresh key, which the player presses (all keys are released when
  a countdown is seen, as the recorder asks); the window closing (its panel's colour gone) ends;
- **the state**: MountainCar's car position from the centroid of its grey wheels (their
  midpoint is the car's x whatever the slope), the velocity from two successive frames;
  Acrobot's first angle from the elbow joint (the yellow disc away from the pivot), the second
  from the lower link's cyan pixels, the lower link's angular velocity from two successive
  frames. The geometry is the picture's: Gymnasium's drawing scale, which a person reads as
  "where the car is" and "which way the link swings";
- **the strategy**: the simple one a person finds, the one `irlkit demos generate --expert human`
  plays (:func:`irlkit.experts.strategy_keys`): push with the car's motion (right when it does not
  move left); torque along the lower link's swing (right when it swings to positive theta2);
- **the keys**: real X key events through XTEST (``xdotool keydown/keyup``, from one
  ``xdotool -`` process), sent only when the decided key changes, so keys are held as a person
  holds them (the old key released, then the new one pressed);
- **the delay**: its own loop's, unless ``--delay N``: then it decides on the picture N frames
  old.

It reads nothing from the recorder's process: not the env's state, not its stdout (which goes to
``OUT.log``, printed after the recorder has exited). It knows the recorder's process id only to
find its window (``xdotool search --pid``). Its own latency is measured: from the grab that
showed a new frame to the return of ``xdotool`` (grab, estimate, key), plus up to one polling
interval before the frame was grabbed, in milliseconds and in frames at the recorder's speed. The
recording then gives the end-to-end lag: the shift L for which the recorded actions best match the
strategy applied to the state L frames earlier (as the screen showed it), and the steps after
each change of the strategy's key before the recording follows it.

After the recorder exits, the saved file is read with :func:`irlkit.load_demonstrations`:
episodes, successes, mean length, the recorder's frame intervals as the player saw them (frames
dropped at the default speed would show as intervals of two frames or more), the steps the player
saw against the steps recorded, and ``demonstration_warnings``. Everything goes into
OUT.play.json. ``--analyse`` prints the part that comes from the recording alone, for any
recording (a person's too). The recordings in data/recordings were made with this script.

    apt-get install -y xvfb xdotool                          # Debian
    .venv/bin/python scripts/play_window.py mountaincar --episodes 20 --out mc.npz --seed 0
    .venv/bin/python scripts/play_window.py acrobot --episodes 20 --out ac.npz --seed 0
    .venv/bin/python scripts/play_window.py acrobot --out ac.npz --analyse   # any recording

Without a working ``DISPLAY`` it starts ``Xvfb :99`` (``--display``) for the run and stops it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import select
import shutil
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: The recorder's text panel above the game image (irlkit.data.recording_parts.PANEL_HEIGHT)
#: and its background colour (Overlay.BACKGROUND): how the player recognises the window.
PANEL = 92
PANEL_COLOUR = (24, 24, 32)
#: The countdown's large number (Overlay.draw_big's colour).
COUNTDOWN_COLOUR = (255, 214, 90)
#: Default steps per second of the recorder (irlkit.data.recording.PLAY_FPS).
FPS = {"mountaincar": 16, "acrobot": 8}
KEYS = {0: "Left", 2: "Right"}

# The pictures' geometry (Gymnasium's classic-control drawings).
MC_MIN, MC_MAX, MC_WIDTH = -1.2, 0.6, 600
MC_SCALE = MC_WIDTH / (MC_MAX - MC_MIN)
MC_WHEEL = (128, 128, 128)
AC_SIZE = 500
AC_SCALE = AC_SIZE / 4.4  # pixels per link length (bound 2.2 on each side)
AC_CENTRE = AC_SIZE / 2
AC_JOINT = (204, 204, 0)
_ANGLES = np.linspace(-math.pi, math.pi, 360, endpoint=False)
_RADII = np.linspace(0.3, 0.95, 14) * AC_SCALE


def wrap(a: Any) -> Any:
    """Angles into [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _where(img: np.ndarray, colour: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the pixels of exactly ``colour``: one channel is tested first, one
    whose value is neither 0 nor 255 (the white background and black lines), then the others
    on those pixels only (a full three-channel comparison costs 10 ms on a loaded machine)."""
    first = next((c for c, v in enumerate(colour) if v not in (0, 255)), 0)
    ys, xs = np.nonzero(img[:, :, first] == colour[first])
    px = img[ys, xs]
    keep = np.all(px == np.asarray(colour, dtype=img.dtype), axis=1)
    return ys[keep], xs[keep]


def countdown_visible(game: np.ndarray) -> bool:
    """Whether the countdown's number is drawn over the game image."""
    return _where(game, COUNTDOWN_COLOUR)[0].size > 80


def rgb(bgra: np.ndarray) -> np.ndarray:
    """An X grab (BGRA) as RGB."""
    return np.ascontiguousarray(bgra[:, :, 2::-1])


def same_picture(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two grabs are the same picture (compared as 32-bit pixels: 0.2 ms, not 5)."""
    return a.shape == b.shape and np.array_equal(a.view(np.uint32), b.view(np.uint32))


def window_visible(bgra: np.ndarray) -> bool:
    """Whether the grab shows the recorder's window (its panel's background in the corner)."""
    return bgra.shape[0] > PANEL and tuple(int(v) for v in bgra[2, 2, 2::-1]) == PANEL_COLOUR


def car_position(game: np.ndarray) -> float | None:
    """MountainCar's position from the game image (400 x 600): the centroid of the wheels' grey
    pixels, which is the car's x whatever the slope; None when no wheel is seen."""
    _, xs = _where(game, MC_WHEEL)
    if xs.size < 20:
        return None
    xs = xs[np.abs(xs - np.median(xs)) < 30]  # the wheels, not the track's antialiased grey
    x = float(xs.mean() / MC_SCALE + MC_MIN)
    if xs.min() <= 0:  # at the left wall the back wheel is cut: from the front wheel's edge
        for _ in range(2):  # its centre is 10 px along the car's slope cos(3x), radius 8 px
            x = (float(xs.max()) - 8 - 10 * math.cos(math.cos(3 * x))) / MC_SCALE + MC_MIN
    return x


def acrobot_angles(game: np.ndarray) -> tuple[float, float] | None:
    """Acrobot's (theta1, theta2) from the game image (500 x 500): theta1 from the elbow joint's
    disc, theta2 from the lower link's pixels (a coarse scan of rays from the elbow, then the
    centroid of the link's pixels around the best ray); None when the elbow is not seen."""
    ys, xs = _where(game, AC_JOINT)
    far = (xs - AC_CENTRE) ** 2 + (ys - AC_CENTRE) ** 2 > (0.5 * AC_SCALE) ** 2
    if int(far.sum()) < 20:
        return None
    ex, ey = float(xs[far].mean()), float(ys[far].mean())
    th1 = math.atan2(ex - AC_CENTRE, ey - AC_CENTRE)  # 0 hanging down, screen y downwards
    cyan = game[:, :, 0] < 60  # the links (0, 204, 204); the rest is white, black or yellow
    cyan[cyan] = game[:, :, 1][cyan] > 150
    px = ex + np.outer(np.sin(_ANGLES), _RADII)
    py = ey + np.outer(np.cos(_ANGLES), _RADII)
    h, w = cyan.shape
    ix = np.clip(np.rint(px).astype(np.int64), 0, w - 1)
    iy = np.clip(np.rint(py).astype(np.int64), 0, h - 1)
    score = cyan[iy, ix].mean(axis=1)
    back = np.abs(wrap(_ANGLES - th1 - math.pi)) > 0.45  # not the upper link, seen from the elbow
    best = np.where(back, score, -1.0)
    i = int(np.argmax(best))
    if best[i] < 0.7:  # the lower link folded back over the upper one
        i = int(np.argmax(score))
    cy, cx = np.nonzero(cyan)
    dx, dy = cx - ex, cy - ey
    dist = np.hypot(dx, dy)
    sel = (
        (dist > 0.3 * AC_SCALE)
        & (dist < 1.15 * AC_SCALE)
        & (np.abs(wrap(np.arctan2(dx, dy) - _ANGLES[i])) < 0.35)
    )
    phi = math.atan2(float(dx[sel].mean()), float(dy[sel].mean())) if sel.any() else _ANGLES[i]
    return th1, float(wrap(phi - th1))


def estimate(task: str, game: np.ndarray) -> np.ndarray | None:
    """What the player reads from one frame: MountainCar [x], Acrobot [theta1, theta2]."""
    if task == "mountaincar":
        x = car_position(game)
        return None if x is None else np.array([x])
    angles = acrobot_angles(game)
    return None if angles is None else np.array(angles)


def motion(task: str, now: np.ndarray, before: np.ndarray) -> float:
    """The motion between two frames the strategy follows: the car's dx, the lower link's
    dtheta2 (wrapped)."""
    if task == "mountaincar":
        return float(now[0] - before[0])
    return float(wrap(now[1] - before[1]))


def decide(task: str, move: float) -> int:
    """The strategy (irlkit.experts.strategy_keys, on the motion seen): 2 = right, 0 = left."""
    if task == "mountaincar":
        return 2 if move >= 0 else 0
    return 2 if move > 0 else 0


# --------------------------------------------------------------------------------------------
# The X side: display, window, grabs and keys
# --------------------------------------------------------------------------------------------


def _xdotool(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["xdotool", *args], check=check, capture_output=True, text=True)


def display_works(display: str) -> bool:
    env = {**os.environ, "DISPLAY": display}
    probe = subprocess.run(["xdotool", "getmouselocation"], env=env, capture_output=True)
    return probe.returncode == 0


def start_xvfb(display: str, log: Path) -> subprocess.Popen[bytes]:
    """Xvfb on ``display``, small (less to grab), waited for until it answers."""
    proc = subprocess.Popen(
        ["Xvfb", display, "-screen", "0", "640x640x24", "-nolisten", "tcp"],
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
    )
    for _ in range(100):
        if display_works(display):
            return proc
        time.sleep(0.1)
    proc.kill()
    raise RuntimeError(f"Xvfb {display} did not answer within 10 s (see {log})")


class Window:
    """The recorder's window: found by its process id, focused, grabbed."""

    def __init__(self, pid: int, display: str, timeout: float = 60.0) -> None:
        self.display = display
        self._sct: Any = None
        deadline = time.monotonic() + timeout
        wid = ""
        while not wid:
            if time.monotonic() > deadline:
                raise RuntimeError(f"no window of process {pid} within {timeout:g} s")
            wid = _xdotool("search", "--pid", str(pid), check=False).stdout.split("\n")[0]
            time.sleep(0.2)
        self.wid = wid
        geo: dict[str, int] = {}
        while geo.get("HEIGHT", 0) <= PANEL:  # until SDL has set the window's size
            out = _xdotool("getwindowgeometry", "--shell", wid).stdout
            geo = {k: int(v) for k, v in (ln.split("=") for ln in out.split() if "=" in ln)}
            time.sleep(0.1)
        self.bbox = (geo["X"], geo["Y"], geo["X"] + geo["WIDTH"], geo["Y"] + geo["HEIGHT"])
        # no window manager: windowactivate is refused, windowfocus works
        if _xdotool("windowactivate", "--sync", wid, check=False).returncode != 0:
            _xdotool("windowfocus", "--sync", wid)

    def grab(self) -> np.ndarray:
        """The window's pixels as the X server holds them (BGRA, contiguous), through one X
        connection kept open (mss); :func:`rgb` turns them into RGB."""
        if self._sct is None:
            import mss

            self._sct = getattr(mss, "MSS", mss.mss)(display=self.display)
        x0, y0, x1, y1 = self.bbox
        shot = self._sct.grab({"left": x0, "top": y0, "width": x1 - x0, "height": y1 - y0})
        return np.array(shot, dtype=np.uint8)

    def close(self) -> None:
        if self._sct is not None:
            self._sct.close()
            self._sct = None


class Keyboard:
    """Real key events through XTEST, from one ``xdotool -`` process that runs each command
    line as it arrives (a new ``xdotool`` per key costs 35-50 ms here, most of a MountainCar
    frame). Each command is followed by ``getmouselocation``, whose answer is read back, so a
    call returns once the X server has taken the keys. ``held`` is the arrow held down."""

    def __init__(self, display: str) -> None:
        self.proc = subprocess.Popen(
            ["xdotool", "-"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            bufsize=1,
            env={**os.environ, "DISPLAY": display},
        )
        self.held: str | None = None
        self.events = 0

    def _send(self, *commands: str) -> None:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        for command in (*commands, "getmouselocation"):
            self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        ready, _, _ = select.select([self.proc.stdout], [], [], 5.0)
        if not ready or not self.proc.stdout.readline():
            raise RuntimeError("xdotool did not answer within 5 s")
        self.events += len(commands)

    def hold(self, key: str | None) -> None:
        """Hold ``key`` (None: no key), releasing the one held."""
        if key == self.held:
            return
        commands = [f"keyup --delay 0 {self.held}"] if self.held else []
        commands += [f"keydown --delay 0 {key}"] if key else []
        self._send(*commands)
        self.held = key

    def release(self) -> None:
        """Let go of the held key."""
        self.hold(None)

    def tap(self, key: str) -> None:
        self._send(f"key {key}")

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


# --------------------------------------------------------------------------------------------
# The play loop
# --------------------------------------------------------------------------------------------


@dataclass
class PlayLog:
    """What the player measured (into OUT.play.json)."""

    episodes_started: int = 0
    episodes_seen_end: int = 0
    start_presses: int = 0
    start_repeats: int = 0
    play_frames: list[int] = field(default_factory=list)
    frame_intervals: list[float] = field(default_factory=list)
    loop_ms: list[float] = field(default_factory=list)
    poll_ms: list[float] = field(default_factory=list)
    parts_ms: list[list[float]] = field(default_factory=list)
    unreadable_frames: int = 0
    key_changes: int = 0
    ended_by: str = ""


class ScreenPlayer:
    """The player's eyes and decisions, apart from X: :meth:`look` takes each grab (BGRA) and
    sets :attr:`want`, the arrow to hold (None: no key). Phases: ``countdown`` (the large number
    is shown, or the first picture: no key), ``play`` (from the picture after the countdown,
    whose state does not move: the strategy's key for no motion starts the episode; then the
    strategy on the motion between successive pictures), ``closed`` (the window, once drawn, is
    gone). With ``delay`` > 0 it decides on the motion shown ``delay`` pictures ago (a slower
    player than its own loop; the first pictures of an episode see its start)."""

    def __init__(self, task: str, delay: int = 0) -> None:
        if delay < 0:
            raise ValueError(f"delay must be >= 0 pictures, got {delay}")
        self.task = task
        self.delay = delay
        self._history: deque[np.ndarray] = deque(maxlen=delay + 2)
        self.phase = "countdown"
        self.want: str | None = None
        self.log = PlayLog()
        self._last: np.ndarray | None = None
        self._seen: np.ndarray | None = None
        self.frames = 0
        self._last_new = 0.0

    def look(self, bgra: np.ndarray, now: float) -> bool:
        """Take one grab made at ``now``; True when it is a new picture."""
        if not window_visible(bgra):
            if self._last is None:
                return False  # not drawn yet
            self._end_episode()
            self.phase, self.want = "closed", None
            self.log.ended_by = "window closed"
            return False
        if self._last is not None and same_picture(bgra, self._last):
            return False
        interval = now - self._last_new
        self._last, self._last_new = bgra, now
        game = rgb(bgra[PANEL:])
        if countdown_visible(game):
            self._end_episode()
            self.phase, self.want = "countdown", None  # a key held from before would not count
        elif self.phase == "countdown":
            # the countdown is over and the episode waits for a fresh key: the strategy's key
            # for a state that does not move starts it
            self._seen = estimate(self.task, game)
            self._history.clear()
            if self._seen is not None:
                self._history.extend([self._seen] * (self.delay + 2))
            self.want = KEYS[decide(self.task, 0.0)]
            self.log.start_presses += 1
            self.log.episodes_started += 1
            self.phase, self.frames = "play", 0
        elif self.phase == "play":
            # between pictures of play only: the recorder holds an episode's last state on
            # screen before the next countdown, which is not a slow frame
            if self.frames > 0:
                self.log.frame_intervals.append(interval)
            state = estimate(self.task, game)
            self.frames += 1
            if state is None or self._seen is None:
                self.log.unreadable_frames += 1
            else:
                self._history.append(state)
                now_seen, before = self._history[-1 - self.delay], self._history[-2 - self.delay]
                self.want = KEYS[decide(self.task, motion(self.task, now_seen, before))]
            self._seen = state if state is not None else self._seen
        return True

    def start_missed(self, now: float, after: float = 1.0) -> bool:
        """Whether the start key was pressed ``after`` seconds ago and nothing moved since (then
        the clock restarts: the caller presses it again)."""
        missed = self.phase == "play" and self.frames == 0 and now - self._last_new > after
        if missed:
            self._last_new = now
        return missed

    def frozen_for(self, now: float) -> float:
        """Seconds since the last new picture."""
        return now - self._last_new

    def _end_episode(self) -> None:
        if self.phase == "play":
            self.log.play_frames.append(self.frames)
            self.log.episodes_seen_end += 1


def play(task: str, window: Window, poll: float, timeout: float, delay: int = 0) -> PlayLog:
    """Play until the window closes (or Esc after ``timeout`` seconds without a new picture)."""
    player = ScreenPlayer(task, delay)
    log = player.log
    keys = Keyboard(window.display)
    deadline = time.perf_counter() + 30
    while not window_visible(window.grab()):  # until the window is first drawn
        if time.perf_counter() > deadline:
            raise RuntimeError("the recorder's window was not drawn within 30 s")
        time.sleep(0.05)
    last_grab = time.perf_counter()
    while player.phase != "closed":
        t0 = time.perf_counter()
        img = window.grab()
        t_grab = time.perf_counter()
        if player.look(img, t0):
            if player.want != keys.held:
                t_est = time.perf_counter()
                keys.hold(player.want)
                t_key = time.perf_counter()
                if player.phase == "play" and player.frames > 0:  # a reaction, not a start
                    log.key_changes += 1
                    log.loop_ms.append((t_key - t0) * 1000)
                    log.poll_ms.append((t0 - last_grab) * 1000)
                    log.parts_ms.append(
                        [(t_grab - t0) * 1000, (t_est - t_grab) * 1000, (t_key - t_est) * 1000]
                    )
        elif player.start_missed(t0):
            # the start key was not taken (nothing moved for 1 s): release it, press it again
            keys.hold(None)
            time.sleep(0.1)
            keys.hold(player.want)
            log.start_repeats += 1
        elif player.phase != "closed" and player.frozen_for(t0) > timeout:
            keys.hold(None)
            keys.tap("Escape")
            log.ended_by = f"Esc: no new picture for {timeout:g} s"
            break
        last_grab = t0
        time.sleep(poll)
    try:
        keys.release()  # the window is gone: the X server may refuse the key event
    except RuntimeError:
        pass
    keys.close()
    return log


# --------------------------------------------------------------------------------------------
# What the recording says
# --------------------------------------------------------------------------------------------


def seen_motion(task: str, obs: np.ndarray) -> np.ndarray:
    """The motion the screen shows at each state of an episode (0 at its first state)."""
    if task == "mountaincar":
        pos = obs[:, 0]
    else:
        pos = np.arctan2(obs[:, 3], obs[:, 2])  # theta2 from its (cos, sin)
    d = np.diff(pos, prepend=pos[:1])
    return d if task == "mountaincar" else wrap(d)


def lag_fit(task: str, demos: Any, max_lag: int = 4) -> dict[str, float]:
    """For each lag L, the share of recorded steps whose action is the strategy applied to the
    motion the screen showed L frames before the step (steps with a key held only)."""
    out = {}
    for lag in range(max_lag + 1):
        agree = total = 0
        for t in demos.trajectories:
            acts = np.asarray(t.actions)
            mv = seen_motion(task, np.asarray(t.observations)[:-1])
            for i in range(lag + 1, len(acts)):
                agree += int(acts[i] == decide(task, float(mv[i - lag])))
                total += 1
        out[str(lag)] = agree / max(total, 1)
    return out


def reaction_delays(task: str, demos: Any) -> list[int]:
    """For each change of the strategy's key on the motion the screen showed (from the
    recorded states), the steps until the recorded action follows it (until the next change;
    changes not followed before the next one are left out)."""
    delays = []
    for t in demos.trajectories:
        acts = np.asarray(t.actions)
        mv = seen_motion(task, np.asarray(t.observations)[:-1])
        want = np.array([decide(task, float(m)) for m in mv])
        changes = np.flatnonzero(np.diff(want) != 0) + 1
        for k, c in enumerate(changes):
            end = changes[k + 1] if k + 1 < len(changes) else len(acts)
            hit = np.flatnonzero(acts[c:end] == want[c])
            if hit.size:
                delays.append(int(hit[0]))
    return delays


def _delay_summary(delays: list[int]) -> dict[str, Any]:
    d = np.asarray(delays)
    if not d.size:
        return {"n": 0}
    counts = np.bincount(d)
    return {
        "n": int(d.size),
        "mean": float(d.mean()),
        "median": float(np.median(d)),
        "counts": {str(k): int(v) for k, v in enumerate(counts) if v},
    }


def summarise(
    task: str, out: Path, log: PlayLog, fps: int, seconds: float, delay: int = 0
) -> dict[str, Any]:
    from irlkit.data import load_demonstrations

    report: dict[str, Any] = {"task": task, "fps": fps, "seconds": round(seconds, 1)}
    report["delay_frames"] = delay
    if not out.exists():
        report["saved"] = False
        return report
    demos = load_demonstrations(out)
    lengths = [len(t) for t in demos.trajectories]
    intervals = np.asarray(log.frame_intervals) * fps  # in frames of the recorder's speed
    loop = np.asarray(log.loop_ms)
    poll = np.asarray(log.poll_ms)
    report.update(recording_report(task, demos))
    report.update(
        player={
            "episodes_started": log.episodes_started,
            "start_presses": log.start_presses,
            "start_repeats": log.start_repeats,
            "frames_seen_per_episode": log.play_frames,
            "steps_recorded_minus_seen": [
                a - b for a, b in zip(lengths, log.play_frames, strict=False)
            ],
            "unreadable_frames": log.unreadable_frames,
            "key_changes": log.key_changes,
            "ended_by": log.ended_by,
        },
        frame_interval_frames={
            "median": float(np.median(intervals)) if intervals.size else None,
            "p99": float(np.percentile(intervals, 99)) if intervals.size else None,
            "max": float(intervals.max()) if intervals.size else None,
            "over_1.5": int((intervals > 1.5).sum()),
            "n": int(intervals.size),
        },
        latency={
            "grab_to_key_ms_median": float(np.median(loop)) if loop.size else None,
            "grab_to_key_ms_p95": float(np.percentile(loop, 95)) if loop.size else None,
            "poll_ms_median": float(np.median(poll)) if poll.size else None,
            "grab_estimate_key_ms_median": (
                np.median(np.asarray(log.parts_ms), axis=0).round(2).tolist()
                if log.parts_ms
                else None
            ),
            "frames_median": float(np.median(loop + poll / 2) * fps / 1000) if loop.size else None,
            "frames_p95": float(np.percentile(loop + poll, 95) * fps / 1000) if loop.size else None,
        },
    )
    return report


def recording_report(task: str, demos: Any) -> dict[str, Any]:
    """What a recording alone says (any recording, a person's too: ``--analyse``): episodes,
    successes, lengths, the summary and warnings, and how its actions follow the strategy on
    the motion its states show (the agreement at each lag, the delay after each change)."""
    from irlkit.data.trajectory import demonstration_warnings

    lengths = [len(t) for t in demos.trajectories]
    success = [bool(t.terminated) for t in demos.trajectories]
    lags = lag_fit(task, demos)
    return {
        "episodes": len(lengths),
        "successes": int(sum(success)),
        "success_rate": float(np.mean(success)),
        "mean_length": float(np.mean(lengths)),
        "lengths": lengths,
        "summary": demos.metadata.get("summary"),
        "metadata_fps": demos.metadata.get("fps"),
        "warnings": demonstration_warnings(demos, 3),
        "lag_agreement": lags,
        "lag_best": int(max(lags, key=lambda k: lags[k])),
        "reaction_delay_steps": _delay_summary(reaction_delays(task, demos)),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("task", choices=sorted(FPS))
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--out", type=Path, required=True, help="the recording (FILE.npz)")
    p.add_argument("--seed", type=int, default=0, help="the recorder's --seed")
    p.add_argument("--display", default=":99", help="for Xvfb when DISPLAY does not answer")
    p.add_argument("--irlkit", default=str(Path(sys.executable).with_name("irlkit")))
    p.add_argument("--poll", type=float, default=0.006, help="seconds between grabs")
    p.add_argument("--timeout", type=float, default=20.0, help="Esc after this long frozen")
    p.add_argument(
        "--delay",
        type=int,
        default=0,
        help="decide on the picture this many frames old (default 0: the loop's own latency)",
    )
    p.add_argument(
        "--analyse",
        action="store_true",
        help="play nothing: print what the recording --out says (any recording, a person's too)",
    )
    args = p.parse_args(argv)
    if args.analyse:
        from irlkit.data import load_demonstrations

        try:
            demos = load_demonstrations(args.out)
        except (OSError, ValueError) as e:  # DatasetError is a ValueError
            p.error(f"--out: {e}")
        print(json.dumps(recording_report(args.task, demos), indent=1))
        return 0
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1; got {args.episodes}")
    if args.delay < 0:
        p.error(f"--delay must be >= 0 frames; got {args.delay}")
    for tool in ("xdotool", "Xvfb"):
        if shutil.which(tool) is None:
            p.error(f"{tool} not found: apt-get install -y xvfb xdotool")
    if args.out.exists():
        p.error(f"--out {args.out} exists; the recorder would refuse it (choose another)")
    logfile = args.out.with_suffix(".log")
    display = os.environ.get("DISPLAY", "")
    xvfb = None
    if not display or not display_works(display):
        display = args.display
        xvfb = start_xvfb(display, args.out.with_suffix(".xvfb.log"))
    env = {k: v for k, v in os.environ.items() if k != "SDL_VIDEODRIVER"} | {"DISPLAY": display}
    os.environ["DISPLAY"] = display
    cmd = [args.irlkit, "record", args.task, "--episodes", str(args.episodes)]
    cmd += ["--out", str(args.out), "--seed", str(args.seed)]
    print("$", " ".join(cmd), f"(DISPLAY={display})", flush=True)
    t_start = time.perf_counter()
    with logfile.open("w") as fh:
        rec = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env)
    window: Window | None = None
    try:
        window = Window(rec.pid, display)
        print(f"window {window.wid} at {window.bbox}; playing", flush=True)
        log = play(args.task, window, args.poll, args.timeout, args.delay)
        rec.wait(timeout=30)
    finally:
        if window is not None:
            window.close()
        if rec.poll() is None:
            rec.terminate()
            rec.wait(timeout=10)
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait(timeout=10)
    seconds = time.perf_counter() - t_start
    print(logfile.read_text(), end="")
    report = summarise(args.task, args.out, log, FPS[args.task], seconds, args.delay)
    from irlkit._io import atomic_write_text

    path = args.out.with_suffix(".play.json")
    atomic_write_text(path, json.dumps(report, indent=1) + "\n")
    print(json.dumps({k: v for k, v in report.items() if k != "lengths"}, indent=1))
    print(f"report: {path}")
    return 0 if report.get("saved", True) else 1


if __name__ == "__main__":
    sys.exit(main())
