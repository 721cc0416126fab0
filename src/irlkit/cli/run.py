"""`irlkit run NAME`: the seed report's experiments and NR00's, each writing a run folder."""

from __future__ import annotations

import typer

from irlkit.cli import run_continuous_grid, run_sampled

__all__ = [
    "app",
]

app = typer.Typer(
    help="Run an experiment: mountaincar, mountaincar-nr00, acrobot, continuous-grid.",
    no_args_is_help=True,
)
# One module per experiment defines its commands; they are merged into ``irlkit run``.
app.add_typer(run_continuous_grid.app)
app.add_typer(run_sampled.app)
