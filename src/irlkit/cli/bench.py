"""`irlkit bench`: tasks x demonstrators x methods x demonstration seeds (and sizes), every
recovered reward judged against the task's true reward, into one run folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from irlkit.cli._options import config_command

__all__ = ["app"]

app = typer.Typer()

RAY_HELP = (
    "Run the cells as Ray tasks on the existing cluster at this address (host:port of its "
    "head; needs the ray extra), with the same metrics as a local run."
)


def _execute(config: Any, out: Path | None, overwrite: bool, ray: str | None = None) -> None:
    from irlkit._run_folder import replacing_run
    from irlkit.bench import runner
    from irlkit.runs import default_run_dir

    out_dir = out or default_run_dir("bench")
    with replacing_run(out_dir, overwrite=overwrite) as stage:  # checked before the work
        result = runner.run(config, stage, progress=True, ray_address=ray)
    print_summary(result, out_dir)


def print_summary(result: Any, out_dir: Path) -> None:
    """The bench's console table (the gap closed per task, demonstrator, size and method) and
    where its report is; also what ``irlkit run --config`` prints after repeating a bench."""
    from rich.console import Console
    from rich.table import Table

    from irlkit.bench import report

    console = Console()
    table = Table(title="irlkit bench: the gap closed between the constant reward and the truth")
    for name in report.CONSOLE_HEADER:
        table.add_column(name)
    for row in report.console_rows(result.summary["rows"]):
        table.add_row(*row)
    console.print(table)
    failed = result.summary["n_failed"]
    typer.echo(  # not wrapped: the path stays whole to copy
        f"{result.summary['n_cells']} cells ({failed} could not fit); every seed's interval, "
        f"the clone and transfer: {out_dir / 'report.md'}"
    )


FULL_HELP = (
    "The whole grid: every demonstrator (planner, boltzmann, human) x seeds 0-4, five times the "
    "default's cells (the default: the planner's demonstrations, seeds 0-2); hours on two "
    "cores. Flags given with it still apply."
)
SAVE_DEMOS_HELP = (
    "Write the demonstrations of every cell a peer runs on (finite tasks, seals' MountainCar "
    "and CartPole) into this folder, one folder per task, demonstrator, size and seed, for a "
    "peer's script (benchmarks/peers/run_peers.py); then --peers FOLDER judges its files. "
    "Runs no cell."
)


def _intercept(
    extras: dict[str, Any], given: dict[str, Any], quick: bool, out: Path | None, overwrite: bool
) -> bool:
    """``--full`` (the whole grid), ``--ray ADDRESS`` (the cells on that cluster): build the
    config here and run it; ``--save-demos``: write the peers' demonstrations
    (:func:`_save_demos`)."""
    from irlkit.bench.config import BenchConfig

    address, full = extras.get("ray"), bool(extras.get("full"))
    demos = extras.get("save_demos")
    if address is None and not full and demos is None:
        return False
    if full and quick:
        raise typer.BadParameter("--full and --quick exclude each other", param_hint="--full")
    chosen = {k: v for k, v in given.items() if v is not None}
    build = BenchConfig.full if full else BenchConfig.quick if quick else BenchConfig
    try:
        config = build(**chosen)
    except (TypeError, ValueError) as err:
        raise typer.BadParameter(str(err)) from None
    if demos is not None:
        _save_demos(config, demos)
    else:
        _execute(config, out, overwrite, ray=address)
    return True


def _save_demos(config: Any, folder: Path) -> None:
    """``--save-demos FOLDER``: the demonstrations of the config's cells a peer runs on."""
    from irlkit.bench.peer_demos import save_demonstrations

    try:
        written = save_demonstrations(config, folder)
    except ValueError as err:
        raise typer.BadParameter(str(err)) from None
    typer.echo(f"{len(written)} demonstration folders written under {folder}")


def _register() -> None:
    from irlkit.bench.config import BenchConfig

    config_command(
        app,
        "bench",
        BenchConfig,
        _execute,
        doc="Judge every method's recovered reward against each task's true reward: the share "
        "of the gap closed between the constant reward and the truth, beside the nulls.",
        flags={"tasks": "--task", "demonstrators": "--demonstrator", "methods": "--method"},
        extras={
            "ray": (str | None, typer.Option(None, "--ray", help=RAY_HELP)),
            "full": (bool, typer.Option(False, "--full", help=FULL_HELP)),
            "save_demos": (
                Path | None,
                typer.Option(None, "--save-demos", help=SAVE_DEMOS_HELP),
            ),
        },
        intercept=_intercept,
    )


_register()
