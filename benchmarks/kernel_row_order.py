"""Experiment: how much of a compiled step is the C library's mispredicted branches, and
whether processing the rows in a sorted order wins that time back (``--env acrobot`` or
``mountaincar``).

The compiled steps (:func:`irlkit.envs.acrobot.acrobot_step_kernel`: four merged ``sincos``
and eight to ten ``cos`` per step; :func:`irlkit.envs.mountaincar.mountaincar_step_kernel`:
one ``cos``) call the C library's trig functions, whose code branches on the argument's range,
sign and quadrant. On a batch of unrelated states, as ``benchmarks/bench_envs.py`` steps,
consecutive rows take different branches, and the processor mispredicts them. This script
measures, on one thread, in CPU nanoseconds per step (best of ``--rounds`` interleaved
rounds):

- ``as_given_ns``: the kernel on ``bench_envs.py``'s kind of batch (uniform over the state box,
  rolled forward ``--warm`` random steps, terminated rows restarted);
- ``identical_rows_ns``: the kernel on batches that repeat one row of that batch (``--probes``
  rows, each its own batch, averaged): every branch predicted, the floor of this kernel;
- ``presorted_ns``: the kernel on the same rows sorted by a coarse state key (``--bins`` per
  coordinate), already laid out contiguously: the branches that a sort can make predictable;
- ``ordered_ns``: a complete step in that order, as a library step would do it: the key, a
  counting sort, the gather into the sorted layout, the kernel, the scatter back. Its next
  states are checked equal to the kernel's, bit for bit.

``*_ratio`` keys turn each rate into ``bench_envs.py``'s ``*_ratio`` for ``--threads``
threads of that rate each, against the bare env's CPU rate measured in the same rounds (each
side's best round). They bound what an ordering could give: ``bench_envs.py``'s threaded rate
is below ``--threads`` times the one-thread rate; ``bench_envs.py`` remains the measure.

    python benchmarks/kernel_row_order.py                      # Acrobot, a table
    python benchmarks/kernel_row_order.py --env mountaincar    # MountainCar
    python benchmarks/kernel_row_order.py --json               # one JSON object
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

from bench_envs import gym_rate  # the bare env's loop, run as bench_envs.py runs it
from irlkit.envs import Acrobot, MountainCar
from irlkit.envs._acrobot_kernel import acrobot_step_kernel
from irlkit.envs._threads import keep_freed_memory
from irlkit.envs.mountaincar import mountaincar_step_kernel

Step = Callable[[], object]
ENVS = {"acrobot": Acrobot, "mountaincar": MountainCar}


@njit(cache=False, nogil=True, error_model="numpy")
def step_kernel(
    states: np.ndarray,
    actions: np.ndarray,
    out: np.ndarray,
    terminated: np.ndarray,
    reward: np.ndarray,
) -> int:
    """The library's compiled step of the env whose states these are (4 columns: Acrobot)."""
    if states.shape[1] == 4:
        return acrobot_step_kernel(states, actions, 2.0, out, terminated, reward)
    return mountaincar_step_kernel(states, actions, out, terminated, reward)


@njit(cache=False, nogil=True, error_model="numpy")
def state_keys(states: np.ndarray, low: np.ndarray, high: np.ndarray, bins: int) -> np.ndarray:
    """A coarse cell of each state: ``bins`` equal bins per coordinate over the box
    ``[low, high]`` (states outside it go to the nearest bin), in lexicographic order."""
    n, dim = states.shape
    keys = np.empty(n, np.int64)
    scale = bins / (high - low)
    top = bins - 0.5
    for i in range(n):
        key = 0
        for j in range(dim):
            b = (states[i, j] - low[j]) * scale[j]
            key = key * bins + int(min(max(b, 0.0), top))  # branch-free clamp
        keys[i] = key
    return keys


