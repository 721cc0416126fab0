"""The results page's specs of the reward-recovery records, the peers and the default's fit
(merged into ``scripts/results_specs.py``'s ``SPECS``, in this order, after its own)."""

from __future__ import annotations

from spec_types import BENCH_ROWS, JUDGED_COLUMNS, Spec, Table

__all__ = ["RECOVER_SPECS"]

RECOVER_SPECS: dict[str, Spec] = {}

# Reward recovery by mce, the candidate --demos default, on the continuous tasks whose truth is
# in the basis (issue 29): MountainCar's pothole and seals' fixed-horizon MountainCar, 20
# episodes; the pothole from 100 human-like episodes.
_RECOVER_WHAT = (
    "The reward-recovery benchmark (`docs/bench.md`) on {tasks}, from {who}, {n} episodes per "
    "demonstration seed (0-4), judged on a {grid} planner grid: each recovered reward is "
    "re-optimised by the planner and scored by the task's true reward from 1,000 starts as the "
    "share of the gap closed between the constant reward and the truth, with a paired bootstrap "
    "95% interval over the starts."
)
_RECOVER_KEYS = (
    ("cells, of which failed", "{n_cells}, {n_failed}"),
    ("cells whose interval lies above the constant null", "{sum(rows[*].seeds_above_null)}"),
    ("cells whose interval lies below it", "{sum(rows[*].seeds_below_null)}"),
)
RECOVER_SPECS["bench-recover"] = Spec(
    "Reward recovery by mce on MountainCar, 20 episodes",
    _RECOVER_WHAT.format(
        tasks="mountaincar-pothole and seals-mountaincar",
        who="the planner's and the human-like player's demonstrations",
        n=20,
        grid="60x60",
    ),
    "{sum(rows[*].seeds_above_null)} of {n_cells} cells beat the constant null; mean gap "
    "closed per task and demonstrator {min(rows[*].gap_mean):.2f} to {max(rows[*].gap_mean):.2f}",
    _RECOVER_KEYS,
    BENCH_ROWS,
)
RECOVER_SPECS["bench-recover-100"] = Spec(
    "Reward recovery by mce on MountainCar, 100 human-like episodes",
    _RECOVER_WHAT.format(
        tasks="mountaincar-pothole",
        who="the human-like player's demonstrations",
        n=100,
        grid="60x60",
    ),
    "{rows[0].gap_mean:.2f} of the gap closed; {rows[0].seeds_above_null} of 5 seeds beat "
    "the constant null",
    _RECOVER_KEYS,
    BENCH_ROWS,
)
RECOVER_SPECS["bench-recover-seals"] = Spec(
    "Reward recovery by mce on seals' fixed-horizon MountainCar, human-like player",
    _RECOVER_WHAT.format(
        tasks="seals-mountaincar (no termination to lean on: the goal absorbs, worth 0)",
        who="the human-like player's demonstrations",
        n=20,
        grid="60x60",
    )
    + " Success: the share of the starts from which the re-optimised policy reaches the goal.",
    "re-optimised success, seeds 0-4: "
    + ", ".join(
        f"{{cells.seals-mountaincar--human--n20--seed{s}--mce.success_rate:.3f}}" for s in range(5)
    ),
    (
        *_RECOVER_KEYS,
        *(
            (
                f"seed {s}: re-optimised success; gap closed",
                f"{{cells.seals-mountaincar--human--n20--seed{s}--mce.success_rate:.3f}}; "
                f"{{cells.seals-mountaincar--human--n20--seed{s}--mce.gap[0]:.2f}}",
            )
            for s in range(5)
        ),
    ),
    BENCH_ROWS,
)

