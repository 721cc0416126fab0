"""Objectworld's expected value difference per finite method and number of demonstrations.

On the objectworld instances of the issue (10 x 10, 2 colours, 15 objects, layouts seeded
``--seeds``), each method recovers a reward and is scored as the bench's judge scores a finite
task: the reward's optimal policy (value iteration, ties to the lowest action,
:func:`irlkit.bench.judge.finite_greedy_policy`), its exact discounted true value from the
uniform start, and the EVD = the truth's optimum minus that value. The methods:

- ``lp-policy``: the finite LP (lambda = 0, its most-margin optimum) given the expert's optimal
  policy (value iteration's, ties to the lowest action); beside it ``lp-vertex``, the first
  LP's point alone (``max_margin=False``), which leaves ties;
- ``lp``, ``mce``, ``maxent``: fitted from ``n`` demonstrations of ``--demonstrators`` (the
  task's planner, or Boltzmann over its Q), ``irlkit.tasks.demonstrate(task, demonstrator, n,
  seed)`` with the layout's seed, as the bench fits them (:func:`irlkit.bench.methods.fit`).

The table goes to stderr; one JSON object (every row, and per demonstrator, method and count
the mean EVD over the seeds) is the last line of stdout, and ``--out FILE`` writes it too.

    python scripts/objectworld_evd.py                      # 3 seeds, 8-128 demonstrations
    python scripts/objectworld_evd.py --seeds 0 --counts 8,16 --demonstrators planner
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from typing import Any

import numpy as np

from irlkit._io import to_json, write_json
from irlkit.bench.judge import finite_greedy_policy, finite_true_value
from irlkit.bench.methods import FINITE_DEFAULT, FINITE_METHODS, fit
from irlkit.irl.lp_finite import FiniteLPIRL
from irlkit.mdp import value_iteration
from irlkit.tasks import FiniteTask, demonstrate
from irlkit.tasks.objectworld import objectworld

#: The finite LP's target EVD given the expert's optimal policy (issue 29).
LP_TARGET = 0.03
#: The issue's instances: grid size, colours, objects.
SIZE, COLOURS, OBJECTS = 10, 2, 15


def _ints(text: str, flag: str) -> list[int]:
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{flag}: expected integers separated by commas") from None
    if not out or min(out) < 0:
        raise argparse.ArgumentTypeError(f"{flag}: expected integers >= 0; got {text!r}")
    return out


def evd(task: FiniteTask, reward: np.ndarray, optimum: float) -> float:
    """The truth's optimum minus the true value of ``reward``'s policy (ties to the lowest)."""
    policy = finite_greedy_policy(task.mdp, reward)
    return optimum - finite_true_value(task.mdp, policy, task.true_reward)


def _lp_facts(est: FiniteLPIRL) -> dict[str, Any]:
    r = est.result_
    return {
        "free_states": int(r.free_states.size),
        "completed": r.completed,
        "held": r.held,
        "rounds": r.completion_rounds,
        "smallest_margin": r.smallest_margin,
    }


def policy_rows(task: FiniteTask, seed: int, optimum: float) -> list[dict[str, Any]]:
    """The LP given the expert's optimal policy: its most-margin optimum and its vertex."""
    pi = value_iteration(task.mdp, task.true_reward).policy
    rows = []
    for name, max_margin in (("lp-policy", True), ("lp-vertex", False)):
        t0 = time.perf_counter()
        est = FiniteLPIRL(lam=0.0, max_margin=max_margin).fit(task.mdp, pi)
        rows.append(
            {
                "method": name,
                "demonstrator": "policy",
                "n": None,
                "seed": seed,
                "evd": evd(task, est.reward_table_, optimum),
                "seconds": time.perf_counter() - t0,
                **_lp_facts(est),
            }
        )
    return rows


