"""What the results page shows of each record in ``benchmarks/results/``: a :class:`Spec` per name.

Only keys are named here, never values: each template's fields are paths into a record's
result, read by ``scripts/results_page.py``. A record whose name has no spec is shown with its
values alone.
"""

from __future__ import annotations

from results_specs_recover import RECOVER_SPECS
from spec_types import BENCH_ROWS as _BENCH_ROWS
from spec_types import Spec, Table

__all__ = ["SPECS", "Spec", "Table"]

_SAMPLED = (
    (
        "re-optimised policy: success (mean length)",
        "{reoptimized_success_rate:.3f} ({reoptimized_mean_length:.1f})",
    ),
    (
        "improved policy: success (mean length)",
        "{improved_success_rate:.3f} ({improved_mean_length:.1f})",
    ),
    ("expert: success (mean length)", "{expert_success_rate:.3f} ({expert_mean_length:.1f})"),
    ("negated reward, re-optimised", "{control_negated_reoptimized_success_rate:.3f}"),
    (
        "centred random rewards, re-optimised (mean)",
        "{control_random_reoptimized_success_rate:.3f}",
    ),
    ("negated reward, improved", "{control_negated_improved_success_rate:.3f}"),
    ("centred random rewards, improved (mean)", "{control_random_improved_success_rate:.3f}"),
    ("EPIC distance to the true reward", "{epic_true:.4f}"),
    ("held-out constraint satisfaction", "{heldout_constraint_satisfaction:.3f}"),
    ("the expert's, under the true reward", "{expert_true_reward_satisfaction:.3f}"),
    ("LP status", "{lp_status}"),
)


def _demos(at: str) -> tuple[tuple[str, str], ...]:
    """The key values of a demonstration run whose mlirl metrics are at the path ``at``."""
    return (
        (
            "mlirl, re-optimised: success (mean length)",
            f"{{{at}.reoptimized_success_rate:.3f}} ({{{at}.reoptimized_mean_length:.1f}})",
        ),
        ("negated reward, re-optimised", f"{{{at}.control_negated_reoptimized_success_rate:.3f}}"),
        (
            "centred random rewards, re-optimised (mean)",
            f"{{{at}.control_random_reoptimized_success_rate:.3f}}",
        ),
        ("EPIC distance to the true reward", f"{{{at}.epic_true:.4f}}"),
        ("held-out satisfaction", f"{{{at}.heldout_satisfaction:.3f}}"),
        (
            "planned success from the demonstrated starts",
            f"{{{at}.planned_success_rate_from_demonstrated_starts:.3f}}",
        ),
    )


def _demos_headline(at: str) -> str:
    return (
        f"mlirl re-optimised success {{{at}.reoptimized_success_rate:.3f}} (negated "
        f"{{{at}.control_negated_reoptimized_success_rate:.3f}}), EPIC {{{at}.epic_true:.3f}}"
    )


#: The named tasks of ``scripts/task_separation.py``'s table and their labels.
_TASKS = (
    ("mountaincar-pothole", "MountainCar with a pothole"),
    ("mountaincar-lefthill", "MountainCar with a left-hill cost"),
    ("seals-mountaincar", "seals MountainCar (200 steps)"),
    ("seals-cartpole", "seals CartPole (500 steps)"),
    ("acrobot-swingup", "Acrobot swing-up"),
    ("objectworld", "objectworld"),
    ("gridworld", "NR00 grid world"),
    ("continuous-grid", "NR00 continuous grid"),
)

