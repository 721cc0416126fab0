"""`irlkit run NAME`: the seed report's experiments and NR00's, each writing a run folder."""

from __future__ import annotations

import typer

from irlkit.cli import app

run_app = typer.Typer(
    help="Run an experiment: mountaincar, mountaincar-nr00, acrobot, continuous-grid.",
    no_args_is_help=True,
)
app.add_typer(run_app, name="run")

# One module per experiment registers its command on `run_app` when imported.
from irlkit.cli import run_continuous_grid as _run_continuous_grid  # noqa: E402, F401
from irlkit.cli import run_sampled as _run_sampled  # noqa: E402, F401
