"""Benchmark: irlkit's batched MountainCar and Acrobot against Gymnasium's single-env step loop.

Both sides run in the same process and the same run, alternating (``--rounds`` rounds; the best
rate of each side is kept, which evens out load from other processes):

- Gymnasium: ``gymnasium.make(id)`` (with its standard wrappers), one ``step`` per call with
  pre-drawn random actions, resetting at the end of each episode, for ``--gym-seconds``.
- irlkit: ``env.step`` on a batch of ``--batch`` states (rolled forward: each call steps the
  previous call's next states, terminated rows replaced by fresh starts) with random actions,
  repeated for ``--seconds``.

Targets: MountainCar >= 300x, Acrobot >= 100x (steps per second, irlkit / Gymnasium).

Both sides are single-threaded, so the rates are computed from the process's CPU time, which
other processes on a shared machine disturb much less than wall-clock time; wall-clock rates and
ratios are reported too (``*_wall``).

    python benchmarks/bench_envs.py           # a table
    python benchmarks/bench_envs.py --json    # one JSON object on stdout
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import gymnasium as gym
import numpy as np

from irlkit.envs import Acrobot, MountainCar
from irlkit.envs.base import BatchedEnv

TARGETS = {"mountaincar": 300.0, "acrobot": 100.0}


def gym_rate(gym_id: str, seconds: float, seed: int = 0) -> tuple[float, float]:
    """(CPU, wall) steps per second of a plain Gymnasium step loop (resetting at episode ends)."""
    env = gym.make(gym_id)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, 3, 1 << 16).tolist()
    steps = 0
    start, cpu_start = time.perf_counter(), time.process_time()
    while True:
        for _ in range(1000):
            _, _, terminated, truncated, _ = env.step(actions[steps & 0xFFFF])
            steps += 1
            if terminated or truncated:
                env.reset()
        if time.process_time() - cpu_start >= seconds:
            break
    cpu, wall = time.process_time() - cpu_start, time.perf_counter() - start
    env.close()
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
        done = result.terminated
        states[done] = fresh[done]
        calls += 1
        if time.process_time() - cpu_start >= seconds:
            break
    cpu, wall = time.process_time() - cpu_start, time.perf_counter() - start
    return calls * batch / cpu, calls * batch / wall


def run(batch: int, seconds: float, gym_seconds: float, rounds: int) -> dict[str, Any]:
    """Measure both envs; returns the flat result dictionary printed by ``--json``."""
    out: dict[str, Any] = {"batch": batch, "rounds": rounds}
    for name, env in (("mountaincar", MountainCar()), ("acrobot", Acrobot())):
        assert env.gym_id is not None
        gym_runs = []
        ours_runs = []
        for r in range(rounds):
            gym_runs.append(gym_rate(env.gym_id, gym_seconds, seed=r))
            ours_runs.append(batched_rate(env, batch, seconds, seed=r))
        gym_cpu, gym_wall = (max(x) for x in zip(*gym_runs, strict=True))
        ours_cpu, ours_wall = (max(x) for x in zip(*ours_runs, strict=True))
        out[f"{name}_gym_steps_per_s"] = gym_cpu
        out[f"{name}_irlkit_steps_per_s"] = ours_cpu
        out[f"{name}_ratio"] = ours_cpu / gym_cpu
        out[f"{name}_gym_steps_per_s_wall"] = gym_wall
        out[f"{name}_irlkit_steps_per_s_wall"] = ours_wall
        out[f"{name}_ratio_wall"] = ours_wall / gym_wall
        out[f"{name}_target"] = TARGETS[name]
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
    print(f"batch {args.batch:,}, best of {args.rounds} rounds (steps per CPU second)")
    print(f"{'env':<12} {'gymnasium':>12} {'irlkit':>14} {'ratio':>8} {'wall':>8} {'target':>8}")
    for name in ("mountaincar", "acrobot"):
        ratio = result[f"{name}_ratio"]
        target = result[f"{name}_target"]
        print(
            f"{name:<12} {result[f'{name}_gym_steps_per_s']:>12,.0f} "
            f"{result[f'{name}_irlkit_steps_per_s']:>14,.0f} {ratio:>7.0f}x "
            f"{result[f'{name}_ratio_wall']:>7.0f}x {target:>7.0f}x"
            f"{'' if ratio >= target else '  (below target)'}"
        )


if __name__ == "__main__":
    main()