SPECS: dict[str, Spec] = {
    "gridworld": Spec(
        "NR00 grid world",
        "NR00 section 3 on the 5x5 grid world: the finite-state LP at lambda = 0 and at the "
        "phase transition's lambda (auto), judged by policy agreement, EVD and the correlation "
        "with the true reward.",
        "Pearson with the true reward {results[label=auto].pearson_true:.3f} (lambda auto), "
        "policy agreement {results[label=auto].policy_agreement:.3f}",
        (
            ("lambda0 (phase transition)", "{lambda0:.4f}"),
            (
                "lambda = 0: agreement, EVD, Pearson",
                "{results[label=0].policy_agreement:.3f}, {results[label=0].evd:.3g}, "
                "{results[label=0].pearson_true:.3f}",
            ),
            (
                "lambda = 0: EVD under the least favourable tie-break",
                "{results[label=0].evd_worst_tie:.3f}",
            ),
            (
                "lambda auto: agreement, EVD, Pearson",
                "{results[label=auto].policy_agreement:.3f}, {results[label=auto].evd:.3g}, "
                "{results[label=auto].pearson_true:.3f}",
            ),
            (
                "lambda = 0: smallest margin (M_a R)_s of the reward returned",
                "{results[label=0].smallest_margin:.1e}",
            ),
            (
                "LP certificate (max violation), lambda auto",
                "{results[label=auto].max_violation:.1e}",
            ),
        ),
    ),
    "mountaincar": Spec(
        "MountainCar, step bases",
        "The default experiment (`make run`): 9 step bases over position, an expert cloned "
        "from 20 planner episodes, exact rollout values at 5,000 sampled states, the LP of "
        "eq. 13; the recovered reward re-optimised by the planner and run on the true task.",
        "re-optimised success {reoptimized_success_rate:.3f} (negated "
        "{control_negated_reoptimized_success_rate:.3f}, centred random "
        "{control_random_reoptimized_success_rate:.3f}), EPIC {epic_true:.3f}",
        _SAMPLED,
    ),
    "mountaincar-nr00": Spec(
        "MountainCar, NR00 task 1",
        "NR00 section 4 on MountainCar: 26 Gaussians over position, the 120x120 planner as the "
        "expert, 5,000 uniform states.",
        "re-optimised success {reoptimized_success_rate:.3f} (negated "
        "{control_negated_reoptimized_success_rate:.3f}, centred random "
        "{control_random_reoptimized_success_rate:.3f}), EPIC {epic_true:.2f}",
        _SAMPLED,
    ),
    "acrobot": Spec(
        "Acrobot, step bases",
        "12x12 step bases over the two angles, the rollout expert (the 21^4 planner improved "
        "by one step of exact lookahead), on-policy states, gamma 0.99.",
        "re-optimised success {reoptimized_success_rate:.3f} (negated "
        "{control_negated_reoptimized_success_rate:.3f}, centred random "
        "{control_random_reoptimized_success_rate:.3f}); improved {improved_success_rate:.3f} "
        "(centred random {control_random_improved_success_rate:.3f}), EPIC {epic_true:.3f}",
        _SAMPLED,
    ),
    "mountaincar-demos": Spec(
        "MountainCar from 20 human-like episodes",
        "IRL from demonstrations as they are: 20 episodes of the human-like keyboard "
        "demonstrator, the default method (mlirl), the reward re-optimised by the 150x150 "
        "planner and run from 1,000 starts.",
        _demos_headline("methods.mlirl"),
        _demos("methods.mlirl"),
    ),
    "acrobot-demos": Spec(
        "Acrobot from 20 human-like episodes",
        "IRL from demonstrations as they are on Acrobot: 20 episodes of the human-like keyboard "
        "demonstrator, the default method (mlirl), the reward re-optimised by the 21^4 planner "
        "and run from 1,000 starts. Recorded before a run folder held its methods under "
        "`methods` in one `metrics.json` (it then wrote one `METHOD/metrics.json` each).",
        _demos_headline("mlirl"),
        _demos("mlirl"),
    ),
    "continuous-grid": Spec(
        "Continuous grid, NR00 section 5",
        "The reward of NR00's continuous grid recovered from trajectories (225 Gaussians), "
        "judged by the disagreement of its optimal policy with the true one on held-out "
        "states, the mean over 5 runs (NR00 report 3-10%).",
        "disagreement {disagreement[0]:.3f} after 1 iteration, {disagreement[24]:.3f} after 25",
        (
            (
                "disagreement after 1, 15 and 25 iterations",
                "{disagreement[0]:.3f}, {disagreement[14]:.3f}, {disagreement[24]:.3f}",
            ),
            ("mean over the last 10 iterations", "{mean_disagreement_last_10:.3f}"),
            (
                "the basis's floor (the true reward projected on it)",
                "{projected_reward_disagreement:.4f}",
            ),
            ("LP certificate (max violation), last iteration", "{max_violation:.1e}"),
        ),
    ),
    "gym-cartpole": Spec(
        "CartPole-v1 through the Gymnasium adapter",
        "Any state-settable Gymnasium env: the expert cloned from 20 planner episodes, the "
        "sampled-state LP over 8x8 step bases on two state dimensions, every reward "
        "re-optimised by the planner and run on the env from 100 starts; the mean return is "
        "the env's own (500 at most). The random controls are the centred ones of the other "
        "runs (`control_random_kind`).",
        "recovered mean return {reoptimized_mean_return:.1f} (negated "
        "{control_negated_reoptimized_mean_return:.1f}, centred random "
        "{control_random_reoptimized_mean_return:.1f})",
        (
            ("recovered reward, re-optimised: mean return", "{reoptimized_mean_return:.1f}"),
            ("expert: mean return", "{expert_mean_return:.1f}"),
            ("negated reward: mean return", "{control_negated_reoptimized_mean_return:.1f}"),
            (
                "centred random rewards: mean return (each)",
                "{control_random_reoptimized_mean_return:.1f} "
                "({control_random_reoptimized_mean_return_each})",
            ),
            ("random controls", "{control_random_kind}"),
            ("Pearson with the env's reward as paid", "{pearson_true:.3f}"),
            ("EPIC distance to the env's reward", "{epic_true:.2f}"),
        ),
    ),
    "task-separation": Spec(
        "Tasks: does the constant reward lose?",
        "For every named task (`irlkit.tasks.TASK_NAMES`), the planner under the true reward "
        "(the optimum) against the constant null (the planner under -1 per step where an "
        "episode can end, else the lowest action everywhere), both scored by the true reward "
        "from the same 1,000 starts (finite tasks: the discounted value of the starts). The "
        "share lost is (optimum - constant) / |optimum|; a task is kept when it is at least "
        "the target. The script prints indented JSON, so the recorded command compacts it to "
        "the one line the recorder reads.",
        "share of the optimum the constant null loses: pothole "
        "{rows[task=mountaincar-pothole].share_lost:.0%}, left hill "
        "{rows[task=mountaincar-lefthill].share_lost:.0%}, seals MountainCar "
        "{rows[task=seals-mountaincar].share_lost:.0%}, seals CartPole "
        "{rows[task=seals-cartpole].share_lost:.0%}, Acrobot swing-up "
        "{rows[task=acrobot-swingup].share_lost:.0%}, objectworld "
        "{rows[task=objectworld].share_lost:.0%}, grid world "
        "{rows[task=gridworld].share_lost:.0%}, continuous grid "
        "{rows[task=continuous-grid].share_lost:.0%} (target {target_share_lost:.0%})",
        (
            ("target share lost", "{target_share_lost:.0%}"),
            *(
                (
                    f"{label}: optimum, constant, share lost",
                    f"{{rows[task={task}].optimum:.1f}}, {{rows[task={task}].constant:.1f}}, "
                    f"{{rows[task={task}].share_lost:.0%}}",
                )
                for task, label in _TASKS
            ),
        ),
    ),
    "fuzz-cli": Spec(
        "The command line fuzzed",
        "`scripts/fuzz_cli.py`: random values and types for one to four options of a random "
        "command of `irlkit --help`'s tree, each case in its own process with a timeout, "
        "`DISPLAY` set to a display with no X server, beside files of the user's that must not "
        "change. A small run (60 cases, at most 300 s); `--cases 200 --budget 900` is the "
        "script's default. The script prints indented JSON, so the recorded command compacts "
        "it to the one line the recorder reads.",
        "{cases} cases: {counts.internal} internal errors, {counts.hang} hangs, "
        "{counts.box} boxes, {counts.traceback} tracebacks, {counts.lost} files lost",
        (
            ("cases run", "{cases}"),
            ("ok (exit 0)", "{counts.ok}"),
            ("refused (one error line, exit 2)", "{counts.refused}"),
            ("internal errors", "{counts.internal}"),
            ("Typer boxes or usage blocks", "{counts.box}"),
            ("tracebacks", "{counts.traceback}"),
            ("hangs (timeout, nothing printed)", "{counts.hang}"),
            ("slow (timeout while printing progress)", "{counts.slow}"),
            ("other exits", "{counts.other}"),
            ("cases that changed a file of the user's", "{counts.lost}"),
        ),
    ),
    "activity-breaks": Spec(
        "Activity: how long a break must be",
        "30 simulated days of the needs-real-breaks persona, whose reward of starting work "
        "depends on the length of the break before; the analysis with break-length buckets "
        "0, 5, 10 and 20 minutes, compared with the persona's true reward.",
        "shortest break that restores work {break_restores_minutes:g} min (true "
        "{break_restores_minutes_true:g}), Spearman {spearman_true:.3f}",
        (
            (
                "shortest break after which starting work is about its best (true), minutes",
                "{break_restores_minutes:g} ({break_restores_minutes_true:g})",
            ),
            ("Spearman with the true reward", "{spearman_true:.3f}"),
            ("states compared", "{n_states_compared}"),
            (
                "profile-likelihood intervals covering the truth",
                "{profile_interval_coverage_true:.2f}",
            ),
            ("bootstrap intervals covering the truth", "{bootstrap_interval_coverage_true:.2f}"),
        ),
    ),
    "bench-rollout-expert": Spec(
        "Rollout expert: racing the rollouts",
        "Acrobot's rollout expert (the 21^4 planner improved by exact lookahead): racing the "
        "successors' rollouts until the first finishes, against valuing every successor in "
        "full, on the same decisions.",
        "racing {rollout_expert_ratio:.1f}x faster, identical actions: {identical_actions}",
        (
            ("racing over valuing in full (wall time)", "{rollout_expert_ratio:.2f}"),
            ("identical actions", "{identical_actions}"),
            ("episodes: success (mean length)", "{success_rate:.3f} ({mean_length:.1f})"),
            ("off-policy decisions", "{states}"),
        ),
    ),
    "bench-values": Spec(
        "Value basis against a Gymnasium loop",
        "NR00's mountain car: 26 Gaussians, 5,000 states, every successor, gamma 0.99; "
        "irlkit's batched rollouts against Gymnasium's step loop with the policy and features "
        "precomputed.",
        "`values_ratio` {values_ratio:.0f}x",
        (
            ("values_ratio (baseline CPU s over irlkit wall s)", "{values_ratio:.1f}"),
            ("irlkit seconds (wall)", "{values_seconds:.3f}"),
            ("one thread: ratio", "{values_ratio_one_thread_cpu:.1f}"),
        ),
    ),
    "bench-envs": Spec(
        "Batched simulators against Gymnasium",
        "Batches of 100,000 states stepped by irlkit's compiled MountainCar and Acrobot against "
        "the bare `gym.make(id).unwrapped` loop.",
        "`mountaincar_ratio` {mountaincar_ratio:.0f}x, `acrobot_ratio` {acrobot_ratio:.0f}x",
        (
            (
                "mountaincar_ratio (best round; median)",
                "{mountaincar_ratio:.0f} ({mountaincar_ratio_median:.0f})",
            ),
            (
                "acrobot_ratio (best round; median)",
                "{acrobot_ratio:.0f} ({acrobot_ratio_median:.0f})",
            ),
            (
                "MountainCar steps/s: irlkit, Gymnasium",
                "{mountaincar_irlkit_steps_per_s:.3g}, {mountaincar_gym_steps_per_s:.3g}",
            ),
            (
                "Acrobot steps/s: irlkit, Gymnasium",
                "{acrobot_irlkit_steps_per_s:.3g}, {acrobot_gym_steps_per_s:.3g}",
            ),
        ),
    ),
    "bench-quick": Spec(
        "Reward recovery, the quick bench",
        "The reward-recovery benchmark's small variant (`docs/bench.md`): two tasks, the "
        "planner's 10 demonstrated episodes, one seed, every method of the task's kind; each "
        "recovered reward is re-optimised by the planner and scored by the task's true reward "
        "from 1,000 starts as the share of the gap closed between the constant reward and the "
        "truth, with a paired bootstrap 95% interval over the starts.",
        "{sum(rows[*].seeds_above_null)} of {n_cells} cells beat the constant null (95% "
        "interval above 0); below it: {sum(rows[*].seeds_below_null)}; failed: {n_failed}",
        (
            ("cells, of which failed", "{n_cells}, {n_failed}"),
            (
                "cells whose interval lies above the constant null",
                "{sum(rows[*].seeds_above_null)}",
            ),
            ("cells whose interval lies below it", "{sum(rows[*].seeds_below_null)}"),
            *(
                (
                    f"{task}: optimum, constant (mean return); separation, under the changed "
                    "dynamics",
                    f"{{tasks.{task}.optimum_return:.4g}}, {{tasks.{task}.constant_return:.4g}}; "
                    f"{{tasks.{task}.separation:.2f}}, {{tasks.{task}.transfer_separation:.2f}}",
                )
                for task in ("mountaincar-pothole", "gridworld")
            ),
        ),
        _BENCH_ROWS,
    ),
    "bench-lp": Spec(
        "Structured LP solver against HiGHS",
        "The sampled-state LP of eq. 13 built by the pipeline (Acrobot's 12x12 step grid and "
        "MountainCar's 26 Gaussians), solved by irlkit's structured interior point and by "
        "HiGHS's dual simplex and interior point, 5,000 states; the ratio is against the "
        "faster HiGHS method, in wall time.",
        "Acrobot: {rows[problem=acrobot12].ratio:.0f}x faster than HiGHS, objective gap "
        "{rows[problem=acrobot12].rel_objective_gap:.0e}",
        (
            (
                "Acrobot: irlkit, HiGHS dual simplex, HiGHS interior point (s)",
                "{rows[problem=acrobot12].irlkit.seconds:.2f}, "
                "{rows[problem=acrobot12].highs-ds.seconds:.1f}, "
                "{rows[problem=acrobot12].highs-ipm.seconds:.1f}",
            ),
            (
                "Acrobot: ratio (in CPU time)",
                "{rows[problem=acrobot12].ratio:.1f} ({rows[problem=acrobot12].cpu_ratio:.1f})",
            ),
            (
                "MountainCar: irlkit, HiGHS dual simplex, HiGHS interior point (s)",
                "{rows[problem=mountaincar26].irlkit.seconds:.2f}, "
                "{rows[problem=mountaincar26].highs-ds.seconds:.1f}, "
                "{rows[problem=mountaincar26].highs-ipm.seconds:.1f}",
            ),
            (
                "MountainCar: ratio (in CPU time)",
                "{rows[problem=mountaincar26].ratio:.1f} "
                "({rows[problem=mountaincar26].cpu_ratio:.1f})",
            ),
            ("largest relative objective gap to HiGHS", "{max_rel_objective_gap:.1e}"),
            (
                "irlkit's certified relative duality gap, Acrobot",
                "{rows[problem=acrobot12].irlkit.relative_gap:.1e}",
            ),
        ),
    ),
    # irlkit bench's default grid, on two worker processes and on a local Ray cluster.
    **{
        name: Spec(
            f"Reward recovery, the default bench{where}",
            "`irlkit bench`'s default grid (`docs/bench.md`): every named task and every method "
            "of its kind on the planner's 20 demonstrated episodes, demonstration seeds 0-2, "
            f"each task on its own planner grid, judged as the quick bench is; {how}. The wall "
            "time is the grid's on this machine at the load shown; the CPU seconds are the "
            "workers' (`cells/KEY/timings.json` has each cell's), what the whole grid "
            "(`--full`, five times the cells) is estimated from.",
            "{n_cells} cells: {sum(rows[*].seeds_above_null)} beat the constant null (95% "
            "interval above 0), {sum(rows[*].seeds_below_null)} fall below it, "
            "{n_failed} could not fit",
            (
                ("cells, of which failed", "{n_cells}, {n_failed}"),
                (
                    "cells whose interval lies above the constant null",
                    "{sum(rows[*].seeds_above_null)}",
                ),
                ("cells whose interval lies below it", "{sum(rows[*].seeds_below_null)}"),
                *(
                    (
                        f"{label}: separation, under the changed dynamics",
                        f"{{tasks.{task}.separation:.2f}}, "
                        f"{{tasks.{task}.transfer_separation:.2f}}",
                    )
                    for task, label in _TASKS
                ),
            ),
            _BENCH_ROWS,
        )
        for name, where, how in (
            (
                "bench-default",
                "",
                "the cells in two worker processes (`--workers 2`), with other work on the "
                "machine held at the lowest priority (nice 19), which the load average counts",
            ),
            (
                "bench-default-ray",
                " on Ray",
                "the cells as Ray tasks (`--ray ADDRESS`) on a local Ray head started with two "
                "worker CPUs (`ray start --head --num-cpus=2`), on the local run's code: every "
                "cell's metrics equal the local run's. Other measurements ran beside it at nice "
                "5 for most of its run, so its wall time is not the grid's on idle cores, and "
                "its CPU seconds are the driver's alone (Ray's workers are not its children)",
            ),
        )
    },
}

