"""mlirl's options on human-like MountainCar demonstrations: the lapse rate and the first keys.

For each demonstration seed this draws the human-like demonstrations exactly as
``irlkit demos generate mountaincar --expert human --episodes N --seed S`` does (optionally with
another slip rate, to see what the slips do), holds out the last 4 episodes as
``irlkit run mountaincar --demos`` does, fits :class:`irlkit.irl.GridLikelihoodIRL` with the given
options on the 150x150 grid model, and judges the reward as the run does: the planner's policy
from the run's 1,000 starts, and EPIC to the task's reward (its own sample of transitions, so the
estimate differs from the run's by its sampling error, about 0.02). It prints one JSON line per
seed (progress goes to standard error).

    python scripts/mlirl_options.py --seeds 0 1 2                      # the default, ~15 s a seed
    python scripts/mlirl_options.py --seeds 0 1 2 --lapse ml           # lapse rate estimated
    python scripts/mlirl_options.py --seeds 0 1 2 --first-key choice   # no key bias (old default)
    python scripts/mlirl_options.py --seeds 0 1 2 --first-key free     # first keys left out
    python scripts/mlirl_options.py --seeds 0 1 2 --slip 0             # no slips in the play
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np

from irlkit.data import Demonstrations
from irlkit.envs import make
from irlkit.evaluation import behaviour
from irlkit.experiments._sampled import epic_true, true_state_reward
from irlkit.experiments.demos import task_features, task_model
from irlkit.experiments.demos.pipeline import _split
from irlkit.experts import HUMAN_DEFAULTS, human_trajectories
from irlkit.irl import GridLikelihoodIRL
from irlkit.irl.likelihood import FIRST_KEYS
from irlkit.planning import plan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--lapse", default="0", help="a rate in [0, 1) or 'ml' (default 0)")
    ap.add_argument("--first-key", default="bias", choices=list(FIRST_KEYS))
    ap.add_argument("--slip", type=float, default=None, help="the demonstrator's slip rate")
    args = ap.parse_args()
    lapse: float | str = "ml" if args.lapse == "ml" else float(args.lapse)
    env = make("mountaincar")
    params = HUMAN_DEFAULTS["mountaincar"]
    if args.slip is not None:
        params = replace(params, slip=args.slip)
    print("building the 150x150 grid model", file=sys.stderr)
    model = task_model(env, 150)
    features = task_features(env, 9)
    starts = env.reset(np.random.default_rng(0), 1000)  # the run's starts (its first draw)
    for seed in args.seeds:
        trajs, meta = human_trajectories(
            env, args.episodes, seed=seed, params=params, max_steps=env.max_episode_steps
        )
        demos = Demonstrations(tuple(trajs), env_id=env.gym_id, metadata=meta)
        fit_demos, _ = _split(demos, 4)
        t0 = time.perf_counter()
        est = GridLikelihoodIRL(gamma=0.99, lapse=lapse, first_key=args.first_key)
        est.fit(model, fit_demos, features)
        seconds = time.perf_counter() - t0
        found = behaviour(env, plan(model, est.reward_, gamma=0.99).policy, starts)
        epic = epic_true(
            env, est.reward_, true_state_reward(env), gamma=0.99, rng=np.random.default_rng(1)
        )
        row = {
            "seed": seed,
            "episodes": args.episodes,
            "slip": params.slip,
            "lapse_option": lapse,
            "first_key": args.first_key,
            "demonstrator_mean_length": float(np.mean([len(t) for t in trajs])),
            "success": found.success_rate,
            "mean_length": found.mean_length,
            "epic": epic,
            "l2": est.l2_,
            "lag": est.lag_,
            "lapse": est.lapse_,
            "first_key_lapse": est.first_key_lapse_,
            "key_bias": None if est.key_bias_ is None else est.key_bias_.tolist(),
            "selected_iteration": est.selected_ + 1,
            "iterations": est.n_iter_,
            "decisions": len(est.events_),
            "mean_log_likelihood": est.mean_log_likelihood_,
            "fit_seconds": seconds,
        }
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
