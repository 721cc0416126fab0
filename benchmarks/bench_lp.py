"""Benchmark: irlkit's structured sampled-LP solver against the plain LP in HiGHS, on real LPs.

The LPs are built by the pipeline itself: on-policy sampled states (the expert with random
actions, from Gymnasium's start distribution), successor values by exact rollouts
(:func:`irlkit.values.successor_values`) and ``beta`` by
:func:`irlkit.irl.eq13.beta_from_successor_values`. Problems:

- ``acrobot12``: Acrobot, 12 x 12 step grid over ``theta1 x theta2`` (d = 144);
- ``acrobot16``: the finer 16 x 16 grid (d = 256);
- ``mountaincar26``: MountainCar, 26 Gaussians over position (d = 26).

For each size the plain formulation is solved by HiGHS's dual simplex and interior point (each
capped at ``--cap`` seconds; a capped run makes the ratio a lower bound) and by irlkit's solver,
in the same run. Built ``beta`` tensors are cached as npz in ``--cache`` (default ``/tmp``).

    python benchmarks/bench_lp.py --quick          # 5,000 states only
    python benchmarks/bench_lp.py --json           # all sizes, one JSON object on stdout
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import resource
import sys
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

from irlkit._io import atomic_path
from irlkit.envs.acrobot import Acrobot
from irlkit.envs.mountaincar import MountainCar
from irlkit.features import GaussianGrid, StepGrid
from irlkit.irl.eq13 import beta_from_successor_values, sampled_lp_objective, solve_sampled_lp
from irlkit.irl.sampled_solver import solve_sampled_structured
from irlkit.policies import AcrobotEnergyPolicy, MountainCarEnergyPolicy
from irlkit.values import successor_values

SIZES = (5_000, 10_000, 20_000, 50_000)
PROBLEMS = ("acrobot12", "acrobot16", "mountaincar26")
GAMMA = 0.99
# Probability of a random action while sampling states. 0, as in the Acrobot experiment: with
# 0.2 the Acrobot LPs are trivial (alpha = 0 optimal, objective 0), which is no test of a solver.
EPSILON = 0.0
SAMPLE_STEPS = 200  # steps per sampling episode (Acrobot's expert needs about 90)


def _problem(name: str) -> tuple[Any, Any, Any]:
    """(env, expert, reward basis). Acrobot's expert pushes along link 1's swing (the "dtheta1"
    rule reaches the goal from every start). With states sampled without random actions its LPs
    have nonzero optima (objective in the thousands at 5,000 states)."""
    if name == "acrobot12":
        grid = StepGrid.from_bounds(-math.pi, math.pi, 12, dims=(0, 1))
        return Acrobot(), AcrobotEnergyPolicy("dtheta1"), grid
    if name == "acrobot16":
        grid = StepGrid.from_bounds(-math.pi, math.pi, 16, dims=(0, 1))
        return Acrobot(), AcrobotEnergyPolicy("dtheta1"), grid
    if name == "mountaincar26":
        return MountainCar(), MountainCarEnergyPolicy(), GaussianGrid.from_bounds(-1.2, 0.6, 26)
    raise ValueError(f"unknown problem {name!r}; choose from {PROBLEMS}")


def sample_on_policy(
    env: Any, expert: Any, n: int, rng: np.random.Generator, steps: int = SAMPLE_STEPS
) -> np.ndarray:
    """``(n, state_dim)`` distinct states visited by the epsilon-random expert.

    ``ceil(3 n / steps)`` episodes run from start states for ``steps`` steps each (restarted when
    they end), so the state distribution does not depend on ``n``; ``n`` are drawn from the pool.
    """
    batch = -(-3 * n // steps)
    cur = env.reset(rng, batch)
    seen: list[np.ndarray] = []
    for _ in range(steps):
        seen.append(cur.copy())
        act = expert(cur)
        rand = rng.random(batch) < EPSILON
        act[rand] = rng.integers(0, env.n_actions, size=int(rand.sum()))
        res = env.step(cur, act)
        cur = res.next_states
        if res.terminated.any():
            cur[res.terminated] = env.reset(rng, int(res.terminated.sum()))
    pool = np.unique(np.concatenate(seen), axis=0)
    return pool[rng.choice(pool.shape[0], size=n, replace=False)]


def build_beta(name: str, n: int, cache: Path, seed: int = 0) -> np.ndarray:
    """``beta`` ``(n, 2, d)`` for a problem, built by the pipeline (cached as npz in ``cache``)."""
    path = cache / f"irlkit_bench_lp_v4_{name}_{n}_{seed}.npz"
    if path.exists():
        with np.load(path, allow_pickle=False) as f:
            return np.asarray(f["beta"])
    env, expert, features = _problem(name)
    rng = np.random.default_rng(seed)
    states = sample_on_policy(env, expert, n, rng)
    V = successor_values(env, expert, features, states, gamma=GAMMA)
    beta = beta_from_successor_values(V, expert(states))
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, beta=beta, states=states)
    return beta


def _highs_worker(beta_path: str, method: str, queue: Any) -> None:
    with np.load(beta_path, allow_pickle=False) as f:
        beta = np.asarray(f["beta"])
    t, c = time.perf_counter(), time.process_time()
    try:
        res = solve_sampled_lp(beta, method=method)
        queue.put(
            {
                "seconds": time.perf_counter() - t,
                "cpu_seconds": time.process_time() - c,
                "objective": res.objective,
                "f_alpha": sampled_lp_objective(beta, res.alpha),
                "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            }
        )
    except Exception as exc:  # reported, not raised: a failed baseline is a result
        queue.put({"seconds": time.perf_counter() - t, "error": repr(exc)})


def time_highs(beta_path: Path, method: str, cap: float) -> dict[str, Any]:
    """Plain HiGHS in a child process, killed at ``cap`` seconds (then ``capped`` is True)."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_highs_worker, args=(str(beta_path), method, queue))
    t = time.perf_counter()
    proc.start()
    proc.join(cap + 60)  # loading the npz and building the sparse LP come on top of the solve
    if proc.is_alive():
        proc.terminate()
        proc.join()
        return {"seconds": time.perf_counter() - t, "capped": True}
    out: dict[str, Any] = queue.get() if not queue.empty() else {"error": "no result"}
    out["capped"] = False
    if out["seconds"] > cap:
        out["capped"] = True
    return out


