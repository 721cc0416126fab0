"""`irlkit record`: keyboard demonstrations of MountainCar or Acrobot, saved episode by episode."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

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
    episodes: Annotated[int, typer.Option(min=1, help="Stop after this many episodes.")] = 5,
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
        int | None, typer.Option(min=1, help="Steps per second (default: the env's render fps).")
    ] = None,
    max_steps: Annotated[
        int | None, typer.Option(min=1, help="Episode time limit (default: Gymnasium's).")
    ] = None,
    append: Annotated[bool, typer.Option(help="Add episodes to an existing dataset.")] = False,
) -> None:
    """Play TASK with the arrow keys (left = push/torque left, right = right, none = no-op).

    Each finished episode is saved at once, so closing the window (or Esc) loses at most the
    episode in progress.
    """
    import gymnasium as gym

    from irlkit.data.recording import ENV_IDS, record_demonstrations

    env_id = ENV_IDS[task.value]
    target = out if out is not None else str(Path("demos") / f"{task.value}-keyboard.npz")
    env = gym.make(env_id, render_mode="rgb_array", max_episode_steps=max_steps)
    typer.echo(f"recording {episodes} episode(s) of {env_id} to {target}; arrows steer, Esc quits")
    try:
        saved = record_demonstrations(
            env, target, episodes=episodes, seed=seed, fps=fps, append=append, echo=typer.echo
        )
    except (ImportError, FileExistsError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from exc
    finally:
        env.close()
    typer.echo(f"recorded {len(saved)} of {episodes} episode(s) into {target}")
