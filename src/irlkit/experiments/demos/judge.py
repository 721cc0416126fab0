"""Judging a recovered reward: its re-optimised behaviour on the true task beside its negation's
and the constant reward's (:class:`ConstantNull`: per start, paired), from the demonstrated
starts, held-out satisfaction; and whether it explains that the demonstrations reach the goal."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, FloatArray, IntArray, run_episodes

__all__ = [
    "ConstantNull",
    "behaviours",
    "consistency_warnings",
    "constant_null",
    "constant_reward",
    "explains_demonstrated_success",
    "judge",
]

#: The seed of every re-optimised policy's episodes (:func:`irlkit.evaluation.behaviour`'s).
EPISODE_SEED = 0


def constant_reward(states: FloatArray) -> FloatArray:
    """The constant reward, -1 per step: the null of ``irlkit bench`` and the prior's default
    (on MountainCar and Acrobot the env's own reward, so here the constant is the truth)."""
    return np.full(np.asarray(states).shape[0], -1.0)


@dataclass(frozen=True, eq=False)
class ConstantNull:
    """The constant reward's re-optimised policy run from the run's starts: per start its
    return (the env's own reward) and length, and the resampled starts of the paired interval
    ``(n_boot, B)``."""

    returns: FloatArray
    lengths: IntArray
    success: Any
    resamples: IntArray
    level: float = 0.95

    def metrics(self) -> dict[str, Any]:
        """The shared ``control_constant_*`` keys."""
        return {
            "control_constant_reoptimized_success_rate": float(np.mean(self.success)),
            "control_constant_reoptimized_mean_length": float(np.mean(self.lengths)),
            "control_constant_reoptimized_mean_return": float(np.mean(self.returns)),
        }


def constant_null(
    env: BatchedEnv, plans: Any, starts: FloatArray, rng: np.random.Generator, n_boot: int
) -> ConstantNull:
    """:class:`ConstantNull` of the run: the constant reward planned by ``plans``, its episodes
    from ``starts``; ``n_boot`` paired resamples of the starts drawn from ``rng``."""
    pol = plans.plan(constant_reward).policy
    stats = run_episodes(env, pol, starts, rng=np.random.default_rng(EPISODE_SEED))
    n = stats.lengths.size
    return ConstantNull(
        stats.returns.copy(), stats.lengths.copy(), stats.success.copy(),
        rng.integers(0, n, size=(n_boot, n)),
    )  # fmt: skip


def _against_constant(stats: Any, null: ConstantNull) -> dict[str, Any]:
    """The recovered reward's episodes against the constant's, start by start."""
    from irlkit.experiments.demos.intervals import paired_difference

    mean, lo, hi = paired_difference(stats.returns, null.returns, null.resamples, null.level)
    same = bool(
        np.array_equal(stats.returns, null.returns) and np.array_equal(stats.lengths, null.lengths)
    )
    return {
        "reoptimized_mean_return": float(np.mean(stats.returns)),
        "constant_return_difference": mean,
        "constant_return_difference_interval": [lo, hi],
        "constant_return_difference_level": null.level,
        "same_episodes_as_constant": same,
    }


def explains_demonstrated_success(demonstrated: float, planned: float) -> bool | None:
    """Whether a recovered reward is consistent with how often the demonstrations reach the goal.

    ``demonstrated``: the share of the demonstrated episodes that reach the env's goal (its own
    termination); ``planned``: the share of the episodes of the reward's planned policy, from the
    demonstrated episodes' starts, that do. False when the demonstrations mostly reach the goal
    (more than :data:`irlkit.irl.likelihood.GOAL_SHARE` of them, the share mlirl's
    ``goal="prefer"`` uses) and the planned policy mostly does not (at most that share): the
    reward does not explain the demonstrated play. None when the demonstrations mostly do not
    reach the goal (there is no success to explain); True otherwise.
    """
    for name, v in (("demonstrated", demonstrated), ("planned", planned)):
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{name} must be a share in [0, 1]; got {v}")
    from irlkit.irl.likelihood import GOAL_SHARE

    if demonstrated <= GOAL_SHARE:
        return None
    return planned > GOAL_SHARE


def consistency_warnings(metrics: dict[str, dict[str, Any]]) -> list[str]:
    """One warning per method whose reward does not explain the demonstrated successes
    (``explains_demonstrated_success`` false in its metrics)."""
    out = []
    for method, m in metrics.items():
        if m.get("explains_demonstrated_success") is False:
            out.append(
                f"{method}: the demonstrations reach the goal in "
                f"{m['demonstrator_success_rate']:.0%} of their episodes, the policy planned "
                "for its reward in "
                f"{m['planned_success_rate_from_demonstrated_starts']:.0%} from the same starts: "
                "the reward does not explain the demonstrated play"
            )
    return out


def behaviours(
    env: BatchedEnv,
    plans: Any,
    rewards: list[Any],
    starts: FloatArray,
    progress: bool,
    what: str,
) -> list[Any]:
    """The re-optimised policy of each reward (planned in threads, each reward once) run on
    the true task from ``starts``."""
    from irlkit._progress import ProgressBar
    from irlkit.evaluation import behaviour

    planned = plans.plan_many(rewards, progress=progress, description=f"value iteration: {what}")
    out = []
    bar = ProgressBar(progress and len(rewards) > 1, f"episodes: {what}", total=len(rewards))
    try:
        for p in planned:
            out.append(behaviour(env, p.policy, starts))
            bar.step()
    finally:
        bar.close()
    return out


def judge(
    env: BatchedEnv,
    plans: Any,
    reward: Any,
    starts: FloatArray,
    held: Any,
    progress: bool,
    demo_starts: FloatArray,
    null: ConstantNull | None = None,
) -> dict[str, Any]:
    """Re-optimised success of ``reward`` and of its negation (planned together), with ``null``
    the per-start comparison with the constant reward's episodes (:func:`_against_constant`),
    the re-optimised policy's success from the demonstrated starts, and held-out satisfaction;
    EPIC is added by the caller."""
    from irlkit.evaluation import Behaviour, behaviour
    from irlkit.improve import tied_for_best

    out: dict[str, Any] = {}
    mine, negated = plans.plan_many([reward, -reward], progress=progress)
    for prefix, pol in (("", mine.policy), ("control_negated_", negated.policy)):
        stats = run_episodes(env, pol, starts, rng=np.random.default_rng(EPISODE_SEED))
        b = Behaviour(stats.success_rate, stats.mean_length, stats.mean_return, stats.success.size)
        if not prefix and null is not None:
            out.update(_against_constant(stats, null))
        out[f"{prefix}reoptimized_success_rate"] = b.success_rate
        out[f"{prefix}reoptimized_mean_length"] = b.mean_length
        out[f"{prefix}reoptimized_success_interval"] = list(b.success_interval(0.95))
        out[f"{prefix}reoptimized_episodes"] = b.n_episodes
    own = behaviour(env, mine.policy, demo_starts)
    out["planned_success_rate_from_demonstrated_starts"] = own.success_rate
    out["planned_mean_length_from_demonstrated_starts"] = own.mean_length
    out["heldout_satisfaction"] = None
    if held is not None:
        from irlkit.irl.demo_methods import demonstrated_pairs

        hp = demonstrated_pairs(held, env)
        best = tied_for_best(mine.policy.q_values(hp.states))
        out["heldout_satisfaction"] = float(np.mean(best[np.arange(len(hp)), hp.actions]))
        out["heldout_steps"] = len(hp)
    return out
