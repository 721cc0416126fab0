"""The ``irlkit`` command line: one Typer app per module, composed here."""

from __future__ import annotations

import typer

from irlkit.cli import activity, bench, experts, gridworld, record, run
from irlkit.cli._errors import ErrorPathGroup

__all__ = [
    "app",
    "main",
]

app = typer.Typer(
    cls=ErrorPathGroup,
    name="irlkit",
    help="Inverse reinforcement learning: recover the rewards under which behaviour is optimal.",
    no_args_is_help=True,
    add_completion=False,
)


def _version(value: bool) -> None:
    if value:
        import irlkit

        typer.echo(f"irlkit {irlkit.__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show the traceback of an error."),
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Inverse reinforcement learning: recover the rewards under which behaviour is optimal.

    An error prints one line, `error: ...`, and exits with status 2; `irlkit --debug COMMAND`
    shows its traceback instead.
    """


# The single commands first, then the groups: the order of ``irlkit --help``.
app.add_typer(experts.app)
app.add_typer(gridworld.app)
app.add_typer(record.app)
app.add_typer(bench.app)
app.add_typer(activity.app, name="activity")
app.add_typer(experts.demos_app, name="demos")
app.add_typer(run.app, name="run")


def main() -> None:
    """Entry point of the ``irlkit`` console script."""
    app()