def time_irlkit(beta: np.ndarray) -> dict[str, Any]:
    tracemalloc.start()
    t, c = time.perf_counter(), time.process_time()
    res, cert = solve_sampled_structured(beta)
    seconds, cpu = time.perf_counter() - t, time.process_time() - c
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "seconds": seconds,
        "cpu_seconds": cpu,
        "objective": res.objective,
        "lower": cert.lower,
        "upper": cert.upper,
        "relative_gap": cert.relative_gap,
        "max_violation": cert.max_violation,
        "iterations": cert.iterations,
        "polished": cert.polished,
        "peak_mb": peak / 2**20,
        "beta_mb": beta.nbytes / 2**20,
    }


def run(
    sizes: tuple[int, ...],
    problems: tuple[str, ...],
    cap: float,
    cache: Path,
    highs_max: int,
    methods: tuple[str, ...] = ("highs-ds", "highs-ipm"),
) -> dict[str, Any]:
    rows = []
    for name in problems:
        for n in sizes:
            beta = build_beta(name, n, cache)
            path = cache / f"irlkit_bench_lp_v4_{name}_{n}_0.npz"
            ours = time_irlkit(beta)
            row: dict[str, Any] = {"problem": name, "n_states": n, "d": beta.shape[2]}
            row["irlkit"] = ours
            best: dict[str, Any] | None = None
            for method in methods:
                if n > highs_max:
                    continue
                h = time_highs(path, method, cap)
                row[method] = h
                if "objective" in h and (best is None or h["seconds"] < best["seconds"]):
                    best = dict(h, method=method)
            if best is None:
                capped = [row[m] for m in ("highs-ds", "highs-ipm") if m in row]
                if capped:
                    best = dict(min(capped, key=lambda h: h["seconds"]), method="capped")
            if best is not None:
                row["best_highs"] = best["method"]
                row["ratio"] = best["seconds"] / ours["seconds"]
                row["ratio_is_lower_bound"] = "objective" not in best
                if "cpu_seconds" in best:
                    row["cpu_ratio"] = best["cpu_seconds"] / ours["cpu_seconds"]
                if "f_alpha" in best:
                    ref = best["f_alpha"]
                    row["rel_objective_gap"] = abs(ours["objective"] - ref) / max(1.0, abs(ref))
            rows.append(row)
            _print_row(row)
    gaps = [r["rel_objective_gap"] for r in rows if "rel_objective_gap" in r]
    out: dict[str, Any] = {"rows": rows, "max_rel_objective_gap": max(gaps) if gaps else None}
    for r in rows:
        if r["problem"] == "acrobot12" and r["n_states"] == 20_000 and "ratio" in r:
            out["ratio_20k"] = r["ratio"]
            out["ratio_20k_is_lower_bound"] = r["ratio_is_lower_bound"]
            if "cpu_ratio" in r:
                out["cpu_ratio_20k"] = r["cpu_ratio"]
        if r["problem"] == "acrobot12" and r["n_states"] == 50_000:
            out["seconds_50k"] = r["irlkit"]["seconds"]
            out["peak_mb_50k"] = r["irlkit"]["peak_mb"]
    return out


