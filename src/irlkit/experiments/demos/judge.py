"""Judging a recovered reward: its re-optimised behaviour on the true task beside its negation's,
from the demonstrated starts, held-out satisfaction; and whether it explains that the
demonstrations reach the goal."""

from __future__ import annotations

from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, FloatArray

__all__ = ["behaviours", "consistency_warnings", "explains_demonstrated_success", "judge"]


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
) -> dict[str, Any]:
    """Re-optimised success of ``reward`` and of its negation (planned together), the
    re-optimised policy's success from the demonstrated starts, and held-out satisfaction; EPIC
    is added by the caller."""
    from irlkit.evaluation import behaviour
    from irlkit.improve import tied_for_best

    out: dict[str, Any] = {}
    mine, negated = plans.plan_many([reward, -reward], progress=progress)
    for prefix, pol in (("", mine.policy), ("control_negated_", negated.policy)):
        b = behaviour(env, pol, starts)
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