@njit(cache=False, nogil=True, error_model="numpy")
def ordered_step(
    states: np.ndarray,
    actions: np.ndarray,
    out: np.ndarray,
    terminated: np.ndarray,
    reward: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    bins: int,
) -> int:
    """The kernel's step of every row, the rows taken in the order of :func:`state_keys`
    (a counting sort; the rows gathered into that order, stepped, and scattered back)."""
    n, dim = states.shape
    keys = state_keys(states, low, high, bins)
    cells = bins**dim
    starts = np.zeros(cells + 1, np.int64)
    for i in range(n):
        starts[keys[i] + 1] += 1
    for k in range(cells):
        starts[k + 1] += starts[k]
    order = np.empty(n, np.int64)
    sorted_states = np.empty((n, dim))
    sorted_actions = np.empty(n, np.int64)
    for i in range(n):
        j = starts[keys[i]]
        starts[keys[i]] = j + 1
        order[j] = i
        for c in range(dim):
            sorted_states[j, c] = states[i, c]
        sorted_actions[j] = actions[i]
    next_states = np.empty((n, dim))
    done = np.empty(n, np.bool_)
    paid = np.empty(n)
    if step_kernel(sorted_states, sorted_actions, next_states, done, paid) >= 0:
        # the first refused row in the caller's order, as the kernel names it
        return step_kernel(states, actions, out, terminated, reward)
    for j in range(n):
        i = order[j]
        for c in range(dim):
            out[i, c] = next_states[j, c]
        terminated[i] = done[j]
        reward[i] = paid[j]
    return -1


