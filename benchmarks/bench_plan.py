"""Benchmark: value iteration on the Acrobot grid of the likelihood fit, one thread against
threaded sweeps, from zero against a warm start.

The model is the one the ``mlirl`` fit plans on (:func:`irlkit.experiments.demos.task_model`,
15 nodes per dimension: 50,625 nodes, 3 actions) and the reward a linear one over the fit's
step bases (:func:`irlkit.experiments.demos.task_features`, 12 cells per angle), with
``alpha`` drawn from a seeded Generator. The warm start is the values of the plan of a
slightly perturbed reward (``alpha`` plus ``--perturbation`` times its mean absolute entry
times standard normal noise), as a fit's successive candidates are: that plan is made once,
untimed. Each of the four cases (one thread or :func:`irlkit._compiled.thread_count`
threads, ``$IRLKIT_THREADS``; from zero or from the warm start) runs :func:`irlkit.planning.plan`
``--repeat`` times, the cases taking turns, and its fastest wall-clock time
(``time.perf_counter``) is taken, as is its fastest CPU time (``time.process_time``: on a
loaded machine a one-thread run's CPU time is the smaller); the compiled kernels are loaded
before the clock starts. A grid below twice
:data:`irlkit._planning_kernels.SWEEP_MIN_NODES` nodes (8,192; 9^4 is 6,561) is swept in one
thread whatever ``$IRLKIT_THREADS`` says, so there the two thread counts time the same code.

The answers are checked as well: the threaded plans' values and q are the one-thread plans'
bit for bit, the warm plan's values lie within ``2 gamma tol / (1 - gamma)`` of the cold
plan's (both stop within half that of the fixed point), and the share of nodes whose greedy
action is the same is reported.

    python benchmarks/bench_plan.py               # human-readable
    python benchmarks/bench_plan.py --json        # one JSON object
    python benchmarks/bench_plan.py --grid 9      # another grid
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import numpy as np

from irlkit._compiled import thread_count, threads_set
from irlkit.envs import make
from irlkit.experiments.demos import task_features, task_model
from irlkit.planning import PlanResult, plan
from irlkit.rewards import LinearReward


def _timed(
    repeat: int, cases: dict[str, tuple[int, Any]]
) -> tuple[dict[str, float], dict[str, float], dict[str, PlanResult]]:
    """Each case ``name: (threads, run)`` run ``repeat`` times, the cases taking turns (so that
    a change of the machine's load falls on all of them): the fastest wall-clock and CPU
    seconds of each and its last result."""
    wall = dict.fromkeys(cases, float("inf"))
    cpu = dict.fromkeys(cases, float("inf"))
    out: dict[str, PlanResult] = {}
    for _ in range(repeat):
        for name, (n, run) in cases.items():
            with threads_set(n):
                t0, c0 = time.perf_counter(), time.process_time()
                out[name] = run()
                wall[name] = min(wall[name], time.perf_counter() - t0)
                cpu[name] = min(cpu[name], time.process_time() - c0)
    return wall, cpu, out


def measure(args: argparse.Namespace) -> dict[str, Any]:
    """The four cases' times, sweeps and checks (the module docstring)."""
    env = make("acrobot")
    model = task_model(env, args.grid)
    features = task_features(env, args.cells)
    rng = np.random.default_rng(args.seed)
    alpha = rng.normal(size=features.n_features)
    near = alpha + args.perturbation * np.abs(alpha).mean() * rng.normal(size=alpha.shape[0])
    reward = LinearReward(features, alpha)
    kw = {"gamma": args.gamma, "tol": args.tol}
    start = plan(model, LinearReward(features, near), **kw).values  # untimed, loads the kernels
    threads = thread_count()
    cases = {
        f"{'warm' if init is not None else 'cold'}_{n}": (
            n, lambda init=init: plan(model, reward, initial_values=init, **kw)
        )
        for n in (1, threads)
        for init in (None, start)
    }  # fmt: skip
    times, cpu, plans = _timed(args.repeat, cases)
    one, many = plans["cold_1"], plans[f"cold_{threads}"]
    warm1, warm_many = plans["warm_1"], plans[f"warm_{threads}"]
    bound = 2 * args.gamma * args.tol / (1 - args.gamma)
    diff = float(np.max(np.abs(warm1.values - one.values)))
    return {
        "grid": list(model.grid.shape),
        "nodes": model.n_nodes,
        "threads": threads,
        "perturbation": args.perturbation,
        "seconds": {k: round(v, 4) for k, v in times.items()},
        "cpu_seconds": {k: round(v, 4) for k, v in cpu.items()},
        "iterations_cold": one.iterations,
        "iterations_warm": warm1.iterations,
        "threaded_ratio_cold": round(times["cold_1"] / times[f"cold_{threads}"], 2),
        "threaded_ratio_warm": round(times["warm_1"] / times[f"warm_{threads}"], 2),
        "warm_ratio_one_thread": round(times["cold_1"] / times["warm_1"], 2),
        "warm_threaded_ratio": round(times["cold_1"] / times[f"warm_{threads}"], 2),
        "threaded_same_bits": all(
            np.array_equal(a.values, b.values) and np.array_equal(a.q, b.q)
            for a, b in ((one, many), (warm1, warm_many))
        ),
        "warm_max_value_diff": diff,
        "warm_within_bound": diff <= bound,
        "warm_same_greedy_share": float(np.mean(warm1.q.argmax(0) == one.q.argmax(0))),
        "load_average": round(os.getloadavg()[0], 2),
        "cpus": os.cpu_count(),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=15, help="nodes per dimension (15)")
    ap.add_argument("--cells", type=int, default=12, help="step bases per angle (12)")
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--perturbation", type=float, default=0.01, help="of the warm start (0.01)")
    ap.add_argument("--repeat", type=int, default=5, help="runs per case, fastest kept (5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat must be >= 1; got {args.repeat}")
    if args.grid < 2:
        ap.error(f"--grid must be >= 2; got {args.grid}")
    row = measure(args)
    if args.json:
        print(json.dumps(row))
        return 0
    s, n = row["seconds"], row["threads"]
    print(
        f"plan on the Acrobot {'x'.join(map(str, row['grid']))} grid ({row['nodes']} nodes): "
        f"from zero {s['cold_1']:.3f} s on one thread, {s[f'cold_{n}']:.3f} s on {n} "
        f"(one thread over threaded: {row['threaded_ratio_cold']:.2f}); warm-started "
        f"{s['warm_1']:.3f} s / {s[f'warm_{n}']:.3f} s in {row['iterations_warm']} sweeps against "
        f"{row['iterations_cold']} (cold over warm: {row['warm_ratio_one_thread']:.2f} on one "
        f"thread; one-thread cold over threaded warm: {row['warm_threaded_ratio']:.2f})"
    )
    print(
        f"threaded plans the one-thread plans bit for bit: {row['threaded_same_bits']}; warm "
        f"values within {row['warm_max_value_diff']:.1e} of the cold ones (within the bound: "
        f"{row['warm_within_bound']}), the same greedy action at "
        f"{100 * row['warm_same_greedy_share']:.2f}% of the nodes (load average "
        f"{row['load_average']}, {row['cpus']} CPUs)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
