"""`irlkit run mountaincar | mountaincar-nr00 | acrobot`: the sampled-state LP experiments.

The options are the fields of each experiment's config dataclass (:mod:`irlkit.cli._options`):
left unset, a field takes the config's default (or its quick variant's with ``--quick``); the
help shows both, read from the dataclass itself.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from irlkit.cli._options import config_command
from irlkit.runs import default_run_dir

__all__ = ["app"]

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


def _execute(name: str, module: str, title: Callable[[Any], str] | None = None) -> Any:
    """Run ``module.run(config, out)`` with a progress display and print the summary."""

    def execute(config: Any, out: Path | None) -> None:
        import importlib

        exp = importlib.import_module(module)
        slug = name if name != "gym" else f"gym-{config.env_id.replace('/', '-')}"
        res = exp.run(config, out or default_run_dir(slug), progress=True)
        _print_summary(title(config) if title else name, res.metrics, res.out)

    return execute


def _register() -> None:
    from irlkit.experiments import acrobot, gym, mountaincar

    config_command(
        app,
        "mountaincar",
        mountaincar.MountainCarConfig,
        _execute("mountaincar", "irlkit.experiments.mountaincar"),
        doc="The seed report's MountainCar experiment: step bases, a cloned expert, eq. 13.",
        flags={"n_states": "--states", "n_heldout": "--heldout"},
    )
    config_command(
        app,
        "mountaincar-nr00",
        mountaincar.MountainCarNR00Config,
        _execute(
            "mountaincar-nr00",
            "irlkit.experiments.mountaincar",
            lambda c: f"mountaincar-nr00 ({c.task})",
        ),
        doc="NR00 section 4 on MountainCar: 26 Gaussians, the 120x120 planner's expert.",
        flags={"n_states": "--states", "n_heldout": "--heldout"},
    )

    def demos_mean_cloned(given: dict[str, Any]) -> dict[str, Any]:
        if given.get("demos") is not None and given.get("expert") is None:
            given["expert"] = "cloned"
        return given

    config_command(
        app,
        "acrobot",
        acrobot.AcrobotConfig,
        _execute("acrobot", "irlkit.experiments.acrobot"),
        doc="Acrobot, where the seed report failed: step bases over theta1 x theta2, eq. 13. "
        "--demos implies --expert cloned.",
        flags={
            "n_states": "--states",
            "n_heldout": "--heldout",
            "n_improved": "--improved",
            "n_control": "--controls",
        },
        adjust=demos_mean_cloned,
    )
    config_command(
        app,
        "gym",
        gym.GymConfig,
        _execute("gym", "irlkit.experiments.gym", lambda c: f"gym {c.env_id}"),
        doc="Any state-settable Gymnasium env: step bases, the planner, eq. 13, re-optimised "
        "controls.",
        flags={"n_states": "--states", "n_heldout": "--heldout", "n_eval": "--eval"},
        argument="env_id",
    )


_register()
