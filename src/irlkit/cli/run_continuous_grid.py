"""`irlkit run continuous-grid`: NR00 section 5, trajectory-based LP IRL on the continuous grid."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from irlkit.runs import default_run_dir

__all__ = [
    "app",
    "continuous_grid",
]

app = typer.Typer()


@app.command("continuous-grid")
def continuous_grid(
    iterations: int | None = typer.Option(None, help="LP iterations per run (default 25)."),
    trajectories: int | None = typer.Option(
        None, help="Monte Carlo trajectories per policy evaluation, m (default 5000)."
    ),
    horizon: int | None = typer.Option(None, help="Steps per trajectory (default 30)."),
    runs: int | None = typer.Option(None, help="Independent runs, seeds seed.. (default 5)."),
    sigma: float | None = typer.Option(None, help="Width of the 15x15 Gaussians (default 1/14)."),
    grid_size: int | None = typer.Option(None, help="Planner grid per dimension (default 50)."),
    quadrature: int | None = typer.Option(
        None, help="Noise quadrature points per dimension in the planner's model (default 8)."
    ),
    noise_samples: int | None = typer.Option(
        None, help="If > 0: sampled noise draws in the planner's model instead of quadrature."
    ),
    tolerance: float | None = typer.Option(
        None, help="Actions within this of the best true Q count as optimal (default 1e-3)."
    ),
    seed: int | None = typer.Option(None, help="Seed of the first run and the held-out states."),
    independent: bool = typer.Option(
        False, help="Fresh starts and noise per policy evaluation (no common random numbers)."
    ),
    quick: bool = typer.Option(False, help="A few-second variant (2 runs, 3 iterations)."),
    out: Path | None = typer.Option(
        None, help="Run folder (default runs/continuous-grid-TIMESTAMP)."
    ),
) -> None:
    """Recover the continuous grid's reward from trajectories (NR00 section 5, Fig. 5)."""
    from irlkit.experiments import continuous_grid as exp

    given: dict[str, Any] = {
        "iterations": iterations,
        "trajectories": trajectories,
        "horizon": horizon,
        "runs": runs,
        "sigma": sigma,
        "grid_size": grid_size,
        "quadrature": quadrature,
        "noise_samples": noise_samples,
        "tolerance": tolerance,
        "seed": seed,
    }
    overrides = {k: v for k, v in given.items() if v is not None}
    if independent:
        overrides["common_random_numbers"] = False
    try:
        if quick:
            config = exp.ContinuousGridConfig.quick(**overrides)
        else:
            config = dataclasses.replace(exp.ContinuousGridConfig(), **overrides)
    except ValueError as err:
        raise typer.BadParameter(str(err)) from None
    out_dir = out or default_run_dir("continuous-grid")
    result = exp.run(config, out_dir, progress=True)
    m = result.metrics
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
    console.print(f"run folder: {result.out}")
