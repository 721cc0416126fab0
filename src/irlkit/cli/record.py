"""`irlkit record`: keyboard demonstrations of MountainCar or Acrobot, saved episode by episode."""

from __future__ import annotations

import math
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

__all__ = [
    "Task",
    "app",
    "record",
]

app = typer.Typer()


class Task(StrEnum):
    """The tasks that can be played with the arrow keys."""

    mountaincar = "mountaincar"
    acrobot = "acrobot"


@app.command()
def record(
    task: Annotated[
        Task, typer.Argument(help="mountaincar (MountainCar-v0) or acrobot (Acrobot-v1)")
    ],
    episodes: Annotated[
        int,
        typer.Option(
            min=1, help="Stop after this many kept episodes (discarded ones do not count)."
        ),
    ] = 5,
    out: Annotated[
        str | None,
        typer.Option(
            help="Where to save: FILE.npz, a Minari dataset id (namespace/name-vN, under "
            "$MINARI_DATASETS_PATH) or a folder (absolute or starting with '.'). "
            "Default: demos/<task>-keyboard.npz."
        ),
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of the first episode's reset.")] = None,
    fps: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="Steps per second. Default: a speed a person can play, 16 for mountaincar "
            "(an episode lasts at most 12.5 s) and 8 for acrobot (at most 62.5 s): a 0.25 s "
            "reaction then spans the frames the human-like demonstrator waits (4 and 2), so a "
            "recording reacts on the scale of `demos generate --expert human`. At Gymnasium's "
            "render fps (30 and 15) an Acrobot player must change keys every 0.47 s "
            "(scripts/record_speed.py).",
        ),
    ] = None,
    countdown: Annotated[
        float,
        typer.Option(
            min=0.0,
            help="Seconds of countdown before each episode waits for its start key "
            "(an arrow or Space). Before it, and before the window closes after the last "
            "episode, the episode's final state stays on screen for min(1 s, this).",
        ),
    ] = 3.0,
    max_steps: Annotated[
        int | None, typer.Option(min=1, help="Episode time limit (default: Gymnasium's).")
    ] = None,
    append: Annotated[bool, typer.Option(help="Add episodes to an existing dataset.")] = False,
) -> None:
    """Play TASK with the arrow keys (left = push/torque left, right = right, none = no-op;
    both held: the one pressed last).

    Each episode counts down, then waits for an arrow key (or Space); a key held from before
    does not start it. P pauses and resumes, Backspace discards the episode in progress, Esc (or
    closing the window) ends. The window shows the episode, step, keys held and the goal. Each
    finished episode is saved at once, so Esc, SIGTERM or SIGKILL lose at most the episode in
    progress. At the end a summary of what was kept is printed (and stored in the dataset's
    metadata), with a warning when `irlkit run --demos` would refuse the demonstrations.
    """
    import gymnasium as gym

    from irlkit.data import recording
    from irlkit.data.recording import ENV_IDS, record_demonstrations

    if not math.isfinite(countdown):
        raise ValueError(f"--countdown must be a finite number of seconds >= 0; got {countdown}")
    recording.check_display()  # before a window or a file is made: NoDisplayError, one line
    env_id = ENV_IDS[task.value]
    target = out if out is not None else str(Path("demos") / f"{task.value}-keyboard.npz")
    env = gym.make(env_id, render_mode="rgb_array", max_episode_steps=max_steps)
    typer.echo(
        f"recording {episodes} episode(s) of {env_id} to {target}: each starts on an arrow key "
        "(or Space) after a countdown; arrows steer, P pauses, Backspace discards, Esc ends"
    )
    try:
        rec = record_demonstrations(
            env,
            target,
            episodes=episodes,
            seed=seed,
            fps=fps,
            countdown=countdown,
            append=append,
            echo=typer.echo,
        )
    except (ImportError, FileExistsError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from exc
    finally:
        env.close()
    _report(rec, task, target, append)


def _report(rec: Any, task: Task, target: str, append: bool) -> None:
    """What was kept, where it was saved, and the command to run next (or why not)."""
    typer.echo(f"summary: {rec.summary.text()}")
    if rec.path is None:
        typer.echo("nothing was saved")
        return
    if append and rec.dataset_summary != rec.summary:
        typer.echo(f"the dataset {rec.path} now holds: {rec.dataset_summary.text()}")
    else:
        typer.echo(f"saved to {rec.path}")
    for text in rec.warnings:
        typer.echo(f"warning: {text}", err=True)
    if rec.warnings:
        typer.echo(
            f"warning: irlkit run {task.value} --demos {target} refuses these demonstrations "
            "unless --force (no reward can be read from such play)",
            err=True,
        )
    else:
        typer.echo(f"next: irlkit run {task.value} --demos {target}")
