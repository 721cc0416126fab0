"""Benchmark: irlkit's batched MountainCar and Acrobot against Gymnasium's single-env step loop.

All sides run in the same process and the same run, interleaved: ``--rounds`` short rounds
(default 6), each measuring every side once in turn. Every side gets the same treatment: its
best round (``*_steps_per_s``, the rate of the ratios, which discounts the rounds that other
processes disturbed) and its median round (``*_median`` keys, ``*_ratio_median``) are both
reported, and the ratios divide best by best and median by median.

- Gymnasium, bare: ``gymnasium.make(id).unwrapped``, the environment class itself without
  wrappers, one ``step`` per call with pre-drawn random actions, resetting when an episode
  terminates or reaches the time limit (counted in the loop), for ``--gym-seconds`` of CPU time.
  This is the fair peer of irlkit's step, which does no wrapper work either, and the ratio the
  targets use. It is single-threaded Python, so its rate is taken per CPU second (which other
  processes on a shared machine disturb much less than wall-clock time); its wall-clock rate is
  reported too (``*_gym_steps_per_s_wall``).
- Gymnasium through ``gymnasium.make(id)``: the same loop through the standard wrappers
  (TimeLimit, OrderEnforcing, PassiveEnvChecker), as most users call it (``*_make`` keys).
- irlkit: ``env.step`` on a batch of ``--batch`` states (rolled forward: each call steps the
  previous call's next states, terminated rows replaced by fresh starts) with random actions:

  - the compiled (numba) step with all its threads (:func:`irlkit._compiled.thread_count`:
    ``$IRLKIT_THREADS``, else the CPUs this process may use; the JSON's ``threads``), for
    ``--seconds`` of **wall-clock** time, its rate in steps per wall-clock second (CPU time would
    count every thread's seconds). This is the rate of the targets;
  - the same step on one thread (``threads=1``), per CPU second (``*_one_thread_*``);
  - the numpy reference step, per CPU second (``*_irlkit_numpy_*``, informative).

Ratios (``steps per second / steps per second``):

- ``*_ratio``: irlkit with all threads (wall-clock) / the bare env (CPU); the targets are
  MountainCar >= 1000x and Acrobot >= 400x, with next states identical to Gymnasium's in
  float64. ``*_ratio_wall`` divides by the bare env's wall-clock rate instead;
- ``*_ratio_one_thread``: irlkit on one thread (CPU) / the bare env (CPU), core for core;
- ``*_ratio_make``: irlkit with all threads (wall-clock) / ``gym.make`` (CPU);
- ``*_numpy_ratio``: the numpy reference (CPU) / the bare env (CPU).

The threaded rate needs the machine's cores free: on a loaded machine it falls towards the
one-thread rate (or below), which the load average at the start and the end shows. The minor
page faults per batched call (``*_irlkit_faults_per_call``, all threads) show whether the step's
output memory is reused from call to call (about 0) or faulted in anew (hundreds: see
``keep_freed_memory`` in ``src/irlkit/envs/_threads.py``, which the compiled steps call on their
first use; the script calls it before any side runs, so that all sides run under the same
``malloc`` settings: ``malloc_tuned`` in the JSON). ``handoff_us`` is the median wall-clock time
of a threaded call on tiny slices, as many as a MountainCar step of the batch is cut into
(``handoff_us_one_thread``: the same slices in the calling thread alone), the fixed cost per
step of the threads.

    python benchmarks/bench_envs.py           # a table
    python benchmarks/bench_envs.py --json    # one JSON object on stdout
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np

from irlkit._compiled import thread_count
from irlkit.envs import Acrobot, MountainCar
from irlkit.envs._threads import keep_freed_memory, run_counted_slices, slice_bounds
from irlkit.envs.base import BatchedEnv
from irlkit.envs.mountaincar import THREAD_MIN_ROWS, mountaincar_step_slices

TARGETS = {"mountaincar": 1000.0, "acrobot": 400.0}
#: The measured sides, in the order of each round: the bare env, ``gym.make``, irlkit with all
#: threads, on one thread, and the numpy reference.
SIDES = ("bare", "make", "ours", "one", "np")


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


def batched_rate(
    env: BatchedEnv, batch: int, seconds: float, seed: int = 0, wall: bool = False
) -> tuple[float, float, float]:
    """(CPU, wall) steps per second of ``env.step`` on a rolled-forward batch of states, for
    ``seconds`` of CPU time, or of wall-clock time if ``wall``, and the minor page faults per
    call (of all the process's threads)."""
    rng = np.random.default_rng(seed)
    states = rng.uniform(env.state_low, env.state_high, size=(batch, env.state_dim))
    fresh = env.reset(rng, batch)
    action_sets = [rng.integers(0, env.n_actions, batch) for _ in range(4)]
    env.step(states, action_sets[0])  # warm up (compilation, the thread pool)
    clock = time.perf_counter if wall else time.process_time
    calls = 0
    faults_start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    start, cpu_start = time.perf_counter(), time.process_time()
    clock_start = clock()
    while True:
        result = env.step(states, action_sets[calls % 4])
        states = result.next_states
        # terminated rows restart (few per call once the batch is rolling, often none: the
        # cheap any() spares locating them then)
        if result.terminated.any():
            done = np.flatnonzero(result.terminated)
            states[done] = fresh[done]
        calls += 1
        if clock() - clock_start >= seconds:
            break
    cpu, elapsed = time.process_time() - cpu_start, time.perf_counter() - start
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults_start
    return calls * batch / cpu, calls * batch / elapsed, faults / calls


def handoff_us(threads: int, n: int, calls: int = 2000, rows: int = 16) -> float:
    """Median wall-clock microseconds of one call of the compiled MountainCar step on ``n``
    slices of ``rows`` rows each (about 0.4 us of stepping per slice) in ``threads`` threads:
    with the pool's threads, the fixed cost of handing slices to them and waiting for them,
    which a large batch pays once per step."""
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(-1.2, 0.6, n * rows), np.zeros(n * rows)])
    actions = rng.integers(0, 3, n * rows)
    out, terminated, reward = np.empty_like(states), np.empty(n * rows, bool), np.empty(n * rows)
    bounds = [(k * rows, (k + 1) * rows) for k in range(n)]

    def kernel(table: np.ndarray, counter: np.ndarray, results: np.ndarray) -> None:
        mountaincar_step_slices(states, actions, out, terminated, reward, table, counter, results)

    times = []
    for _ in range(calls):
        start = time.perf_counter()
        run_counted_slices(kernel, bounds, threads)
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e6


