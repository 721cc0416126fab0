"""Benchmark: batched rollout value bases against a per-state Gymnasium loop, MountainCar.

NR00's mountain-car setting: 26 Gaussian bases over position, ``|S0| = 5000`` states drawn
uniformly from the state box, the value basis at every action's successor (3 per state, the
``(B, A, d)`` tensor the sampled LP needs), ``gamma = 0.99``, horizon ``H_eps`` with
``eps = 1e-3``. The expert is irlkit's planner (:func:`irlkit.experts.planner_expert`) when it
can be imported, else (or with ``--expert energy``) the energy heuristic.

irlkit (:func:`irlkit.values.successor_values`) runs on all states. The reference is the same
estimator written as a plain loop: ``gymnasium.make("MountainCar-v0").unwrapped``, for each
state and action set ``env.state``, step, then step the expert one state at a time, summing
``gamma^t phi(s_t)`` until termination or the horizon. It runs on a subsample (``--subsample``)
and its time is extrapolated per state; both must agree on the subsample.

    python benchmarks/bench_values.py               # human-readable
    python benchmarks/bench_values.py --json        # one JSON object: values_ratio, values_seconds
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np

from irlkit.envs.mountaincar import MountainCar
from irlkit.features import GaussianGrid
from irlkit.policies import MountainCarEnergyPolicy
from irlkit.values import horizon_for, successor_values

GAMMA = 0.99
EPS = 1e-3


def make_expert(kind: str, env: MountainCar) -> tuple[Any, str, float]:
    """The expert policy, its name and the seconds it took to build."""
    t0 = time.perf_counter()
    if kind in ("auto", "planner"):
        try:
            from irlkit.experts import planner_expert
        except ImportError:
            if kind == "planner":
                raise
        else:
            return planner_expert("mountaincar", env=env), "planner", time.perf_counter() - t0
    return MountainCarEnergyPolicy(), "energy", time.perf_counter() - t0


def reference_successor_values(
    states: np.ndarray, policy: Any, features: GaussianGrid, horizon: int
) -> np.ndarray:
    """``(B, 3, d)`` by a per-state Gymnasium loop (the estimator written plainly)."""
    env = gym.make("MountainCar-v0").unwrapped
    env.reset(seed=0)
    out = np.zeros((states.shape[0], 3, features.n_features))
    for b, s in enumerate(states):
        for a in range(3):
            env.state = np.array(s, dtype=np.float64)
            _, _, terminated, _, _ = env.step(a)
            if terminated:
                continue  # a terminal successor is worth 0
            total = np.zeros(features.n_features)
            for t in range(horizon):
                x = np.asarray(env.state, dtype=np.float64)[None, :]
                total += GAMMA**t * features(x)[0]
                if t == horizon - 1:
                    break
                _, _, terminated, _, _ = env.step(int(policy(x)[0]))
                if terminated:
                    break
            out[b, a] = total
    env.close()
    return out


def run(n_states: int, subsample: int, expert_kind: str, seed: int) -> dict[str, Any]:
    env = MountainCar()
    features = GaussianGrid.from_bounds(-1.2, 0.6, 26)
    policy, expert_name, build_seconds = make_expert(expert_kind, env)
    rng = np.random.default_rng(seed)
    states = rng.uniform(env.state_low, env.state_high, size=(n_states, 2))
    horizon = horizon_for(GAMMA, EPS, features.max_abs)

    t0 = time.perf_counter()
    V = successor_values(env, policy, features, states, gamma=GAMMA, eps=EPS)
    irlkit_seconds = time.perf_counter() - t0

    sub = states[:subsample]
    t0 = time.perf_counter()
    V_ref = reference_successor_values(sub, policy, features, horizon)
    ref_seconds = time.perf_counter() - t0
    ref_extrapolated = ref_seconds / subsample * n_states
    max_abs_diff = float(np.max(np.abs(V[:subsample] - V_ref)))
    return {
        "values_ratio": ref_extrapolated / irlkit_seconds,
        "values_seconds": irlkit_seconds,
        "reference_seconds_extrapolated": ref_extrapolated,
        "reference_seconds_per_state": ref_seconds / subsample,
        "reference_subsample": subsample,
        "n_states": n_states,
        "n_bases": features.n_features,
        "horizon": horizon,
        "gamma": GAMMA,
        "expert": expert_name,
        "expert_build_seconds": build_seconds,
        "max_abs_diff_on_subsample": max_abs_diff,
        "agree": bool(max_abs_diff <= 1e-9),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=5000, help="|S0| (default 5000)")
    parser.add_argument("--subsample", type=int, default=50, help="states for the reference")
    parser.add_argument("--expert", choices=("auto", "planner", "energy"), default="auto")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if not 1 <= args.subsample <= args.states:
        parser.error("--subsample must be between 1 and --states")
    result = run(args.states, args.subsample, args.expert, args.seed)
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        print(
            f"MountainCar value bases: {result['n_states']} states x 3 actions x "
            f"{result['n_bases']} Gaussians, gamma {GAMMA}, H = {result['horizon']}, "
            f"expert = {result['expert']}"
        )
        print(f"  irlkit successor_values        {result['values_seconds']:9.2f} s")
        print(
            f"  per-state Gymnasium loop       {result['reference_seconds_extrapolated']:9.2f} s "
            f"(extrapolated from {result['reference_subsample']} states)"
        )
        print(f"  ratio                          {result['values_ratio']:9.1f}x")
        print(
            f"  max |difference| on subsample  {result['max_abs_diff_on_subsample']:9.2e} "
            f"({'agree' if result['agree'] else 'DISAGREE'})"
        )
    return 0 if result["agree"] else 1


if __name__ == "__main__":
    sys.exit(main())
