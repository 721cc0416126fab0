"""The ``irlkit`` command line: one Typer app, one module per command group."""

from __future__ import annotations

import typer

from irlkit.cli._errors import ErrorPathGroup

app = typer.Typer(
    cls=ErrorPathGroup,
    name="irlkit",
    help="Inverse reinforcement learning: recover the rewards under which behaviour is optimal.",
    no_args_is_help=True,
    add_completion=False,
)


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show the traceback of an error."),
) -> None:
    """Inverse reinforcement learning: recover the rewards under which behaviour is optimal.

    An error prints one line, `error: ...`, and exits with status 2; `irlkit --debug COMMAND`
    shows its traceback instead.
    """


# Each command module registers itself on `app` when imported. Keep one import per module here.
from irlkit.cli import activity as _activity  # noqa: E402, F401
from irlkit.cli import experts as _experts  # noqa: E402, F401
from irlkit.cli import gridworld as _gridworld  # noqa: E402, F401
from irlkit.cli import record as _record  # noqa: E402, F401
from irlkit.cli import run as _run  # noqa: E402, F401


def main() -> None:
    """Entry point of the ``irlkit`` console script."""
    app()