def _print_row(row: dict[str, Any]) -> None:
    o = row["irlkit"]
    parts = [
        f"{row['problem']:>14} n={row['n_states']:>6} d={row['d']:>3}",
        f"irlkit {o['seconds']:7.2f}s (cpu {o['cpu_seconds']:.2f}s, {o['iterations']} it, "
        f"gap {o['relative_gap']:.1e}, "
        f"peak {o['peak_mb']:.0f} MB vs beta {o['beta_mb']:.0f} MB)",
    ]
    for m in ("highs-ds", "highs-ipm"):
        if m in row:
            h = row[m]
            tag = ">" if h.get("capped") else ""
            cpu = f" (cpu {h['cpu_seconds']:.1f}s)" if "cpu_seconds" in h else ""
            parts.append(f"{m} {tag}{h['seconds']:.1f}s{cpu}")
    if "ratio" in row:
        tag = ">=" if row["ratio_is_lower_bound"] else ""
        parts.append(f"ratio {tag}{row['ratio']:.1f}")
        if "cpu_ratio" in row:
            parts.append(f"cpu ratio {row['cpu_ratio']:.1f}")
    if "rel_objective_gap" in row:
        parts.append(f"objective gap {row['rel_objective_gap']:.1e}")
    print(" | ".join(parts), file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--quick", action="store_true", help="5,000 states only")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--cap", type=float, default=900.0, help="seconds per plain HiGHS solve")
    p.add_argument("--cache", type=Path, default=Path("/tmp"), help="folder for beta npz files")
    p.add_argument("--problems", default=",".join(PROBLEMS), help="comma-separated problems")
    p.add_argument("--sizes", default=None, help="comma-separated state counts")
    p.add_argument(
        "--highs-max", type=int, default=50_000, help="skip plain HiGHS above this many states"
    )
    p.add_argument("--methods", default="highs-ds,highs-ipm", help="plain HiGHS methods to compare")
    args = p.parse_args(argv)
    sizes = (5_000,) if args.quick else SIZES
    if args.sizes:
        sizes = tuple(int(s) for s in args.sizes.split(","))
    problems = tuple(s for s in args.problems.split(",") if s)
    methods = tuple(s for s in args.methods.split(",") if s)
    out = run(sizes, problems, args.cap, args.cache, args.highs_max, methods)
    if args.json:
        print(json.dumps(out))
    else:
        for key in ("ratio_20k", "seconds_50k", "peak_mb_50k", "max_rel_objective_gap"):
            if key in out:
                print(f"{key}: {out[key]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
