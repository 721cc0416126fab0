"""Benchmark: irlkit's batched MountainCar and Acrobot against Gymnasium's single-env step loop.

All sides run in the same process and the same run, alternating (``--rounds`` rounds; the best
rate of each side is kept, which evens out load from other processes):

- Gymnasium, bare: ``gymnasium.make(id).unwrapped``, the environment class itself without
  wrappers, one ``step`` per call with pre-drawn random actions, resetting when an episode
  terminates or reaches the time limit (counted in the loop), for ``--gym-seconds``. This is the
  fair peer of irlkit's step, which does no wrapper work either, and the ratio the targets use.
- Gymnasium through ``gymnasium.make(id)``: the same loop through the standard wrappers
  (TimeLimit, OrderEnforcing, PassiveEnvChecker), as most users call it (``*_make`` keys).
- irlkit: ``env.step`` on a batch of ``--batch`` states (rolled forward: each call steps the
  previous call's next states, terminated rows replaced by fresh starts) with random actions,
  repeated for ``--seconds``: the compiled (numba) step, and the numpy reference
  (``*_irlkit_numpy_*``, informative).

Targets: MountainCar >= 1000x, Acrobot >= 400x (steps per second, irlkit / bare Gymnasium), with
next states identical to Gymnasium's in float64.

All sides are single-threaded, so the rates are computed from the process's CPU time, which
other processes on a shared machine disturb much less than wall-clock time; wall-clock rates and
ratios are reported too (``*_wall``), and the load average at the start and the end.

    python benchmarks/bench_envs.py           # a table
    python benchmarks/bench_envs.py --json    # one JSON object on stdout
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import gymnasium as gym
import numpy as np

from irlkit.envs import Acrobot, MountainCar
from irlkit.envs.base import BatchedEnv

TARGETS = {"mountaincar": 1000.0, "acrobot": 400.0}


def gym_rate(gym_id: str, seconds: float, seed: int = 0, bare: bool = True) -> tuple[float, float]:
    """(CPU, wall) steps per second of a Gymnasium step loop (resetting at episode ends).

    ``bare``: the unwrapped environment, reset when it terminates or after the time limit's
    number of steps; else ``gymnasium.make(gym_id)``, reset when it terminates or truncates.
    """
    made = gym.make(gym_id)
    limit = made.spec.max_episode_steps if made.spec is not None else None
    env = made.unwrapped if bare else made
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, 3, 1 << 16).tolist()
    steps = 0
    start, cpu_start = time.perf_counter(), time.process_time()
    if bare:
        horizon = limit if limit is not None else 1 << 62
        episode = 0
        while True:
            for _ in range(1000):
                _, _, terminated, _, _ = env.step(actions[steps & 0xFFFF])
                steps += 1
                episode += 1
                if terminated or episode == horizon:
                    env.reset()
                    episode = 0
            if time.process_time() - cpu_start >= seconds:
                break
    else:
        while True:
            for _ in range(1000):
                _, _, terminated, truncated, _ = env.step(actions[steps & 0xFFFF])
                steps += 1
                if terminated or truncated:
                    env.reset()
            if time.process_time() - cpu_start >= seconds:
                break
    cpu, wall = time.process_time() - cpu_start, time.perf_counter() - start
    made.close()
    return steps / cpu, steps / wall


def batched_rate(env: BatchedEnv, batch: int, seconds: float, seed: int = 0) -> tuple[float, float]:
    """(CPU, wall) steps per second of ``env.step`` on a rolled-forward batch of states."""
    rng = np.random.default_rng(seed)
    states = rng.uniform(env.state_low, env.state_high, size=(batch, env.state_dim))
    fresh = env.reset(rng, batch)
    action_sets = [rng.integers(0, env.n_actions, batch) for _ in range(4)]
    env.step(states[:10], action_sets[0][:10])  # warm up
    calls = 0
    start, cpu_start = time.perf_counter(), time.process_time()
    while True:
        result = env.step(states, action_sets[calls % 4])
        states = result.next_states
        # terminated rows restart; copyto with a mask does it without the two fancy-index
        # copies of ``states[done] = fresh[done]``
        np.copyto(states, fresh, where=result.terminated[:, None])
        calls += 1
        if time.process_time() - cpu_start >= seconds:
            break
    cpu, wall = time.process_time() - cpu_start, time.perf_counter() - start
    return calls * batch / cpu, calls * batch / wall


def run(batch: int, seconds: float, gym_seconds: float, rounds: int) -> dict[str, Any]:
    """Measure both envs; returns the flat result dictionary printed by ``--json``."""
    out: dict[str, Any] = {"batch": batch, "rounds": rounds, "load_average_start": os.getloadavg()}
    envs = (
        ("mountaincar", MountainCar(backend="numba"), MountainCar(backend="numpy")),
        ("acrobot", Acrobot(backend="numba"), Acrobot(backend="numpy")),
    )
    for name, env, reference in envs:
        assert env.gym_id is not None
        runs: dict[str, list[tuple[float, float]]] = {"bare": [], "make": [], "ours": [], "np": []}
        for r in range(rounds):
            runs["bare"].append(gym_rate(env.gym_id, gym_seconds, seed=r, bare=True))
            runs["make"].append(gym_rate(env.gym_id, gym_seconds, seed=r, bare=False))
            runs["ours"].append(batched_rate(env, batch, seconds, seed=r))
            runs["np"].append(batched_rate(reference, batch, seconds, seed=r))
        best = {k: tuple(max(x) for x in zip(*v, strict=True)) for k, v in runs.items()}
        (bare_cpu, bare_wall), (make_cpu, make_wall) = best["bare"], best["make"]
        (ours_cpu, ours_wall), (np_cpu, np_wall) = best["ours"], best["np"]
        out[f"{name}_gym_steps_per_s"] = bare_cpu
        out[f"{name}_gym_make_steps_per_s"] = make_cpu
        out[f"{name}_irlkit_steps_per_s"] = ours_cpu
        out[f"{name}_irlkit_numpy_steps_per_s"] = np_cpu
        out[f"{name}_ratio"] = ours_cpu / bare_cpu
        out[f"{name}_ratio_make"] = ours_cpu / make_cpu
        out[f"{name}_numpy_ratio"] = np_cpu / bare_cpu
        out[f"{name}_gym_steps_per_s_wall"] = bare_wall
        out[f"{name}_gym_make_steps_per_s_wall"] = make_wall
        out[f"{name}_irlkit_steps_per_s_wall"] = ours_wall
        out[f"{name}_irlkit_numpy_steps_per_s_wall"] = np_wall
        out[f"{name}_ratio_wall"] = ours_wall / bare_wall
        out[f"{name}_ratio_make_wall"] = ours_wall / make_wall
        out[f"{name}_target"] = TARGETS[name]
    out["load_average_end"] = os.getloadavg()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=100_000, help="states per batched step")
    parser.add_argument("--seconds", type=float, default=1.0, help="CPU s per batched measurement")
    parser.add_argument("--gym-seconds", type=float, default=1.5, help="CPU s per Gymnasium loop")
    parser.add_argument("--rounds", type=int, default=2, help="alternating rounds; best is kept")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    result = run(args.batch, args.seconds, args.gym_seconds, args.rounds)
    if args.json:
        print(json.dumps(result, sort_keys=True))
        return
    print(
        f"batch {args.batch:,}, best of {args.rounds} rounds (steps per CPU second); load "
        f"{result['load_average_start'][0]:.1f} -> {result['load_average_end'][0]:.1f}"
    )
    print(
        f"{'env':<12} {'gym bare':>11} {'gym.make':>11} {'irlkit':>13} {'numpy ref':>12} "
        f"{'vs bare':>8} {'vs make':>8} {'wall':>7} {'target':>7}"
    )
    for name in ("mountaincar", "acrobot"):
        ratio = result[f"{name}_ratio"]
        target = result[f"{name}_target"]
        print(
            f"{name:<12} {result[f'{name}_gym_steps_per_s']:>11,.0f} "
            f"{result[f'{name}_gym_make_steps_per_s']:>11,.0f} "
            f"{result[f'{name}_irlkit_steps_per_s']:>13,.0f} "
            f"{result[f'{name}_irlkit_numpy_steps_per_s']:>12,.0f} {ratio:>7.0f}x "
            f"{result[f'{name}_ratio_make']:>7.0f}x {result[f'{name}_ratio_wall']:>6.0f}x "
            f"{target:>6.0f}x{'' if ratio >= target else '  (below target)'}"
        )


if __name__ == "__main__":
    main()
