"""`irlkit gridworld`: NR00's 5x5 grid world, finite-state LP IRL."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from irlkit._run_folder import replacing_run
from irlkit.cli._errors import check_discount, check_positive
from irlkit.cli._options import config_command
from irlkit.runs import default_run_dir

__all__ = ["app"]

app = typer.Typer()


def _execute(config: Any, out: Path | None, overwrite: bool) -> None:
    from irlkit.cli._sizes import check_gridworld
    from irlkit.experiments import gridworld as exp

    check_gridworld(config.size)  # before the transition matrix is allocated
    out_dir = out or default_run_dir("gridworld")
    with replacing_run(out_dir, overwrite=overwrite) as stage:  # checked before the work
        result = exp.run(config, stage)
    print_summary(result.metrics, out_dir)


def print_summary(metrics: dict[str, Any], out_dir: Path) -> None:
    """The grid world's table, its degenerate rewards, its folder and its verdict."""
    from irlkit.cli._verdict import gridworld_verdict
    from irlkit.experiments import gridworld as exp

    console = Console()
    table = Table(title=f"NR00 grid world (lambda0 = {metrics['lambda0']:.4f})")
    for name in exp.SUMMARY_HEADER:
        table.add_column(name)
    for row in exp.summary_rows(metrics):
        table.add_row(*row)
    console.print(table)
    for r in metrics["results"]:
        if r["degenerate"]:
            console.print(
                f"lambda {r['label']}: DEGENERATE: no state prefers the expert's action strictly "
                "(every policy is optimal under this reward)"
            )
    console.print(f"run folder: {out_dir}")
    console.print(gridworld_verdict(metrics), soft_wrap=True, highlight=False)


def _precheck(given: dict[str, Any]) -> None:
    from irlkit.experiments.gridworld import parse_lambda

    for lam in given.get("lams") or ():
        try:
            parse_lambda(lam)
        except ValueError as exc:
            raise ValueError(f"--lam {lam!r}: {exc}") from None
    check_discount(given.get("gamma"))
    check_positive(given.get("r_max"), "--rmax")


def _register() -> None:
    from irlkit.experiments.gridworld import GridworldConfig

    config_command(
        app,
        "gridworld",
        GridworldConfig,
        _execute,
        doc="Recover the reward of NR00's 5x5 grid world with the finite-state LP (NR00 s. 3).",
        flags={"lams": "--lam", "r_max": "--rmax"},
        precheck=_precheck,
    )


_register()