def rolled_batch(name: str, batch: int, warm: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``bench_envs.py``'s kind of batch: uniform over the state box, rolled forward ``warm``
    random steps (terminated rows restarted), and random actions for the measured step."""
    env = ENVS[name](backend="numba", threads=1)
    rng = np.random.default_rng(seed)
    states = rng.uniform(env.state_low, env.state_high, size=(batch, env.state_dim))
    fresh = env.reset(rng, batch)
    for _ in range(warm):
        result = env.step(states, rng.integers(0, 3, batch))
        states = result.next_states
        done = np.flatnonzero(result.terminated)
        states[done] = fresh[done]
    return np.ascontiguousarray(states), rng.integers(0, 3, batch)


def ns_per_row(step: Step, rows: int, min_seconds: float) -> float:
    """CPU nanoseconds per row of ``step`` (called until ``min_seconds`` of CPU time)."""
    step()
    calls = 0
    start = time.process_time()
    while True:
        step()
        calls += 1
        elapsed = time.process_time() - start
        if elapsed >= min_seconds:
            return elapsed / (calls * rows) * 1e9


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.array_equal(a.view(np.uint64), b.view(np.uint64)))


def run(args: argparse.Namespace) -> dict[str, Any]:
    # the library's steps keep freed memory mapped (no page faults for each call's scratch
    # arrays); the ordered step's scratch arrays get the same treatment
    malloc_tuned = keep_freed_memory()
    env = ENVS[args.env]()
    assert env.gym_id is not None
    low, high = np.asarray(env.state_low, float), np.asarray(env.state_high, float)
    states, actions = rolled_batch(args.env, args.batch, args.warm, args.seed)
    n, dim = states.shape
    out, terminated, reward = np.empty((n, dim)), np.empty(n, np.bool_), np.empty(n)
    if step_kernel(states, actions, out, terminated, reward) >= 0:
        raise RuntimeError("the kernel refused a row of the rolled batch")
    reference, reference_done, reference_reward = out.copy(), terminated.copy(), reward.copy()

    order = np.argsort(state_keys(states, low, high, args.bins), kind="stable")
    presorted, presorted_actions = np.ascontiguousarray(states[order]), actions[order]
    step_kernel(presorted, presorted_actions, out, terminated, reward)
    if not same_bits(out, reference[order]):
        raise AssertionError("the presorted rows stepped to other bits")
    if ordered_step(states, actions, out, terminated, reward, low, high, args.bins) >= 0:
        raise RuntimeError("the ordered step refused a row")
    if not (
        same_bits(out, reference)
        and np.array_equal(terminated, reference_done)
        and same_bits(reward, reference_reward)
    ):
        raise AssertionError("the ordered step gave other bits than the kernel")

    rng = np.random.default_rng(args.seed + 1)
    probes = rng.choice(n, size=args.probes, replace=False)
    repeated = [
        (np.ascontiguousarray(np.repeat(states[p : p + 1], n, axis=0)), np.full(n, actions[p]))
        for p in probes
    ]

    def kernel(s: np.ndarray, a: np.ndarray) -> Step:
        return lambda: step_kernel(s, a, out, terminated, reward)

    def ordered() -> int:
        return int(ordered_step(states, actions, out, terminated, reward, low, high, args.bins))

    names = ("as_given_ns", "identical_rows_ns", "presorted_ns", "ordered_ns")
    rounds: dict[str, list[float]] = {k: [] for k in (*names, "bare_steps_per_s")}
    for r in range(args.rounds):
        rounds["bare_steps_per_s"].append(gym_rate(env.gym_id, args.gym_seconds, seed=r)[0])
        rounds["as_given_ns"].append(ns_per_row(kernel(states, actions), n, args.seconds))
        rounds["presorted_ns"].append(
            ns_per_row(kernel(presorted, presorted_actions), n, args.seconds)
        )
        rounds["ordered_ns"].append(ns_per_row(ordered, n, args.seconds))
        rounds["identical_rows_ns"].append(
            statistics.fmean(
                ns_per_row(kernel(s, a), n, args.seconds / args.probes) for s, a in repeated
            )
        )
    result: dict[str, Any] = {
        "env": args.env,
        "batch": n,
        "bins": args.bins,
        "rounds": args.rounds,
        "threads": args.threads,
        "malloc_tuned": malloc_tuned,
        "bare_steps_per_s": max(rounds["bare_steps_per_s"]),
        "load_average_end": os.getloadavg(),
    }
    for key in names:
        best = min(rounds[key])
        result[key] = best
        rate = args.threads * 1e9 / best
        result[key.replace("_ns", "_ratio")] = rate / result["bare_steps_per_s"]
    result["rounds_each"] = rounds
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=sorted(ENVS), default="acrobot")
    parser.add_argument("--batch", type=int, default=100_000, help="rows (100,000)")
    parser.add_argument("--warm", type=int, default=200, help="random steps before (200)")
    parser.add_argument("--bins", type=int, default=8, help="key bins per coordinate (8)")
    parser.add_argument("--probes", type=int, default=8, help="rows for identical_rows (8)")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (5)")
    parser.add_argument("--seconds", type=float, default=0.5, help="CPU s per measurement")
    parser.add_argument("--gym-seconds", type=float, default=0.6, help="CPU s per bare loop")
    parser.add_argument("--threads", type=int, default=2, help="threads in the ratios (2)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if min(args.batch, args.bins, args.probes, args.rounds, args.threads) < 1 or args.warm < 0:
        parser.error("--batch, --bins, --probes, --rounds and --threads must be positive")
    if args.probes > args.batch:
        parser.error("--probes is at most --batch")
    if args.bins > 16:
        parser.error("--bins is at most 16 (bins**4 cells)")
    if args.seconds <= 0 or args.gym_seconds <= 0:
        parser.error("the seconds must be positive")
    result = run(args)
    if args.json:
        print(json.dumps(result, sort_keys=True))
        return 0
    print(
        f"{args.env} kernel, one thread, batch {result['batch']:,}, best of {args.rounds} "
        f"rounds; bare env {result['bare_steps_per_s']:,.0f} steps/s; ratios for "
        f"{args.threads} threads"
    )
    for key, label in (
        ("as_given", "as given (bench_envs.py's kind of batch)"),
        ("identical_rows", "identical rows (every branch predicted)"),
        ("presorted", f"presorted by a {args.bins}-bin key (sort not timed)"),
        ("ordered", "ordered step (key, sort, gather, step, scatter)"),
    ):
        print(f"{label:<50} {result[key + '_ns']:>7.1f} ns  {result[key + '_ratio']:>6.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
