"""`irlkit run mountaincar | mountaincar-nr00 | acrobot`: the sampled-state LP experiments."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from irlkit.cli.run import run_app
from irlkit.runs import default_run_dir


def _print_summary(title: str, metrics: dict[str, Any], out: Path | None) -> None:
    from irlkit.experiments.report import metrics_table

    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for label, value in metrics_table(metrics):
        table.add_row(label, value)
    console = Console()
    console.print(table)
    console.print(f"run folder: {out}")


def _config(cls: Any, quick: bool, **kwargs: Any) -> Any:
    try:
        return cls.quick(**kwargs) if quick else cls(**kwargs)
    except ValueError as err:
        raise typer.BadParameter(str(err)) from None


@run_app.command("mountaincar")
def mountaincar(
    values: str = typer.Option("rollout", help="Value basis: rollout, td0, td1 or gradient-mc."),
    demos: str | None = typer.Option(None, help="Demonstrations to clone (npz or Minari)."),
    sampler: str = typer.Option("uniform", help="S0: uniform, on-policy or demos."),
    n_states: int = typer.Option(5000, "--states", help="|S0|."),
    step_width: float = typer.Option(0.2, help="Width of the step bases over position."),
    seed_exact: bool = typer.Option(False, help="The seed's literal 8 steps over [-1.2, 0.4]."),
    gamma: float = typer.Option(0.99, help="Discount of the value basis."),
    penalty: float = typer.Option(2.0, help="c in p(x) = min(x, c x)."),
    seed: int = typer.Option(0, help="Seeds everything."),
    quick: bool = typer.Option(False, help="A small, fast variant (for CI)."),
    out: Path | None = typer.Option(None, help="Run folder (default runs/mountaincar-TIME)."),
) -> None:
    """The seed report's MountainCar experiment: step bases, a cloned expert, eq. 13."""
    from irlkit.experiments import mountaincar as exp

    kwargs: dict[str, Any] = {
        "values": values,
        "demos": demos,
        "sampler": sampler,
        "step_width": step_width,
        "seed_exact": seed_exact,
        "gamma": gamma,
        "penalty": penalty,
        "seed": seed,
    }
    if not quick:
        kwargs["n_states"] = n_states
    config = _config(exp.MountainCarConfig, quick, **kwargs)
    res = exp.run(config, out or default_run_dir("mountaincar"), progress=True)
    _print_summary("mountaincar", res.metrics, res.out)


@run_app.command("mountaincar-nr00")
def mountaincar_nr00(
    task: str = typer.Option("steps", help="NR00's task: steps (-1 per step) or bump."),
    n_gaussians: int = typer.Option(26, help="Gaussian bases over position."),
    sigma: float | None = typer.Option(None, help="Their width (default: one centre spacing)."),
    n_states: int = typer.Option(5000, "--states", help="|S0| (uniform)."),
    gamma: float = typer.Option(0.99, help="Discount."),
    seed: int = typer.Option(0, help="Seeds everything."),
    quick: bool = typer.Option(False, help="A small, fast variant (for CI)."),
    out: Path | None = typer.Option(None, help="Run folder."),
) -> None:
    """NR00 section 4 on MountainCar: 26 Gaussians, the 120x120 planner's expert."""
    from irlkit.experiments import mountaincar as exp

    kwargs: dict[str, Any] = {
        "task": task,
        "n_gaussians": n_gaussians,
        "sigma": sigma,
        "gamma": gamma,
        "seed": seed,
    }
    if not quick:
        kwargs["n_states"] = n_states
    config = _config(exp.MountainCarNR00Config, quick, **kwargs)
    res = exp.run(config, out or default_run_dir("mountaincar-nr00"), progress=True)
    _print_summary(f"mountaincar-nr00 ({task})", res.metrics, res.out)


@run_app.command("acrobot")
def acrobot(
    values: str = typer.Option("rollout", help="Value basis: rollout, td0, td1 or gradient-mc."),
    demos: str | None = typer.Option(None, help="Demonstrations to clone (npz or Minari)."),
    sampler: str = typer.Option("on-policy", help="S0: on-policy or demos."),
    n_cells: int = typer.Option(12, help="Step bases per angle (d = n_cells^2)."),
    n_states: int = typer.Option(5000, "--states", help="|S0|."),
    gamma: float = typer.Option(0.99, help="Discount of the value basis."),
    reoptimize: bool = typer.Option(False, help="Also re-optimise with the 4-D planner (slow)."),
    seed: int = typer.Option(0, help="Seeds everything."),
    quick: bool = typer.Option(False, help="A small, fast variant (for CI)."),
    out: Path | None = typer.Option(None, help="Run folder."),
) -> None:
    """Acrobot, where the seed report failed: step bases over theta1 x theta2, eq. 13."""
    from irlkit.experiments import acrobot as exp

    kwargs: dict[str, Any] = {
        "values": values,
        "demos": demos,
        "sampler": sampler,
        "gamma": gamma,
        "reoptimize": reoptimize,
        "seed": seed,
    }
    if not quick:
        kwargs["n_states"] = n_states
        kwargs["n_cells"] = n_cells
    config = _config(exp.AcrobotConfig, quick, **kwargs)
    res = exp.run(config, out or default_run_dir("acrobot"), progress=True)
    _print_summary("acrobot", res.metrics, res.out)
