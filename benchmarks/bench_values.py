"""Benchmark: batched rollout value bases against a per-state Gymnasium loop, MountainCar.

NR00's mountain-car setting: 26 Gaussian bases over position, ``|S0| = 5000`` states drawn
uniformly from the state box, the value basis at every action's successor (3 per state, the
``(B, A, d)`` tensor the sampled LP needs), ``gamma = 0.99``, horizon ``H_eps`` with
``eps = 1e-3``. The expert is irlkit's planner (:func:`irlkit.experts.planner_expert`) when it
can be imported, else (or with ``--expert energy``) the energy heuristic.

irlkit (:func:`irlkit.values.successor_values`) runs on all states; with the planner as the
expert its rollouts are compiled to termination, the Gaussians summed inside, over threads
(:mod:`irlkit._rollout_kernels`; the energy heuristic runs the batched numpy loop). The
reference is the same estimator written as a plain loop over
``gymnasium.make("MountainCar-v0").unwrapped``: for each state and action set ``env.state``,
step, then step the expert one state at a time, summing ``gamma^t phi(s_t)`` until termination
or the horizon. It runs on a subsample (``--subsample``) and its time is extrapolated per
state; both must agree on the subsample.

The baseline that is timed is that loop with its policy and features for free: a first, untimed
pass of the loop (calling the policy and the features once per step) records every rollout's
actions and feature rows; the timed pass replays the recorded actions through Gymnasium's
``step`` (checking that every rollout ends where the first pass's did) and sums the recorded
feature rows with their discounts in one vectorised product. Its cost is Gymnasium's step and a
list append per step: no per-step policy or feature call at batch size 1, which in irlkit costs
more than the step itself (the interpolated planner about 300 us, the Gaussians about 40 us,
against about 25 us for the step). The first pass's time is reported too
(``reference_with_policy_seconds_per_state``), as is the machine's load average.

irlkit's rollouts run in threads (:func:`irlkit._compiled.thread_count`: the CPUs this process
may use, at most 8, or ``$IRLKIT_THREADS``), so its time is wall-clock seconds
(``values_seconds``, ``time.perf_counter``), and ``values_ratio`` is the baseline's CPU seconds
(``time.process_time``; one thread, so on a quiet machine its CPU and wall-clock times agree, and
on a loaded one its CPU time is the smaller) over irlkit's wall-clock seconds. irlkit's
one-thread CPU seconds (``$IRLKIT_THREADS=1`` for that call) and their ratio are reported too
(``values_seconds_one_thread_cpu``, ``values_ratio_one_thread_cpu``), as are the threaded run's
CPU seconds and both sides' wall-clock ratio (``values_ratio_wall``). Each side is timed
``--repeat`` times and its fastest time is taken (the same for both). irlkit's compiled step,
policy and rollout kernels are loaded before the clock starts.

    python benchmarks/bench_values.py               # human-readable
    python benchmarks/bench_values.py --json        # one JSON object: values_ratio, values_seconds
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np

from irlkit._compiled import thread_count, threads_set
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
) -> tuple[np.ndarray, list[list[int]], list[np.ndarray]]:
    """``(B, 3, d)`` by a per-state Gymnasium loop (the estimator written plainly).

    Also returns, per rollout (state-major, then action), the actions taken after the first step
    and the ``(T, d)`` feature rows of the states visited, for :func:`replay_gymnasium`.
    """
    env = gym.make("MountainCar-v0").unwrapped
    env.reset(seed=0)
    out = np.zeros((states.shape[0], 3, features.n_features))
    actions: list[list[int]] = []
    rows: list[np.ndarray] = []
    for b, s in enumerate(states):
        for a in range(3):
            env.state = np.array(s, dtype=np.float64)
            _, _, terminated, _, _ = env.step(a)
            taken: list[int] = []
            phis: list[np.ndarray] = []
            if not terminated:  # a terminal successor is worth 0
                total = np.zeros(features.n_features)
                for t in range(horizon):
                    x = np.asarray(env.state, dtype=np.float64)[None, :]
                    phi = features(x)[0]
                    phis.append(phi)
                    total += GAMMA**t * phi
                    if t == horizon - 1:
                        break
                    action = int(policy(x)[0])
                    taken.append(action)
                    _, _, terminated, _, _ = env.step(action)
                    if terminated:
                        break
                out[b, a] = total
            actions.append(taken)
            rows.append(np.array(phis).reshape(-1, features.n_features))
    env.close()
    return out, actions, rows


def replay_gymnasium(
    states: np.ndarray, actions: list[list[int]], rows: list[np.ndarray], horizon: int
) -> np.ndarray:
    """The timed baseline: Gymnasium's steps along the recorded rollouts, then one weighted sum.

    Every rollout must end (termination or the horizon) exactly where the recorded one did.
    """
    env = gym.make("MountainCar-v0").unwrapped
    env.reset(seed=0)
    step = env.step
    lengths = []
    k = 0
    for s in states:
        for a in range(3):
            env.state = np.array(s, dtype=np.float64)
            terminated = step(a)[2]
            n = 0
            if not terminated:
                n = 1
                for action in actions[k]:
                    terminated = step(action)[2]
                    if terminated:
                        break
                    n += 1
            lengths.append(n)
            k += 1
    env.close()
    if lengths != [len(r) for r in rows]:
        raise AssertionError("the replayed rollouts ended elsewhere than the recorded ones")
    weights = GAMMA ** np.arange(horizon)
    d = rows[0].shape[1]
    return np.array([weights[: len(r)] @ r if len(r) else np.zeros(d) for r in rows]).reshape(
        len(states), 3, d
    )


def run(
    n_states: int, subsample: int, expert_kind: str, seed: int, repeat: int = 3
) -> dict[str, Any]:
    env = MountainCar()
    features = GaussianGrid.from_bounds(-1.2, 0.6, 26)
    policy, expert_name, build_seconds = make_expert(expert_kind, env)
    rng = np.random.default_rng(seed)
    states = rng.uniform(env.state_low, env.state_high, size=(n_states, 2))
    horizon = horizon_for(GAMMA, EPS, features.max_abs)

    # load the compiled step, policy and rollout kernels before the clock starts (once a process)
    env.step(states[:1], np.zeros(1, dtype=np.int64))
    policy(states[:1])
    successor_values(env, policy, features, states[:8], gamma=GAMMA, eps=EPS)
    threads = thread_count()
    V: np.ndarray | None = None
    irlkit_wall = irlkit_cpu = one_cpu = math.inf
    for _ in range(repeat):
        t0, w0 = time.process_time(), time.perf_counter()
        V = successor_values(env, policy, features, states, gamma=GAMMA, eps=EPS)
        irlkit_cpu = min(irlkit_cpu, time.process_time() - t0)
        irlkit_wall = min(irlkit_wall, time.perf_counter() - w0)
        with threads_set(1):
            t0 = time.process_time()
            V1 = successor_values(env, policy, features, states, gamma=GAMMA, eps=EPS)
            one_cpu = min(one_cpu, time.process_time() - t0)
        if not np.array_equal(V1, V):
            raise AssertionError("one thread and several gave different values")
    assert V is not None

    sub = states[:subsample]
    t0 = time.process_time()
    V_ref, actions, rows = reference_successor_values(sub, policy, features, horizon)
    with_policy_seconds = time.process_time() - t0
    ref_seconds = ref_wall = math.inf
    for _ in range(repeat):
        t0, w0 = time.process_time(), time.perf_counter()
        V_replay = replay_gymnasium(sub, actions, rows, horizon)
        ref_seconds = min(ref_seconds, time.process_time() - t0)
        ref_wall = min(ref_wall, time.perf_counter() - w0)
    ref_extrapolated = ref_seconds / subsample * n_states
    max_abs_diff = float(np.max(np.abs(V[:subsample] - V_ref)))
    replay_diff = float(np.max(np.abs(V_replay - V_ref)))
    return {
        "values_ratio": ref_extrapolated / irlkit_wall,
        "values_seconds": irlkit_wall,
        "values_timing": "irlkit wall-clock seconds (threaded) against the baseline's CPU seconds",
        "values_threads": threads,
        "values_seconds_cpu": irlkit_cpu,
        "values_seconds_one_thread_cpu": one_cpu,
        "values_ratio_one_thread_cpu": ref_extrapolated / one_cpu,
        "values_ratio_wall": ref_wall / subsample * n_states / irlkit_wall,
        "repeat": repeat,
        "reference": "Gymnasium unwrapped step loop, policy and features precomputed",
        "reference_seconds_extrapolated": ref_extrapolated,
        "reference_seconds_per_state": ref_seconds / subsample,
        "reference_steps": int(sum(len(a) for a in actions) + 3 * subsample),
        "reference_with_policy_seconds_per_state": with_policy_seconds / subsample,
        "ratio_against_loop_with_policy": with_policy_seconds / subsample * n_states / irlkit_wall,
        "reference_subsample": subsample,
        "n_states": n_states,
        "n_bases": features.n_features,
        "horizon": horizon,
        "gamma": GAMMA,
        "expert": expert_name,
        "expert_build_seconds": build_seconds,
        "max_abs_diff_on_subsample": max_abs_diff,
        "max_abs_diff_replay": replay_diff,
        "agree": bool(max_abs_diff <= 1e-9 and replay_diff <= 1e-9),
        "load_average": os.getloadavg(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=5000, help="|S0| (default 5000)")
    parser.add_argument("--subsample", type=int, default=100, help="states for the reference")
    parser.add_argument("--expert", choices=("auto", "planner", "energy"), default="auto")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3, help="timings per side (fastest kept)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if not 1 <= args.subsample <= args.states:
        parser.error("--subsample must be between 1 and --states")
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    result = run(args.states, args.subsample, args.expert, args.seed, args.repeat)
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        print(
            f"MountainCar value bases: {result['n_states']} states x 3 actions x "
            f"{result['n_bases']} Gaussians, gamma {GAMMA}, H = {result['horizon']}, "
            f"expert = {result['expert']}"
        )
        print(
            f"  irlkit successor_values        {result['values_seconds']:9.3f} s wall-clock "
            f"({result['values_threads']} threads; one thread "
            f"{result['values_seconds_one_thread_cpu']:.3f} CPU s)"
        )
        print(
            f"  Gymnasium step loop            "
            f"{result['reference_seconds_extrapolated']:9.2f} CPU s "
            f"(policy and features precomputed; extrapolated from "
            f"{result['reference_subsample']} states)"
        )
        print(
            f"  ratio                          {result['values_ratio']:9.1f}x "
            f"(one thread, CPU: {result['values_ratio_one_thread_cpu']:.1f}x)"
        )
        print(
            f"  max |difference| on subsample  {result['max_abs_diff_on_subsample']:9.2e} "
            f"({'agree' if result['agree'] else 'DISAGREE'})"
        )
    return 0 if result["agree"] else 1


if __name__ == "__main__":
    sys.exit(main())
