"""`irlkit clone`, `irlkit evaluate` and `irlkit demos generate`: experts and behaviour cloning."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from irlkit._run_folder import check_replaceable
from irlkit.envs.base import BatchedEnv, BatchedPolicy
from irlkit.experts import EXPERTS, builtin_expert

__all__ = [
    "UNLIMITED_GAMMA",
    "UNLIMITED_STEPS",
    "app",
    "clone",
    "demos_app",
    "evaluate",
    "generate",
]

app = typer.Typer()
demos_app = typer.Typer(help="Synthetic demonstrations.", no_args_is_help=True)

#: Episode limit and discount for tasks without a time limit (NR00's continuous grid: 30, 0.9).
UNLIMITED_STEPS = 30
UNLIMITED_GAMMA = 0.9


def _make_env(name: str) -> BatchedEnv:
    from irlkit.envs import make

    try:
        return make(name)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="ENV") from exc


def _policy_from(spec: str, env: BatchedEnv) -> tuple[BatchedPolicy, str]:
    if spec in EXPERTS:
        try:
            return builtin_expert(spec, env), spec
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="POLICY") from None
    from irlkit.cloning import ClonedPolicy

    path = Path(spec)
    if not path.exists():
        raise typer.BadParameter(
            f"{spec}: neither a cloned-policy folder nor a built-in expert {EXPERTS}",
            param_hint="POLICY",
        )
    cloned = ClonedPolicy.load(path)
    trained_on = cloned.metadata_.get("env_id")
    if trained_on is not None and env.gym_id is not None and trained_on != env.gym_id:
        raise typer.BadParameter(
            f"{spec} was cloned on {trained_on}, not {env.gym_id}", param_hint="--env"
        )
    return cloned.as_policy(env), str(path)


def _hidden(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError as exc:
        raise typer.BadParameter(
            f"{text!r} is not a comma-separated list of widths", param_hint="--hidden"
        ) from exc
    if not sizes or any(s < 1 for s in sizes):
        raise typer.BadParameter(
            f"{text!r}: widths must be positive integers", param_hint="--hidden"
        )
    return sizes


@app.command()
def clone(
    demos: Annotated[str, typer.Argument(help="Demonstrations: FILE.npz or a Minari dataset.")],
    out: Annotated[Path, typer.Option(help="Folder to write the cloned policy to.")],
    hidden: Annotated[str, typer.Option(help="Hidden layer widths, comma-separated.")] = "64,64",
    seed: Annotated[int, typer.Option(help="Seed of the split and the initialisation.")] = 0,
    max_iter: Annotated[int, typer.Option(min=1, help="MLPClassifier epochs.")] = 500,
    overwrite: Annotated[
        bool, typer.Option(help="Replace an existing --out folder holding a cloned policy.")
    ] = False,
    force: Annotated[bool, typer.Option("--force", hidden=True)] = False,
) -> None:
    """Train a behaviour-cloned policy (MLP on Gymnasium observations) and save it."""
    from irlkit.cloning import ClonedPolicy, trajectory_arrays
    from irlkit.data import load_demonstrations

    overwrite = overwrite or force  # --force: the old name, kept hidden
    sizes = _hidden(hidden)
    check_replaceable(out, overwrite=overwrite)  # before the training; never the demos file
    data = load_demonstrations(demos)
    X, y = trajectory_arrays(data.trajectories)
    policy = ClonedPolicy(sizes, seed=seed, max_iter=max_iter).fit(X, y)
    policy.save(
        out,
        overwrite=overwrite,
        env_id=data.env_id,
        demonstrations=str(demos),
        n_episodes=len(data),
    )
    typer.echo(
        f"cloned {len(data)} episodes ({X.shape[0]} steps, env {data.env_id}): "
        f"held-out accuracy {policy.test_accuracy_:.3f}, training accuracy "
        f"{policy.train_accuracy_:.3f}; saved to {out}"
    )


@app.command()
def evaluate(
    policy: Annotated[
        str,
        typer.Argument(
            help="A cloned-policy folder, or a built-in expert: " + ", ".join(EXPERTS) + "."
        ),
    ],
    env: Annotated[str, typer.Option(help="mountaincar, acrobot or continuous-grid.")],
    episodes: Annotated[int, typer.Option(min=1, help="Episodes from sampled starts.")] = 1000,
    seed: Annotated[int, typer.Option(help="Seed of the start states (and env noise).")] = 0,
    max_steps: Annotated[
        int | None,
        typer.Option(
            min=1, help=f"Episode limit (default: Gymnasium's; {UNLIMITED_STEPS} if none)."
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Run a policy from sampled start states: success rate, mean return, mean length.

    Returns are undiscounted, except on tasks without a time limit (the continuous grid), where
    they are discounted by 0.9 over 30 steps, as in NR00.
    """
    from irlkit.envs import run_episodes

    task = _make_env(env)
    pol, label = _policy_from(policy, task)
    limit = max_steps if max_steps is not None else task.max_episode_steps or UNLIMITED_STEPS
    gamma = 1.0 if task.max_episode_steps is not None else UNLIMITED_GAMMA
    rng = np.random.default_rng(seed)
    starts = task.reset(rng, episodes)
    stats = run_episodes(task, pol, starts, max_steps=limit, rng=rng, gamma=gamma)
    result = {
        "env": task.name,
        "policy": label,
        "episodes": episodes,
        "seed": seed,
        "max_steps": limit,
        "gamma": gamma,
        "success_rate": stats.success_rate,
        "mean_return": stats.mean_return,
        "mean_length": stats.mean_length,
    }
    if as_json:
        typer.echo(json.dumps(result, sort_keys=True))
        return
    from rich.console import Console
    from rich.table import Table

    from irlkit.cli._verdict import goal_less_env

    table = Table(title=f"{label} on {task.name} ({episodes} episodes, seed {seed})")
    cells = {
        "success rate": f"{stats.success_rate:.3f}",
        "mean return": f"{stats.mean_return:.2f}",
        "mean length": f"{stats.mean_length:.1f}",
    }
    if goal_less_env(task.gym_id):  # its terminations are failures (or never come)
        del cells["success rate"]
    for col in cells:
        table.add_column(col, justify="right")
    table.add_row(*cells.values())
    Console().print(table)