# The peers side by side (benchmarks/peers/side_by_side.py, docs/peers.md).
_PEER = "comparison[task={task}]"
RECOVER_SPECS["peers"] = Spec(
    "Side by side with imitation 1.0.1",
    "irlkit's default method (`irlkit.bench.methods.default_method`) beside imitation 1.0.1's "
    "MCE IRL (the finite tasks) and AIRL, with a state-only reward, and GAIL, both with PPO "
    "for the stated budget of environment steps (seals' MountainCar and CartPole, in seals' "
    "own env), all fitted on the bench's own demonstrations (the planner's 20 episodes, seeds "
    "0-2) and judged by the bench's judge from the same 1,000 starts: the share of the gap "
    "closed between the constant reward and the truth, and under the changed dynamics; GAIL "
    "yields no reward, so its policy is run (`docs/peers.md`). Fit and judging times are wall "
    "times of the same run, torch and BLAS on one thread.",
    "gap closed, irlkit / AIRL / GAIL: MountainCar "
    + "{comparison[task=seals-mountaincar].irlkit.gap:.2f} / "
    + "{comparison[task=seals-mountaincar].peer-imitation-airl.gap:.2f} / "
    + "{comparison[task=seals-mountaincar].peer-imitation-gail.gap:.2f}, CartPole "
    + "{comparison[task=seals-cartpole].irlkit.gap:.2f} / "
    + "{comparison[task=seals-cartpole].peer-imitation-airl.gap:.2f} / "
    + "{comparison[task=seals-cartpole].peer-imitation-gail.gap:.2f}; AIRL's fit "
    + "{comparison[task=seals-mountaincar].peer-imitation-airl.fit_ratio:.0f}x irlkit's; "
    + "objectworld, irlkit / imitation's MCE: {comparison[task=objectworld].irlkit.gap:.2f} / "
    + "{comparison[task=objectworld].peer-imitation-mce.gap:.2f}",
    (
        ("AIRL's and GAIL's budget (env steps, each fit)", "{steps:,}"),
        (
            "versions",
            "imitation {versions.imitation}, stable-baselines3 "
            "{versions.stable_baselines3}, torch {versions.torch}, gymnasium {versions.gymnasium}",
        ),
        *(
            (
                f"{label}: irlkit's default, gap closed (transfer), fit / judging seconds",
                f"{{{_PEER.format(task=task)}.irlkit_method}}: "
                f"{{{_PEER.format(task=task)}.irlkit.gap:.2f}} "
                f"({{{_PEER.format(task=task)}.irlkit.transfer:.2f}}), "
                f"{{{_PEER.format(task=task)}.irlkit.fit_seconds:.2f}} / "
                f"{{{_PEER.format(task=task)}.irlkit.judge_seconds:.1f}}",
            )
            for task, label in (
                ("gridworld", "NR00 grid world"),
                ("objectworld", "objectworld"),
                ("seals-mountaincar", "seals MountainCar"),
                ("seals-cartpole", "seals CartPole"),
            )
        ),
        *(
            (
                f"{label}: imitation's MCE IRL, gap closed (transfer), fit seconds (x irlkit's)",
                f"{{{_PEER.format(task=task)}.peer-imitation-mce.gap:.2f}} "
                f"({{{_PEER.format(task=task)}.peer-imitation-mce.transfer:.2f}}), "
                f"{{{_PEER.format(task=task)}.peer-imitation-mce.fit_seconds:.1f}} "
                f"({{{_PEER.format(task=task)}.peer-imitation-mce.fit_ratio:.0f}}x)",
            )
            for task, label in (("gridworld", "NR00 grid world"), ("objectworld", "objectworld"))
        ),
        *(
            (
                f"{label}: {name}, gap closed (transfer), fit seconds (x irlkit's)",
                f"{{{_PEER.format(task=task)}.peer-imitation-{peer}.gap:.2f}} "
                f"({{{_PEER.format(task=task)}.peer-imitation-{peer}.transfer:.2f}}), "
                f"{{{_PEER.format(task=task)}.peer-imitation-{peer}.fit_seconds:.0f}} "
                f"({{{_PEER.format(task=task)}.peer-imitation-{peer}.fit_ratio:.0f}}x)",
            )
            for task, label in (
                ("seals-mountaincar", "seals MountainCar"),
                ("seals-cartpole", "seals CartPole"),
            )
            for peer, name in (("airl", "AIRL (its reward)"), ("gail", "GAIL (its policy)"))
        ),
        (
            "targets: irlkit at or above AIRL's gap closed; its fit 10x faster",
            "{targets.at_or_above_airl}; {targets.faster_10x}",
        ),
    ),
    Table(
        "rows",
        (
            ("task", "{task}"),
            ("method (peer-: imitation's)", "{method}"),
            *JUDGED_COLUMNS,
            ("verdict", "{verdict}"),
        ),
        "One row per task and method over the three seeds: irlkit's default, then imitation's "
        "(peer-imitation-mce, -airl: the reward re-planned; -gail: its policy run). EPIC n/a: "
        "a finite task, or GAIL's policy (no reward).",
    ),
)

