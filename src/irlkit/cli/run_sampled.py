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

from irlkit._run_folder import check_replaceable, replacing_run
from irlkit.cli._errors import check_at_least, check_discount, check_positive
from irlkit.cli._options import config_command
from irlkit.runs import default_run_dir

#: Why the sampled-state experiments refuse gamma = 1 up front.
NO_HORIZON = "the value basis is infinite-horizon and the command line cannot set a horizon"

__all__ = ["app"]

app = typer.Typer()


def print_summary(title: str, metrics: dict[str, Any], out: Path | None) -> None:
    """The run's metrics table (success rates left out on a goal-less task), its folder, and
    the verdict from its controls last; a repeated ``--demos`` run's (``ENV-demos``, metrics by
    method) as that run printed it (:func:`print_demos_summary`)."""
    from irlkit.cli._verdict import run_verdict, task_metrics
    from irlkit.experiments.report import metrics_table

    env = title.removesuffix("-demos")
    if env != title and env in DEMO_ENV_IDS and out is not None:
        print_demos_summary(env, metrics, out)
        return

    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for label, value in metrics_table(task_metrics(metrics)):
        table.add_row(label, value)
    console = Console()
    console.print(table)
    console.print(f"run folder: {out}")
    console.print(run_verdict(metrics), soft_wrap=True, highlight=False)


def _check(given: dict[str, Any]) -> None:
    """The checks that name a flag, on the given options (None: not given) before any work."""
    check_discount(given.get("gamma"), why=NO_HORIZON)
    check_at_least(given.get("penalty"), 1.0, "--penalty")
    check_positive(given.get("step_width"), "--step-width")
    check_positive(given.get("sigma"), "--sigma")
    grid = given.get("planner_grid")
    for nodes in grid if isinstance(grid, tuple) else (grid,):
        if nodes is not None and nodes < 2:
            raise ValueError(f"--planner-grid needs at least 2 nodes per dimension; got {grid}")


def _execute(name: str, module: str, title: Callable[[Any], str] | None = None) -> Any:
    """Run ``module.run(config, out)`` with a progress display and print the summary."""

    def execute(config: Any, out: Path | None, overwrite: bool) -> None:
        import importlib

        from irlkit.cli._sizes import check_sampled

        check_sampled(config, name)  # before the folder, the env or any array
        slug = name if name != "gym" else f"gym-{config.env_id.replace('/', '-')}"
        out = out or default_run_dir(slug)
        with replacing_run(out, overwrite=overwrite) as stage:  # checked before the work
            exp = importlib.import_module(module)
            res = exp.run(config, stage, progress=True)
        print_summary(title(config) if title else name, res.metrics, out)

    return execute


METHOD_HELP = (
    "With --demos: lp (eq. 13 on the cloned policy), trajectory-lp (NR00 s. 5 from the "
    "demonstrated returns), likelihood (Boltzmann choices), mce (MCE IRL on the planner's "
    "grid), mlirl (maximum-likelihood IRL on the planner's grid), all (one table), or default "
    "(the task's default method, irlkit.experiments.demos.DEFAULT_METHOD)."
)
FORCE_HELP = (
    "Run even when the demonstrations never reach the goal or hold a single action "
    "(refused otherwise)."
)
MLIRL_FIRST_KEY_HELP = (
    "With --demos: how mlirl counts each episode's first key: bias (default: a choice with a "
    "key preference of its own, outside the reward), choice (a choice among the keys like any "
    "other), free (left out) or lapse (a lapse rate of its own)."
)
MLIRL_GOAL_HELP = (
    "With --demos: prefer (default: among mlirl's cross-validated candidates, the best-scored "
    "whose planned policy reaches the goal from the demonstrated starts) or ignore (the "
    "held-out score alone)."
)
ALPHA_RESAMPLES_HELP = (
    "With --demos: refits on random halves of the episodes that give each recovered alpha its "
    "intervals (the profile likelihood instead where the method has one); 0: none. Default 3 "
    "(irlkit.experiments.demos.intervals)."
)
DEMO_OPTIONS: dict[str, tuple[Any, Any]] = {
    "method": (str | None, typer.Option(None, help=METHOD_HELP)),
    "force": (bool, typer.Option(False, help=FORCE_HELP)),
    "mlirl_first_key": (str | None, typer.Option(None, help=MLIRL_FIRST_KEY_HELP)),
    "mlirl_goal": (str | None, typer.Option(None, help=MLIRL_GOAL_HELP)),
    "alpha_resamples": (int | None, typer.Option(None, help=ALPHA_RESAMPLES_HELP)),
    "task": (
        str | None,
        typer.Option(
            None,
            help="With --demos: judge the recovered rewards against this task's true reward "
            "(irlkit.tasks, e.g. mountaincar-pothole; module:attribute for your own), beside "
            "its constant null, as one irlkit bench cell per method.",
        ),
    ),
}
#: The Gymnasium id of the demonstrations each ``irlkit run ENV --demos`` takes.
DEMO_ENV_IDS = {"mountaincar": "MountainCar-v0", "acrobot": "Acrobot-v1"}
#: The demonstration run's options that are fields of DemoRunConfig, by flag.
MLIRL_FLAGS = {
    "mlirl_first_key": "--mlirl-first-key",
    "mlirl_goal": "--mlirl-goal",
    "alpha_resamples": "--alpha-resamples",
}