def run(batch: int, seconds: float, gym_seconds: float, rounds: int) -> dict[str, Any]:
    """Measure both envs; returns the flat result dictionary printed by ``--json``."""
    threads = thread_count()
    # the compiled steps set malloc's thresholds on their first call; set them before any
    # side runs, so that every round of every side runs under the same malloc settings
    malloc_tuned = keep_freed_memory()
    # as many slices as a MountainCar step of the batch is cut into
    handoff_slices = max(2, len(slice_bounds(batch, THREAD_MIN_ROWS, threads)))
    out: dict[str, Any] = {
        "batch": batch,
        "rounds": rounds,
        "threads": threads,
        "malloc_tuned": malloc_tuned,
        "load_average_start": os.getloadavg(),
        # the same slices in the calling thread alone, then with the pool's threads
        "handoff_us_one_thread": handoff_us(1, handoff_slices),
        "handoff_us": handoff_us(threads, handoff_slices),
    }
    envs = (
        (
            "mountaincar",
            MountainCar(backend="numba"),
            MountainCar(backend="numba", threads=1),
            MountainCar(backend="numpy"),
        ),
        (
            "acrobot",
            Acrobot(backend="numba"),
            Acrobot(backend="numba", threads=1),
            Acrobot(backend="numpy"),
        ),
    )
    for name, env, one_thread, reference in envs:
        assert env.gym_id is not None
        runs: dict[str, list[tuple[float, ...]]] = {k: [] for k in SIDES}
        for r in range(rounds):
            runs["bare"].append(gym_rate(env.gym_id, gym_seconds, seed=r, bare=True))
            runs["make"].append(gym_rate(env.gym_id, gym_seconds, seed=r, bare=False))
            runs["ours"].append(batched_rate(env, batch, seconds, seed=r, wall=True))
            runs["one"].append(batched_rate(one_thread, batch, seconds, seed=r))
            runs["np"].append(batched_rate(reference, batch, seconds, seed=r))
        # per side and per measure (CPU rate, wall rate): the best and the median round
        best = {k: [max(x) for x in zip(*v, strict=True)] for k, v in runs.items()}
        median = {k: [statistics.median(x) for x in zip(*v, strict=True)] for k, v in runs.items()}
        for values, suffix in ((best, ""), (median, "_median")):
            (bare_cpu, bare_wall), (make_cpu, make_wall) = values["bare"], values["make"]
            ours_cpu, ours_wall = values["ours"][:2]
            one_cpu, one_wall = values["one"][:2]
            np_cpu, np_wall = values["np"][:2]
            out[f"{name}_gym_steps_per_s{suffix}"] = bare_cpu
            out[f"{name}_gym_steps_per_s_wall{suffix}"] = bare_wall
            out[f"{name}_gym_make_steps_per_s{suffix}"] = make_cpu
            out[f"{name}_gym_make_steps_per_s_wall{suffix}"] = make_wall
            out[f"{name}_irlkit_steps_per_s{suffix}"] = ours_wall  # wall-clock, all threads
            out[f"{name}_irlkit_steps_per_cpu_s{suffix}"] = ours_cpu  # CPU s of all threads
            out[f"{name}_irlkit_one_thread_steps_per_s{suffix}"] = one_cpu
            out[f"{name}_irlkit_one_thread_steps_per_s_wall{suffix}"] = one_wall
            out[f"{name}_irlkit_numpy_steps_per_s{suffix}"] = np_cpu
            out[f"{name}_irlkit_numpy_steps_per_s_wall{suffix}"] = np_wall
            out[f"{name}_ratio{suffix}"] = ours_wall / bare_cpu
            out[f"{name}_ratio_wall{suffix}"] = ours_wall / bare_wall
            out[f"{name}_ratio_one_thread{suffix}"] = one_cpu / bare_cpu
            out[f"{name}_ratio_make{suffix}"] = ours_wall / make_cpu
            out[f"{name}_numpy_ratio{suffix}"] = np_cpu / bare_cpu
        out[f"{name}_irlkit_faults_per_call"] = statistics.median(r[2] for r in runs["ours"])
        out[f"{name}_irlkit_one_thread_faults_per_call"] = statistics.median(
            r[2] for r in runs["one"]
        )
        out[f"{name}_rounds"] = {k: [list(r[:2]) for r in v] for k, v in runs.items()}
        out[f"{name}_target"] = TARGETS[name]
    out["load_average_end"] = os.getloadavg()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=100_000, help="states per batched step")
    parser.add_argument(
        "--seconds",
        type=float,
        default=0.4,
        help="s per batched measurement (wall-clock with all threads, else CPU)",
    )
    parser.add_argument("--gym-seconds", type=float, default=0.6, help="CPU s per Gymnasium loop")
    parser.add_argument(
        "--rounds", type=int, default=6, help="interleaved rounds; best and median reported"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    if args.rounds < 1 or args.batch < 1 or args.seconds <= 0 or args.gym_seconds <= 0:
        parser.error("--rounds and --batch must be positive integers, the seconds positive")
    result = run(args.batch, args.seconds, args.gym_seconds, args.rounds)
    if args.json:
        print(json.dumps(result, sort_keys=True))
        return
    print(
        f"batch {args.batch:,}, best of {args.rounds} rounds, steps per second; irlkit with "
        f"{result['threads']} threads and bare wall per wall-clock second, the others per CPU "
        f"second; load "
        f"{result['load_average_start'][0]:.1f} -> {result['load_average_end'][0]:.1f}"
    )
    print(
        f"{'env':<12} {'gym bare':>10} {'bare wall':>10} {'gym.make':>10} {'irlkit':>12} "
        f"{'1 thread':>12} {'numpy ref':>11} {'vs bare':>8} {'median':>7} {'1 thread':>8} "
        f"{'vs make':>8} {'target':>7}"
    )
    for name in ("mountaincar", "acrobot"):
        ratio = result[f"{name}_ratio"]
        target = result[f"{name}_target"]
        print(
            f"{name:<12} {result[f'{name}_gym_steps_per_s']:>10,.0f} "
            f"{result[f'{name}_gym_steps_per_s_wall']:>10,.0f} "
            f"{result[f'{name}_gym_make_steps_per_s']:>10,.0f} "
            f"{result[f'{name}_irlkit_steps_per_s']:>12,.0f} "
            f"{result[f'{name}_irlkit_one_thread_steps_per_s']:>12,.0f} "
            f"{result[f'{name}_irlkit_numpy_steps_per_s']:>11,.0f} {ratio:>7.0f}x "
            f"{result[f'{name}_ratio_median']:>6.0f}x "
            f"{result[f'{name}_ratio_one_thread']:>7.0f}x {result[f'{name}_ratio_make']:>7.0f}x "
            f"{target:>6.0f}x{'' if ratio >= target else '  (below target)'}"
        )


if __name__ == "__main__":
    main()
