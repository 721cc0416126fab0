"""`irlkit gridworld`: NR00's 5x5 grid world, finite-state LP IRL."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from irlkit.runs import default_run_dir

__all__ = [
    "app",
    "gridworld",
]

app = typer.Typer()


@app.command()
def gridworld(
    lam: list[str] = typer.Option(
        ["0", "auto"], "--lam", help="L1 weight: a number >= 0 or 'auto'. Repeat for several."
    ),
    gamma: float = typer.Option(0.9, help="Discount (not given in NR00)."),
    rmax: float = typer.Option(1.0, help="Bound on |R| (not given in NR00)."),
    seed: int = typer.Option(0, help="Seeds the expert's choice among tied optimal actions."),
    out: Path | None = typer.Option(None, help="Run folder (default runs/gridworld-TIMESTAMP)."),
) -> None:
    """Recover the reward of NR00's 5x5 grid world with the finite-state LP (NR00 section 3)."""
    from irlkit.experiments import gridworld as exp

    try:
        config = exp.GridworldConfig(lams=tuple(lam), gamma=gamma, r_max=rmax, seed=seed)
    except ValueError as err:
        raise typer.BadParameter(str(err)) from None
    out_dir = out or default_run_dir("gridworld")
    result = exp.run(config, out_dir)
    console = Console()
    table = Table(title=f"NR00 grid world (lambda0 = {result.metrics['lambda0']:.4f})")
    for name in exp.SUMMARY_HEADER:
        table.add_column(name)
    for row in exp.summary_rows(result.metrics):
        table.add_row(*row)
    console.print(table)
    console.print(f"run folder: {result.out}")