def _run_demos(
    env: str,
    demos: str | None,
    method: str | None,
    force: bool,
    quick: bool,
    seed: int | None,
    out: Path | None,
    overwrite: bool = False,
    mlirl: dict[str, str] | None = None,
    task: str | None = None,
) -> None:
    """``irlkit run ENV --demos D --method M`` (:mod:`irlkit.experiments.demos`); ``mlirl``: the
    given options of :data:`MLIRL_FLAGS` (mlirl's and ``--alpha-resamples``), by field;
    ``task``: judged against that task's true reward instead (:func:`_judge_on_task`)."""
    from irlkit.data import load_demonstrations
    from irlkit.experiments import demos as exp

    if demos is None:
        raise ValueError("--method needs --demos")
    resamples = (mlirl or {}).get("alpha_resamples")
    if resamples is not None and int(resamples) < 0:
        raise ValueError(f"--alpha-resamples must be >= 0 (0: no intervals); got {resamples}")
    if resamples is not None and task is not None:
        raise ValueError(
            "--alpha-resamples does not apply with --task: the bench's cells fit each method "
            "once, and judge it by the gap closed with its interval over the starts"
        )
    kwargs: dict[str, Any] = {"env": env, "demos": demos, "method": method or "default"}
    kwargs.update(mlirl or {})
    if seed is not None:
        kwargs["seed"] = seed
    try:  # the config checks its values before anything is read or written
        config = exp.DemoRunConfig.quick(**kwargs) if quick else exp.DemoRunConfig(**kwargs)
    except (TypeError, ValueError) as err:
        text = str(err)
        for name, flag in MLIRL_FLAGS.items():  # its message names the field: name the flag
            if text.startswith(name):
                raise ValueError(flag + text[len(name) :]) from None
        raise typer.BadParameter(text) from None
    target = out or default_run_dir(f"{env}-demos")
    check_replaceable(target, overwrite=overwrite)  # before the demonstrations are read
    try:
        loaded = load_demonstrations(demos)
    except (OSError, ValueError) as err:
        text = str(err) if str(demos) in str(err) else f"{demos}: {err}"
        raise typer.BadParameter(text, param_hint="--demos") from None
    expected = DEMO_ENV_IDS[env]
    if loaded.env_id is not None and loaded.env_id != expected:  # before what follows from it
        raise typer.BadParameter(
            f"{demos}: these are {loaded.env_id} demonstrations, not {expected}; irlkit run "
            f"{env} needs {expected} demonstrations (irlkit record {env}, or irlkit demos "
            f"generate {env})",
            param_hint="--demos",
        )
    problems = exp.demonstration_warnings(loaded, 3)
    console = Console(stderr=True)
    for text in problems:
        console.print(f"[bold yellow]warning:[/] {text}")
    if problems and not force:
        raise typer.BadParameter(
            f"{demos}: {'; '.join(problems)}; no reward can be read from such play (pass "
            "--force to run anyway)",
            param_hint="--demos",
        )
    if task is not None:
        methods = config.resolved().methods
        _judge_on_task(env, demos, len(loaded), task, methods, seed, target, overwrite, quick)
        return
    with replacing_run(target, overwrite=overwrite) as stage:
        res = exp.run_demos(config, stage, progress=True)
    print_demos_summary(env, res.metrics, target)


def _judge_on_task(
    env: str,
    demos: str,
    n_episodes: int,
    task: str,
    methods: tuple[str, ...],
    seed: int | None,
    target: Path,
    overwrite: bool = False,
    quick: bool = False,
) -> None:
    """``--demos D --task NAME``: an ``irlkit bench`` of one task and one demonstrator, the file
    ``D`` (all its episodes), one cell per method, judged by the task's true reward (``quick``:
    with ``irlkit bench --quick``'s judging settings)."""
    from irlkit.bench.cells import load_task
    from irlkit.bench.config import BenchConfig
    from irlkit.tasks import ContinuousTask

    try:
        named = load_task(task)
    except ValueError as err:
        raise typer.BadParameter(str(err), param_hint="--task") from None
    if not isinstance(named, ContinuousTask) or named.env.name != env:
        on = named.env.name if isinstance(named, ContinuousTask) else "a finite MDP"
        raise typer.BadParameter(f"task {task!r} is on {on}, not {env}", param_hint="--task")
    given: dict[str, Any] = {
        "tasks": (task,),
        "demonstrators": (f"file:{Path(demos).resolve()}",),
        "methods": methods,
        "sizes": (n_episodes,),
        "seeds": (0,),
        "seed": 0 if seed is None else seed,
    }
    config = BenchConfig.quick(**given) if quick else BenchConfig(**given)
    _execute_task(config, target, overwrite)