SPECS["objectworld-evd"] = Spec(
    "Objectworld: expected value difference of the finite methods",
    "`scripts/objectworld_evd.py`: objectworld 10x10, 2 colours, 15 objects, layouts 0-2 (the "
    "demonstrations seeded alike). Each recovered reward's optimal policy (ties to the lowest "
    "action) is scored exactly by the true reward from the uniform start; EVD = the truth's "
    "optimum minus that value, averaged over the three layouts. The finite LP (lambda = 0, its "
    "most-margin optimum) is given the expert's optimal policy, and beside it the first LP's "
    "vertex alone; lp, mce and maxent are fitted from 8-128 demonstrations of the planner and "
    "of the Boltzmann demonstrator as the bench fits them (lp constrains only the demonstrated "
    "states).",
    "the finite LP given the expert's policy: largest EVD {lp_policy_max_evd:.3f} (target "
    "{lp_target}); from 128 planner demonstrations lp {mean_evd.planner.lp.128:.3f}, mce "
    "{mean_evd.planner.mce.128:.3f}; from 128 Boltzmann ones lp "
    "{mean_evd.boltzmann.lp.128:.3f}, mce {mean_evd.boltzmann.mce.128:.3f}",
    (
        (
            "finite LP given the expert's policy: largest EVD (target); its vertex alone, mean",
            "{lp_policy_max_evd:.4f} ({lp_target}); {mean_evd.policy.lp-vertex.policy:.3f}",
        ),
        *(
            (
                f"{dem}, {n} demonstrations: lp, mce, maxent (mean EVD)",
                f"{{mean_evd.{dem}.lp.{n}:.3f}}, {{mean_evd.{dem}.mce.{n}:.3f}}, "
                f"{{mean_evd.{dem}.maxent.{n}:.3f}}",
            )
            for dem in ("planner", "boltzmann")
            for n in (8, 16, 32, 64, 128)
        ),
        (
            "lp at or below mce at every count: planner, Boltzmann",
            "{at_or_below_mce_at_every_count.planner.lp}, "
            "{at_or_below_mce_at_every_count.boltzmann.lp}",
        ),
        ("the finite default (irlkit.bench.methods.FINITE_DEFAULT)", "{finite_default}"),
    ),
)

SPECS.update(RECOVER_SPECS)
