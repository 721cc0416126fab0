"""`irlkit run NAME`: the experiments (MountainCar, Acrobot, NR00's), each writing a run folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from irlkit.cli import run_continuous_grid, run_sampled
from irlkit.cli._options import OVERWRITE_HELP

__all__ = [
    "app",
]

app = typer.Typer(
    help="Run an experiment: mountaincar, mountaincar-nr00, acrobot, continuous-grid, gym; or "
    "repeat one with --config runs/X/config.json.",
    no_args_is_help=True,
)
# One module per experiment defines its commands; they are merged into ``irlkit run``.
app.add_typer(run_continuous_grid.app)
app.add_typer(run_sampled.app)


@app.callback(invoke_without_command=True)
def _run(
    ctx: typer.Context,
    config: Path | None = typer.Option(
        None, help="Repeat the run this config.json (or run folder) describes."
    ),
    out: Path | None = typer.Option(None, help="With --config: the new run folder."),
    overwrite: bool = typer.Option(False, help="With --config: " + OVERWRITE_HELP),
) -> None:
    """Run an experiment, or repeat one from its config.json (same metrics.json, byte for byte)."""
    if ctx.invoked_subcommand is not None:
        if config is not None or out is not None or overwrite:
            raise typer.BadParameter(
                "--config/--out/--overwrite before a command: give --out and --overwrite after "
                "the command, or --config alone"
            )
        return
    if config is None:
        typer.echo(ctx.get_help())
        raise typer.Exit(0)
    from irlkit._run_folder import replacing_run
    from irlkit.runs import default_run_dir, load_run_config, repeat_run

    try:
        name, loaded = load_run_config(config)  # a bad config fails before --out is looked at
    except UnicodeDecodeError:
        raise typer.BadParameter(
            f"{config} is not a config.json (not UTF-8 text: a binary file?); give the "
            "config.json of a run folder, or the folder",
            param_hint="--config",
        ) from None
    except (ValueError, FileNotFoundError) as exc:
        text = str(exc) if str(config) in str(exc) else f"{config}: {exc}"
        raise typer.BadParameter(text, param_hint="--config") from None
    target = out if out is not None else default_run_dir(name)
    with replacing_run(target, overwrite=overwrite) as stage:  # checked before the work
        result = repeat_run(config, stage, progress=True)
    typer.echo(f"repeated {config}:")
    if name == "bench":  # a bench's result is its summary of cells, not one run's metrics
        from irlkit.cli.bench import print_summary

        print_summary(result, target)
        return
    _print_summary(name, loaded, result.metrics, target)


def _print_summary(name: str, config: Any, metrics: dict[str, Any], out: Path) -> None:
    """The summary the experiment's own command prints: its table, folder and verdict."""
    from irlkit.cli import gridworld

    if name == "gridworld":
        gridworld.print_summary(metrics, out)
    elif name == "continuous-grid":
        run_continuous_grid.print_summary(config, metrics, out)
    else:
        title = f"gym {config.env_id}" if name == "gym" else name
        run_sampled.print_summary(title, metrics, out)