RECOVER_SPECS["bench-default-fit"] = Spec(
    "The --demos default's fit on Acrobot",
    "`benchmarks/bench_default_fit.py --method mlirl`: mlirl (`GridLikelihoodIRL`, the "
    "`--demos` default) fitted on 20 episodes of `irlkit demos generate acrobot --expert human "
    "--seed 0` on its 15^4 grid model, as `irlkit run acrobot --demos` fits it; only the fit is "
    "timed (wall clock, the demonstrations and the grid model built before). The issue's target "
    "is under 30 s on two cores.",
    "fit {fit_seconds:.1f} s on {grid[0]}^4 nodes (target under 30 s)",
    (
        ("fit seconds (wall)", "{fit_seconds:.2f}"),
        ("grid", "{grid}"),
        ("episodes, seed", "{episodes}, {seed}"),
        ("converged", "{converged}"),
        ("iterates fitted (every run), the kept one's l2 and lag", "{iterations}, {l2:g}, {lag}"),
        ("load average at the end, CPUs", "{load_average}, {cpus}"),
    ),
)

# The --demos default (mlirl) on the bench's MountainCar and Acrobot tasks, judged on each
# task's own planner.
_DEFAULT_CELL = "cells.{task}--{dem}--n{n}--seed{seed}--mlirl"
_DEFAULT_TASKS = (
    "mountaincar-pothole",
    "mountaincar-lefthill",
    "seals-mountaincar",
    "acrobot-swingup",
)


def _per_seed(task: str, dem: str, n: int, field: str, fmt: str = ".2f") -> str:
    """A row's value: ``field`` of the default's cell at every seed 0-4, comma-separated."""
    return ", ".join(
        "{" + _DEFAULT_CELL.format(task=task, dem=dem, n=n, seed=s) + f".{field}:{fmt}}}"
        for s in range(5)
    )


RECOVER_SPECS["bench-recover-default"] = Spec(
    "Reward recovery by the default (mlirl) on MountainCar and Acrobot, 20 episodes",
    _RECOVER_WHAT.format(
        tasks="mountaincar-pothole, mountaincar-lefthill (its truth is not in the basis: the "
        "best reward in it closes about half of the gap), seals-mountaincar (fixed horizon: the "
        "goal absorbs) and acrobot-swingup",
        who="the planner's and the human-like player's demonstrations",
        n=20,
        grid="150x150 (Acrobot: 21^4; each task's own)",
    )
    + " mlirl is fitted as `irlkit run --demos` fits it: on the planner's grid (Acrobot: on a "
    "15^4 grid model), the reward in units of its level (a cost per step, as the "
    "demonstrations' ends require), the prior by Akaike's criterion under each precision's own "
    "planned policy, the precisions run from the strongest to the weakest, each with the "
    "reaction delay cross-validated and once more with none. Targets "
    "(issue 29), on the tasks whose truth is in the basis: from the planner, at least 0.90 of "
    "the gap with the lower end above the null on 5 of 5 seeds; from the human-like player, at "
    "least 0.50 on 4 of 5 seeds, never significantly below the null; on seals' MountainCar "
    "from the human-like player, re-optimised success at least 0.95; under the changed "
    "dynamics, the recovered reward re-planned above the clone wherever the clone loses at "
    "least 10% of its return (the table's transfer column).",
    "{sum(rows[*].seeds_above_null)} of {n_cells} cells beat the constant null, "
    "{sum(rows[*].seeds_below_null)} fall below it; mean gap closed per task and demonstrator "
    "{min(rows[*].gap_mean):.2f} to {max(rows[*].gap_mean):.2f}",
    (
        *_RECOVER_KEYS,
        *(
            (
                f"{task} from the {who}: gap closed, seeds 0-4 (lower ends)",
                f"{_per_seed(task, dem, 20, 'gap[0]')} ({_per_seed(task, dem, 20, 'gap[1]')})",
            )
            for task in _DEFAULT_TASKS
            for dem, who in (("planner", "planner"), ("human", "human-like player"))
        ),
        (
            "seals-mountaincar from the human-like player: re-optimised success, seeds 0-4",
            _per_seed("seals-mountaincar", "human", 20, "success_rate", ".3f"),
        ),
    ),
    BENCH_ROWS,
)
RECOVER_SPECS["bench-recover-default-100"] = Spec(
    "Reward recovery by the default (mlirl) on MountainCar, 100 human-like episodes",
    _RECOVER_WHAT.format(
        tasks="mountaincar-pothole",
        who="the human-like player's demonstrations",
        n=100,
        grid="150x150 (the task's own)",
    )
    + " mlirl is fitted as in the 20-episode record of the default. Target (issue 29): at "
    "least 0.80 of the gap from 100 episodes.",
    "gap closed per seed 0-4: "
    + _per_seed("mountaincar-pothole", "human", 100, "gap[0]")
    + "; {sum(rows[*].seeds_above_null)} of 5 seeds beat the constant null",
    (
        *_RECOVER_KEYS,
        (
            "gap closed, seeds 0-4 (lower ends)",
            f"{_per_seed('mountaincar-pothole', 'human', 100, 'gap[0]')} "
            f"({_per_seed('mountaincar-pothole', 'human', 100, 'gap[1]')})",
        ),
    ),
    BENCH_ROWS,
)