def _task_trajectories(
    name: str,
    env: BatchedEnv,
    expert: str,
    episodes: int,
    seed: int,
    epsilon: float,
    meta: dict[str, object],
    max_steps: int | None = None,
) -> tuple[list[Any], int]:
    """``--task``'s episodes (:func:`irlkit.tasks.demonstrate`) and its horizon; ``meta`` gets
    their metadata."""
    from irlkit.tasks import ContinuousTask, demonstrate, get_task

    try:
        task = get_task(name)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--task") from exc
    if not isinstance(task, ContinuousTask) or task.env.name != env.name:
        on = task.env.name if isinstance(task, ContinuousTask) else "a finite MDP"
        raise typer.BadParameter(f"task {name!r} is on {on}, not {env.name}", param_hint="--task")
    if expert not in ("planner", "human") or epsilon:
        raise typer.BadParameter(
            "with --task, --expert is planner or human, without --epsilon", param_hint="--expert"
        )
    if max_steps is not None and max_steps != task.horizon:
        raise typer.BadParameter(
            f"task {name!r} runs {task.horizon} steps an episode", param_hint="--max-steps"
        )
    try:
        demos = demonstrate(task, expert, episodes, seed)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--task") from exc
    meta.update(demos.metadata)
    meta["start_seed"] = seed
    return list(demos.trajectories), task.horizon


#: Steps (episodes x limit) from which ``demos generate`` shows its progress.
PROGRESS_STEPS = 200_000


def _with_progress(
    run: Callable[[BatchedPolicy], Any], policy: BatchedPolicy, what: str, total: int, show: bool
) -> Any:
    """``run(policy)`` with a progress bar of the batched rollout's time steps: the policy is
    called once per step of the whole batch."""
    from irlkit._progress import ProgressBar

    bar = ProgressBar(show, what, total=total)

    def stepped(states: Any) -> Any:
        bar.step()
        return policy(states)

    try:
        return run(stepped)
    finally:
        bar.close()


def _expert_episodes(
    task: BatchedEnv, expert: str, episodes: int, *, epsilon: float, seed: int, limit: int
) -> list[Any]:
    """``episodes`` of the built-in ``expert`` on ``task``, with a progress bar on large runs;
    a discretised continuous action saved as the env's own value (Pendulum's torque)."""
    from irlkit.cloning import expert_trajectories
    from irlkit.envs.gymnasium_adapter import with_env_actions

    try:
        pol = builtin_expert(expert, task)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--expert") from exc
    trajs = _with_progress(
        lambda policy: expert_trajectories(
            task, policy, episodes, rng=seed, epsilon=epsilon, max_steps=limit
        ),
        pol,
        f"{expert} expert, {episodes} episodes: time steps",
        limit,
        show=episodes * limit >= PROGRESS_STEPS,
    )
    return list(with_env_actions(task, trajs))


def _check_target(out: str, *, overwrite: bool, replace: bool) -> None:
    """Before the episodes: the --out a demonstrations file may be written to."""
    from irlkit.data.io import check_target

    _check_not_recording(out, overwrite=overwrite, replace=replace)
    try:
        check_target(out, overwrite=overwrite, flag="--out")
    except ValueError as exc:
        raise ValueError(f"--out {out!r}: {exc}") from None


