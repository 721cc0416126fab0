"""How near optimal each Acrobot expert is, in the sense the LP's constraints ask.

For each expert: its success and episode length over standard starts, and the share of its own
on-policy states where its action is best under the task's reward (-1 per step) with values from
its own rollouts: ``expert_true_reward_satisfaction`` of ``irlkit run acrobot``. An expert that
fails this test in many states cannot be explained by the true reward, so no IRL method should
be expected to recover the true reward from it.

    python scripts/acrobot_experts.py [--states 300] [--starts 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from irlkit.envs.acrobot import Acrobot
from irlkit.envs.base import run_episodes
from irlkit.experiments._sampled import cloned_expert
from irlkit.experts import acrobot_expert, rollout_expert
from irlkit.improve import greedy_keep_expert
from irlkit.irl.samplers import on_policy_states
from irlkit.rewards import RewardFeature, task_state_reward
from irlkit.values import successor_values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=300, help="on-policy states per expert")
    parser.add_argument("--starts", type=int, default=200, help="episodes per expert")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = Acrobot()
    rng = np.random.default_rng(args.seed)
    planner = acrobot_expert(env)
    clone, _, _ = cloned_expert(env, planner, demos=None, n_episodes=20, rng=rng)
    experts = {
        "planner (21^4)": planner,
        "clone of 20 planner episodes": clone,
        "rollout expert (planner + exact lookahead)": rollout_expert(env, planner),
    }
    task = RewardFeature(task_state_reward(env), env.state_dim, 1.0)
    starts = env.reset(rng, args.starts)
    rows = []
    for name, policy in experts.items():
        t0 = time.perf_counter()
        states = on_policy_states(env, policy, args.states, rng)
        actions = policy(states)
        q = successor_values(env, policy, task, states, gamma=0.99, horizon=500)[:, :, 0]
        stats = run_episodes(env, policy, starts)
        rows.append(
            {
                "expert": name,
                "success_rate": stats.success_rate,
                "mean_length": stats.mean_length,
                "true_reward_satisfaction": float(
                    np.mean(greedy_keep_expert(q, actions) == actions)
                ),
                "seconds": time.perf_counter() - t0,
            }
        )
        print(json.dumps(rows[-1]), flush=True)


if __name__ == "__main__":
    main()