# What was tried for the Acrobot fit's time (issue 29): the fit on a coarser grid model, its time
# and what it recovers; and the planner's seed 3, the one the default misses, on the planner's
# own grid.
RECOVER_SPECS["bench-default-fit-9"] = Spec(
    "The --demos default's fit on Acrobot on a 9^4 grid",
    "`benchmarks/bench_default_fit.py --method mlirl --grid 9`: the fit of the record above on "
    "a 9^4 grid model instead of the default's 15^4 (the value basis solved by BiCGSTAB, as on "
    "every grid of more than two dimensions); only the fit is timed. What it recovers on that "
    "grid is the next record's.",
    "fit {fit_seconds:.1f} s on {grid[0]}^4 nodes (target under 30 s)",
    RECOVER_SPECS["bench-default-fit"].keys,
)
_ACROBOT = "acrobot-swingup"
RECOVER_SPECS["bench-fit-grid-9"] = Spec(
    "Reward recovery by the default on Acrobot, fitted on a 9^4 grid",
    _RECOVER_WHAT.format(
        tasks=_ACROBOT,
        who="the planner's and the human-like player's demonstrations",
        n=20,
        grid="21^4 (the task's own)",
    )
    + " mlirl is fitted as in the record of the default, but on a 9^4 grid model "
    "(`--fit-grid 9`) instead of 15^4: the grid of the previous record's fit time.",
    "gap closed from the planner, seeds 0-4: "
    + _per_seed(_ACROBOT, "planner", 20, "gap[0]")
    + "; from the human-like player: "
    + _per_seed(_ACROBOT, "human", 20, "gap[0]"),
    (
        *_RECOVER_KEYS,
        *(
            (
                f"from the {who}: gap closed, seeds 0-4 (lower ends)",
                f"{_per_seed(_ACROBOT, dem, 20, 'gap[0]')} "
                f"({_per_seed(_ACROBOT, dem, 20, 'gap[1]')})",
            )
            for dem, who in (("planner", "planner"), ("human", "human-like player"))
        ),
    ),
    BENCH_ROWS,
)
_SEED3 = f"cells.{_ACROBOT}--planner--n20--seed3--mlirl"
RECOVER_SPECS["bench-fit-grid-21"] = Spec(
    "Reward recovery by the default on Acrobot, planner seed 3, fitted on the planner's grid",
    _RECOVER_WHAT.format(
        tasks=_ACROBOT,
        who="the planner's demonstrations",
        n=20,
        grid="21^4 (the task's own)",
    ).replace("demonstration seed (0-4)", "demonstration seed (3 only)")
    + " mlirl is fitted as in the record of the default, but on the planner's own 21^4 grid "
    "(`--fit-grid 21`) instead of 15^4, on the one seed where the default misses the 0.90 "
    "target.",
    "gap closed " + "{" + _SEED3 + ".gap[0]:.2f} (" + "{" + _SEED3 + ".gap[1]:.2f} to "
    "{" + _SEED3 + ".gap[2]:.2f})",
    _RECOVER_KEYS,
    BENCH_ROWS,
)