def _check_not_recording(out: str, *, overwrite: bool, replace: bool) -> None:
    """Refuse to replace a person's ``irlkit record`` recording unless --replace-recording."""
    if replace and not overwrite:
        raise typer.BadParameter("--replace-recording needs --overwrite")
    if not overwrite or replace:
        return
    from irlkit.data.npz import is_recording

    if out.endswith(".npz"):
        recorded = is_recording(out)
    else:  # a Minari dataset: its metadata says so too
        from irlkit.data import load_demonstrations

        try:
            meta = load_demonstrations(out).metadata
        except Exception:  # nothing readable there: check_target has judged it
            meta = {}
        recorded = meta.get("source") == "keyboard" and meta.get("synthetic") is False
    if recorded:
        raise FileExistsError(
            f"--out {out} is a recording made with irlkit record (a person's play, which cannot "
            "be generated again); --overwrite never replaces one: choose another --out, or pass "
            "--replace-recording as well"
        )


@demos_app.command("generate")
def generate(
    env: Annotated[str, typer.Argument(help="mountaincar, acrobot or continuous-grid.")],
    out: Annotated[str, typer.Option(help="FILE.npz, a Minari dataset id, or a folder.")],
    expert: Annotated[
        str,
        typer.Option(
            help="planner, rollout, heuristic, or human (the human-like keyboard player of "
            "irlkit.experts: held keys, a reaction delay, slips; MountainCar and Acrobot)."
        ),
    ] = "planner",
    episodes: Annotated[int, typer.Option(min=1, help="Episodes to record.")] = 20,
    epsilon: Annotated[
        float, typer.Option(min=0.0, max=1.0, help="Probability of a random action per step.")
    ] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of starts, random actions and noise.")] = 0,
    max_steps: Annotated[
        int | None,
        typer.Option(
            min=1, help=f"Episode limit (default: Gymnasium's; {UNLIMITED_STEPS} if none)."
        ),
    ] = None,
    overwrite: Annotated[
        bool,
        typer.Option(
            help="Replace an existing --out written by irlkit (npz or Minari), but never a "
            "person's irlkit record recording."
        ),
    ] = False,
    replace_recording: Annotated[
        bool,
        typer.Option(
            help="With --overwrite: also replace an irlkit record recording (a person's play, "
            "which cannot be generated again)."
        ),
    ] = False,
    task_name: Annotated[
        str | None,
        typer.Option(
            "--task",
            help="A task of irlkit.tasks on ENV (e.g. mountaincar-pothole): --expert planner or "
            "human plays under its true reward (its planner, its horizon rule), which the "
            "demonstrations record as their rewards.",
        ),
    ] = None,
) -> None:
    """Synthetic demonstrations from a built-in expert, marked synthetic in the metadata.

    --expert human plays like a person at a keyboard (irlkit.experts.HumanLikePolicy: keys held
    for a few frames, a reaction delay, occasional slips to no key); its parameters and seed are
    written to the metadata. It takes no --epsilon: its mistakes are its own.
    """
    from irlkit.data import save_demonstrations

    _check_target(out, overwrite=overwrite, replace=replace_recording)  # before the episodes
    if expert not in (*EXPERTS, "human"):
        raise typer.BadParameter(f"choose one of {(*EXPERTS, 'human')}", param_hint="--expert")
    task = _make_env(env)
    limit = max_steps if max_steps is not None else task.max_episode_steps or UNLIMITED_STEPS
    from irlkit.cli._sizes import check_demos

    check_demos(episodes, limit, task.state_dim)  # before the episodes are allocated
    meta: dict[str, object] = {"synthetic": True, "expert": expert, "env": task.name}
    if task_name is not None:
        trajs, limit = _task_trajectories(
            task_name, task, expert, episodes, seed, epsilon, meta, max_steps
        )
    elif expert == "human":
        from irlkit.experts import human_trajectories

        if epsilon:
            raise typer.BadParameter(
                "the human demonstrator makes its own mistakes; --epsilon is not used with it",
                param_hint="--epsilon",
            )
        try:
            trajs, played = human_trajectories(task, episodes, seed=seed, max_steps=limit)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="ENV") from exc
        meta.update(played)
        meta["start_seed"] = seed
    else:
        trajs = _expert_episodes(task, expert, episodes, epsilon=epsilon, seed=seed, limit=limit)
        meta.update(epsilon=epsilon, seed=seed)
    meta["max_steps"] = limit
    where = save_demonstrations(out, trajs, env_id=task.gym_id, metadata=meta, overwrite=overwrite)
    done = sum(t.terminated for t in trajs)
    steps = sum(len(t) for t in trajs)
    from irlkit.cli._verdict import goal_less_env

    if goal_less_env(task.gym_id):  # a termination there is no goal reached
        returns = [float(t.rewards.sum()) for t in trajs if t.rewards is not None]
        outcome = f"mean return {sum(returns) / max(len(returns), 1):.4g}"
    else:
        outcome = f"{done} reached the goal: success rate {done / episodes:.3f}"
    typer.echo(
        f"{episodes} episodes of the {expert} expert on {task.name} ({outcome}; {steps} steps, "
        f"mean length {steps / episodes:.1f}) saved to {where}"
    )
