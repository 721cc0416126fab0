"""Benchmark: the racing rollout expert against the same expert valued in full, Acrobot.

The rollout expert (:func:`irlkit.experts.rollout_expert`) improves the 21^4 planner by one
step of exact lookahead. :class:`irlkit.improve.RolloutExpert` races each state's three
rollouts and stops at the first finish; the reference is the definition itself,
:class:`irlkit.improve.ImprovedPolicy` under the task's reward, which runs every rollout to
its end (or the horizon). Both run the same episodes from the same standard starts, and then
decide at the same off-policy states (uniform over the angle box, velocities within +-2 rad/s);
the actions must be identical.

    python benchmarks/bench_rollout_expert.py             # human-readable
    python benchmarks/bench_rollout_expert.py --json      # one JSON object (rollout_expert_ratio)
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from irlkit.envs.acrobot import Acrobot
from irlkit.envs.base import run_episodes
from irlkit.experts import planner_expert
from irlkit.improve import ImprovedPolicy, RolloutExpert
from irlkit.rewards import task_state_reward


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50, help="standard starts (50)")
    parser.add_argument("--states", type=int, default=300, help="off-policy states (300)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)

    env = Acrobot()
    planner = planner_expert("acrobot", env=env)
    racing = RolloutExpert(env, planner, gamma=0.99, horizon=500)
    full = ImprovedPolicy(env, planner, task_state_reward(env), gamma=0.99, horizon=500, bound=1.0)
    rng = np.random.default_rng(args.seed)
    starts = env.reset(rng, args.episodes)
    box = rng.uniform([-np.pi, -np.pi, -2.0, -2.0], [np.pi, np.pi, 2.0, 2.0], (args.states, 4))
    box = box[~env.is_terminal(box)]

    times: dict[str, dict[str, float]] = {}
    results = {}
    for name, policy in (("irlkit", racing), ("reference", full)):
        t0 = time.perf_counter()
        stats = run_episodes(env, policy, starts, rng=np.random.default_rng(args.seed))
        t1 = time.perf_counter()
        actions = policy(box)
        t2 = time.perf_counter()
        times[name] = {"episodes": t1 - t0, "states": t2 - t1}
        results[name] = (stats.success_rate, stats.mean_length, actions)
    same = results["irlkit"][:2] == results["reference"][:2] and bool(
        np.array_equal(results["irlkit"][2], results["reference"][2])
    )
    total = {k: v["episodes"] + v["states"] for k, v in times.items()}
    out = {
        "episodes": args.episodes,
        "states": int(box.shape[0]),
        "success_rate": results["irlkit"][0],
        "mean_length": results["irlkit"][1],
        "identical_actions": same,
        "irlkit_seconds": times["irlkit"],
        "reference_seconds": times["reference"],
        "rollout_expert_ratio": total["reference"] / total["irlkit"],
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"rollout expert, {args.episodes} episodes ({out['success_rate']:.0%}, "
            f"{out['mean_length']:.1f} steps) and {out['states']} off-policy decisions"
        )
        for name in ("irlkit", "reference"):
            t = times[name]
            print(f"  {name:9s} episodes {t['episodes']:6.1f} s  states {t['states']:6.1f} s")
        print(f"  ratio {out['rollout_expert_ratio']:.1f}x, identical actions: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
