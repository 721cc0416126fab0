"""`irlkit run continuous-grid`: NR00 section 5, trajectory-based LP IRL on the continuous grid."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from irlkit._run_folder import replacing_run
from irlkit.cli._options import config_command
from irlkit.runs import default_run_dir

__all__ = ["app"]

app = typer.Typer()


def _execute(config: Any, out: Path | None, overwrite: bool) -> None:
    from irlkit.experiments import continuous_grid as exp

    out_dir = out or default_run_dir("continuous-grid")
    with replacing_run(out_dir, overwrite=overwrite) as stage:  # checked before the work
        result = exp.run(config, stage, progress=True)
    print_summary(config, result.metrics, out_dir)


def print_summary(config: Any, m: dict[str, Any], out_dir: Path) -> None:
    """The continuous grid's table, its target, its basis floor and its folder."""
    from irlkit.experiments import continuous_grid as exp

    console = Console()
    table = Table(title=f"NR00 continuous grid: disagreement ({config.runs} runs)")
    for name in exp.SUMMARY_HEADER:
        table.add_column(name)
    for row in exp.summary_rows(m):
        table.add_row(*row)
    console.print(table)
    tgt = m["target"]
    if tgt["met"] is not None:
        console.print(
            f"iteration {tgt['iteration']}: {tgt['mean_at_iteration']:.4f} "
            f"(target <= {tgt['threshold']:.2f}: {'met' if tgt['met'] else 'NOT met'})"
        )
    console.print(
        f"basis floor (projected true reward): {m['projected_reward_disagreement']:.4f}; "
        f"{m['seconds']:.1f} s"
    )
    console.print(f"run folder: {out_dir}")


def _register() -> None:
    from irlkit.experiments.continuous_grid import ContinuousGridConfig

    config_command(
        app,
        "continuous-grid",
        ContinuousGridConfig,
        _execute,
        doc="Recover the continuous grid's reward from trajectories (NR00 section 5, Fig. 5).",
        flags={"common_random_numbers": "--common-random-numbers/--independent"},
    )


_register()