def demo_rows(
    task: FiniteTask, seed: int, optimum: float, demonstrator: str, n: int, methods: list[str]
) -> list[dict[str, Any]]:
    """Each method fitted from ``n`` demonstrations of ``demonstrator``."""
    demos = demonstrate(task, demonstrator, n, seed)
    rows = []
    for method in methods:
        t0 = time.perf_counter()
        facts: dict[str, Any] = {}
        if method == "lp":  # the bench's lp (bench.methods._fit_finite), with its facts
            est = FiniteLPIRL().fit(task.mdp, demos)
            reward, facts = est.reward_table_, _lp_facts(est)
        else:
            reward = np.asarray(fit(method, task, demos, seed))
        rows.append(
            {
                "method": method,
                "demonstrator": demonstrator,
                "n": n,
                "seed": seed,
                "evd": evd(task, reward, optimum),
                "seconds": time.perf_counter() - t0,
                **facts,
            }
        )
    return rows


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean EVD over the seeds per demonstrator, method and count ("policy" for the LP given
    the expert's policy); the LP's target; per demonstrator, whether each method's mean is at
    or below mce's at every count."""
    evds: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    for r in rows:
        evds[(r["demonstrator"], r["method"], "policy" if r["n"] is None else str(r["n"]))].append(
            r["evd"]
        )
    mean: dict[str, dict[str, dict[str, float]]] = {}
    for (dem, method, n), values in evds.items():
        mean.setdefault(dem, {}).setdefault(method, {})[n] = float(np.mean(values))
    versus_mce = {
        dem: {m: all(v <= ms["mce"][k] for k, v in by.items()) for m, by in ms.items()}
        for dem, ms in mean.items()
        if "mce" in ms
    }
    lp = [r["evd"] for r in rows if r["method"] == "lp-policy"]
    return {
        "mean_evd": mean,
        "lp_policy_max_evd": max(lp) if lp else None,
        "lp_target": LP_TARGET,
        "lp_policy_meets_target": bool(lp) and max(lp) <= LP_TARGET,
        "at_or_below_mce_at_every_count": versus_mce,
        "finite_default": FINITE_DEFAULT,
    }


def table(summary: dict[str, Any]) -> str:
    """The mean EVD per demonstrator and method (rows) and count (columns)."""
    lines = []
    for dem, ms in summary["mean_evd"].items():
        keys = {k for by in ms.values() for k in by}
        counts = sorted(keys, key=lambda k: -1 if k == "policy" else int(k))
        lines.append(f"{dem:<11}" + "".join(f"{k:>9}" for k in counts))
        for m, by in ms.items():
            lines.append(f"  {m:<9}" + "".join(f"{by[k]:9.4f}" for k in counts))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1,2", help="layout (and demonstration) seeds")
    parser.add_argument("--counts", default="8,16,32,64,128", help="numbers of demonstrations")
    parser.add_argument("--demonstrators", default="planner,boltzmann", help="planner,boltzmann")
    parser.add_argument("--methods", default=",".join(FINITE_METHODS), help="lp,mce,maxent")
    parser.add_argument("--out", default=None, help="also write the JSON here")
    args = parser.parse_args(argv)
    try:
        seeds, counts = _ints(args.seeds, "--seeds"), _ints(args.counts, "--counts")
    except argparse.ArgumentTypeError as exc:
        parser.error(str(exc))
    if min(counts) < 1:
        parser.error(f"--counts: every count must be >= 1; got {args.counts!r}")
    methods = [m for m in args.methods.split(",") if m]
    for m in methods:
        if m not in FINITE_METHODS:
            parser.error(f"--methods: unknown method {m!r}; known: {', '.join(FINITE_METHODS)}")
    dems = [d for d in args.demonstrators.split(",") if d]
    for d in dems:
        if d not in ("planner", "boltzmann"):
            parser.error(f"--demonstrators: unknown demonstrator {d!r}; known: planner, boltzmann")
    rows: list[dict[str, Any]] = []
    for seed in seeds:
        task = objectworld(SIZE, COLOURS, OBJECTS, seed=seed)
        optimum = finite_true_value(
            task.mdp, finite_greedy_policy(task.mdp, task.true_reward), task.true_reward
        )
        rows += policy_rows(task, seed, optimum)
        for dem in dems:
            for n in counts:
                rows += demo_rows(task, seed, optimum, dem, n, methods)
                print(f"seed {seed}, {dem}, {n} demonstrations done", file=sys.stderr)
    out = {
        "instances": f"objectworld {SIZE}x{SIZE}, {COLOURS} colours, {OBJECTS} objects",
        "seeds": seeds,
        "counts": counts,
        "evd": "optimum minus the true value of the reward's policy, ties to the lowest action",
        **summarise(rows),
        "rows": rows,
    }
    print(table(out), file=sys.stderr)
    if args.out:
        write_json(args.out, out)
    print(json.dumps(json.loads(to_json(out))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
