"""The ``irlkit`` command line: one Typer app per module, composed here."""

from __future__ import annotations

import typer

from irlkit.cli import activity, experts, gridworld, record, run

__all__ = [
    "app",
    "main",
]

app = typer.Typer(
    name="irlkit",
    help="Inverse reinforcement learning: recover the rewards under which behaviour is optimal.",
    no_args_is_help=True,
    add_completion=False,
)


@app.callback()
def _root() -> None:
    """Inverse reinforcement learning: recover the rewards under which behaviour is optimal."""


# The single commands first, then the groups: the order of ``irlkit --help``.
app.add_typer(experts.app)
app.add_typer(gridworld.app)
app.add_typer(record.app)
app.add_typer(activity.app, name="activity")
app.add_typer(experts.demos_app, name="demos")
app.add_typer(run.app, name="run")


def main() -> None:
    """Entry point of the ``irlkit`` console script."""
    app()
