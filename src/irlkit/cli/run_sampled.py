"""`irlkit run mountaincar | mountaincar-nr00 | acrobot`: the sampled-state LP experiments.

Options left unset take the experiment config's documented default (or its quick variant's
with ``--quick``); only the options given on the command line override it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from irlkit.runs import default_run_dir

__all__ = [
    "acrobot",
    "app",
    "mountaincar",
    "mountaincar_nr00",
]

app = typer.Typer()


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


def _config(cls: Any, quick: bool, **given: Any) -> Any:
    """The config from the options actually given (``None`` means not given)."""
    kwargs = {k: v for k, v in given.items() if v is not None}
    try:
        return cls.quick(**kwargs) if quick else cls(**kwargs)
    except (TypeError, ValueError) as err:
        raise typer.BadParameter(str(err)) from None


@app.command("mountaincar")
def mountaincar(
    values: str | None = typer.Option(None, help="Value basis: rollout, td0, td1, gradient-mc."),
    demos: str | None = typer.Option(None, help="Demonstrations to clone (npz or Minari)."),
    sampler: str | None = typer.Option(None, help="S0: uniform (default), on-policy or demos."),
    n_states: int | None = typer.Option(None, "--states", help="|S0| (default 5000)."),
    step_width: float | None = typer.Option(None, help="Width of the step bases (0.2)."),
    seed_exact: bool = typer.Option(False, help="The seed's literal 8 steps over [-1.2, 0.4]."),
    gamma: float | None = typer.Option(None, help="Discount of the value basis (0.99)."),
    penalty: float | None = typer.Option(None, help="c in p(x) = min(x, c x) (2)."),
    seed: int | None = typer.Option(None, help="Seeds everything (0)."),
    quick: bool = typer.Option(False, help="A small, fast variant (for CI)."),
    out: Path | None = typer.Option(None, help="Run folder (default runs/mountaincar-TIME)."),
) -> None:
    """The seed report's MountainCar experiment: step bases, a cloned expert, eq. 13."""
    from irlkit.experiments import mountaincar as exp

    config = _config(
        exp.MountainCarConfig,
        quick,
        values=values,
        demos=demos,
        sampler=sampler,
        n_states=n_states,
        step_width=step_width,
        seed_exact=seed_exact or None,
        gamma=gamma,
        penalty=penalty,
        seed=seed,
    )
    res = exp.run(config, out or default_run_dir("mountaincar"), progress=True)
    _print_summary("mountaincar", res.metrics, res.out)


@app.command("mountaincar-nr00")
def mountaincar_nr00(
    task: str | None = typer.Option(None, help="NR00's task: steps (default) or bump."),
    n_gaussians: int | None = typer.Option(None, help="Gaussian bases over position (26)."),
    sigma: float | None = typer.Option(None, help="Their width (default: one centre spacing)."),
    n_states: int | None = typer.Option(None, "--states", help="|S0|, uniform (5000)."),
    gamma: float | None = typer.Option(None, help="Discount (0.99)."),
    seed: int | None = typer.Option(None, help="Seeds everything (0)."),
    quick: bool = typer.Option(False, help="A small, fast variant (for CI)."),
    out: Path | None = typer.Option(None, help="Run folder."),
) -> None:
    """NR00 section 4 on MountainCar: 26 Gaussians, the 120x120 planner's expert."""
    from irlkit.experiments import mountaincar as exp

    config = _config(
        exp.MountainCarNR00Config,
        quick,
        task=task,
        n_gaussians=n_gaussians,
        sigma=sigma,
        n_states=n_states,
        gamma=gamma,
        seed=seed,
    )
    res = exp.run(config, out or default_run_dir("mountaincar-nr00"), progress=True)
    _print_summary(f"mountaincar-nr00 ({config.task})", res.metrics, res.out)


@app.command("acrobot")
def acrobot(
    values: str | None = typer.Option(None, help="Value basis: rollout, td0, td1, gradient-mc."),
    expert: str | None = typer.Option(
        None,
        help="rollout (default: the planner improved by exact lookahead) or cloned "
        "(from --demos, else from synthetic episodes of --teacher).",
    ),
    teacher: str | None = typer.Option(
        None, help="With --expert cloned: planner (default) or controller."
    ),
    demos: str | None = typer.Option(
        None, help="Demonstrations to clone (npz or Minari); implies --expert cloned."
    ),
    sampler: str | None = typer.Option(None, help="S0: on-policy (default) or demos."),
    n_cells: int | None = typer.Option(None, help="Step bases per angle, d = n_cells^2 (12)."),
    n_states: int | None = typer.Option(None, "--states", help="|S0| (2000)."),
    n_heldout: int | None = typer.Option(None, "--heldout", help="Held-out states (300)."),
    n_improved: int | None = typer.Option(
        None, "--improved", help="Starts for the improved policy (100)."
    ),
    n_control: int | None = typer.Option(
        None,
        "--controls",
        help="Starts for each control's improved policy (10; 0: judged by re-optimisation only).",
    ),
    gamma: float | None = typer.Option(None, help="Discount of the value basis (0.99)."),
    reoptimize: bool | None = typer.Option(
        None,
        "--reoptimize/--no-reoptimize",
        help="Re-optimise each reward with the 4-D planner (on by default).",
    ),
    seed: int | None = typer.Option(None, help="Seeds everything (0)."),
    quick: bool = typer.Option(False, help="A small, fast variant (for CI)."),
    out: Path | None = typer.Option(None, help="Run folder."),
) -> None:
    """Acrobot, where the seed report failed: step bases over theta1 x theta2, eq. 13."""
    from irlkit.experiments import acrobot as exp

    if demos is not None and expert is None:
        expert = "cloned"
    config = _config(
        exp.AcrobotConfig,
        quick,
        values=values,
        expert=expert,
        teacher=teacher,
        demos=demos,
        sampler=sampler,
        n_cells=n_cells,
        n_states=n_states,
        n_heldout=n_heldout,
        n_improved=n_improved,
        n_control=n_control,
        gamma=gamma,
        reoptimize=reoptimize,
        seed=seed,
    )
    res = exp.run(config, out or default_run_dir("acrobot"), progress=True)
    _print_summary("acrobot", res.metrics, res.out)