def _execute_task(config: Any, target: Path, overwrite: bool) -> None:
    """The bench of ``--task`` run into ``target``, its table, and one verdict per method."""
    from irlkit.bench import runner
    from irlkit.cli._verdict import task_verdicts
    from irlkit.cli.bench import print_summary as print_bench

    with replacing_run(target, overwrite=overwrite) as stage:  # checked before the work
        result = runner.run(config, stage, progress=True)
    print_bench(result, target)
    console = Console()
    for text in task_verdicts(result.summary["rows"]):
        console.print(f"verdict, {text}", soft_wrap=True, highlight=False)


def print_demos_summary(env: str, metrics: dict[str, dict[str, Any]], out: Path) -> None:
    """A ``--demos`` run's table as a terminal table, its warnings, its folder and one verdict
    per method."""
    from irlkit.cli._verdict import demos_verdicts
    from irlkit.experiments import demos as exp

    lines = exp.report_table(metrics).splitlines()
    cells = [[c.strip() for c in line.strip().strip("|").split("|")] for line in lines]
    table = Table(title=f"{env}: IRL from demonstrations")
    for name in cells[0]:
        if name == "method":  # the method's name whole: the other cells wrap inside their row
            table.add_column(name, no_wrap=True, min_width=max(len(r[0]) for r in cells))
        else:
            table.add_column(name, justify="right", overflow="fold")
    for row in cells[2:]:
        table.add_row(*row)
    console = Console()
    if not console.is_terminal:  # a file or a pipe: no screen to fit, one line per row
        console = Console(width=max(console.width, 220))
    console.print(table)
    for text in exp.consistency_warnings(metrics):
        console.print(f"[bold yellow]warning:[/] {text}")
    console.print(f"run folder: {out}")
    for text in demos_verdicts({m: {"experiment": env, **v} for m, v in metrics.items()}):
        console.print(f"verdict, {text}", soft_wrap=True, highlight=False)


def _demos_intercept(
    env: str,
) -> Callable[[dict[str, Any], dict[str, Any], bool, Path | None, bool], bool]:
    """With --demos or --method the run is IRL from the demonstrations as they are."""

    def intercept(
        extra: dict[str, Any], given: dict[str, Any], quick: bool, out: Path | None, overwrite: bool
    ) -> bool:
        mlirl = {k: extra[k] for k in MLIRL_FLAGS if extra.get(k) is not None}
        if given.get("demos") is None and extra["method"] is None:
            if mlirl:
                raise ValueError(f"{MLIRL_FLAGS[next(iter(mlirl))]} needs --demos")
            if extra.get("task") is not None:
                raise ValueError("--task needs --demos")
            return False
        _run_demos(
            env,
            given.get("demos"),
            extra["method"],
            extra["force"],
            quick,
            given.get("seed"),
            out,
            overwrite,
            mlirl,
            extra.get("task"),
        )
        return True

    return intercept


def _register() -> None:
    from irlkit.experiments import acrobot, gym, mountaincar

    config_command(
        app,
        "mountaincar",
        mountaincar.MountainCarConfig,
        _execute("mountaincar", "irlkit.experiments.mountaincar"),
        doc="MountainCar: step bases over position, a cloned expert, the sampled-state LP. "
        "With --demos: IRL from the demonstrations as they are (--method), judged against the "
        "negated and centred random rewards.",
        precheck=_check,
        extras=DEMO_OPTIONS,
        intercept=_demos_intercept("mountaincar"),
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
        precheck=_check,
    )

    config_command(
        app,
        "acrobot",
        acrobot.AcrobotConfig,
        _execute("acrobot", "irlkit.experiments.acrobot"),
        doc="Acrobot: step bases over theta1 x theta2, the rollout expert, the sampled-state LP. "
        "With --demos: IRL from the demonstrations as they are (--method), judged against the "
        "negated and centred random rewards.",
        precheck=_check,
        extras=DEMO_OPTIONS,
        intercept=_demos_intercept("acrobot"),
    )
    config_command(
        app,
        "gym",
        gym.GymConfig,
        _execute("gym", "irlkit.experiments.gym", lambda c: f"gym {c.env_id}"),
        doc="Any state-settable Gymnasium env: step bases, the planner, eq. 13, re-optimised "
        "controls.",
        precheck=_check,
        argument="env_id",
    )


_register()
