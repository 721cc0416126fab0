"""Benchmark: the wall-clock time of the ``--demos`` default's fit on Acrobot demonstrations.

By default the demonstrations are those of ``irlkit demos generate acrobot --expert human
--episodes 20 --seed 0`` (:func:`irlkit.experts.human_trajectories`, seeded), fitted on the
grid model and the basis ``irlkit run acrobot --demos`` gives the default method
(:data:`irlkit.experiments.demos.DEFAULT_METHOD`; ``mce`` on 9^4 nodes, ``mlirl`` on at most
:data:`~irlkit.experiments.demos.MLIRL_MAX_GRID`). ``--task acrobot-swingup`` takes the task's
demonstrations instead (:func:`irlkit.tasks.demonstrate`, which plans the truth on the task's
21^4 planner first: minutes) and its basis. Only the fit is timed (``time.perf_counter``;
the demonstrations and the grid model are built before the clock starts). The issue's target
is under 30 s on two cores.

    python benchmarks/bench_default_fit.py                    # human-readable
    python benchmarks/bench_default_fit.py --method mlirl     # another method
    python benchmarks/bench_default_fit.py --progress         # with the fit's progress bar
    python benchmarks/bench_default_fit.py --json             # one JSON object
    python benchmarks/bench_default_fit.py --method mlirl --grid 9   # on another grid
    python benchmarks/bench_default_fit.py --method mlirl --reference  # and the old path

``--reference`` (``mlirl``) fits a second time within
:func:`irlkit.irl.likelihood.cross_validation.reference_computations`, the straightforward
computations the fast paths replace (one cold logit fit per fold and prior, with BLAS's own
threads; SciPy's BiCGSTAB one basis function after another), times it the same way, and
reports the ratio and how far the two answers are apart (the largest difference of ``alpha``
relative to its largest entry, and whether the selected iteration, prior and lag agree).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

from irlkit.data import Demonstrations
from irlkit.envs import make
from irlkit.experiments.demos import (
    DEFAULT_METHOD,
    MLIRL_MAX_GRID,
    DemoRunConfig,
    FitInputs,
    fit_method,
    task_features,
    task_model,
)


def _inputs(args: argparse.Namespace, method: str) -> FitInputs:
    """The demonstrations, basis and grid model of the fit (untimed)."""
    if args.task is None:
        from irlkit.experts import human_trajectories

        env = make(args.env)
        trajs, meta = human_trajectories(env, args.episodes, seed=args.seed)
        demos: Any = Demonstrations(trajs, env_id=env.gym_id, metadata=meta)
        cfg = DemoRunConfig(env=args.env, demos="-").resolved()
        assert cfg.planner_grid is not None and cfg.mce_grid is not None
        n = cfg.mce_grid if method == "mce" else cfg.planner_grid
        if method == "mlirl":
            n = min(n, MLIRL_MAX_GRID.get(args.env, n))
        n = args.grid or n
        features = task_features(env, cfg.n_cells)
        return FitInputs(
            env, demos, features, None, model=task_model(env, n), progress=args.progress
        )
    from irlkit.bench.methods import method_model, planner_of
    from irlkit.tasks import ContinuousTask, demonstrate, get_task

    task = get_task(args.task)
    if not isinstance(task, ContinuousTask):
        raise SystemExit(f"--task {args.task!r}: a continuous task is needed")
    demos = demonstrate(task, "human", args.episodes, seed=args.seed)
    plans = planner_of(task, args.seed)
    model = method_model(task, method, plans, args.seed)
    return FitInputs(task.env, demos, task.features, plans, model=model, progress=args.progress)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="acrobot", choices=sorted(DEFAULT_METHOD))
    ap.add_argument("--task", default=None, help="a task's demonstrations instead (slow)")
    ap.add_argument("--method", default=None, help="default: the env's --demos default")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--progress", action="store_true", help="the fit's progress bar")
    ap.add_argument(
        "--grid",
        type=int,
        default=None,
        help="nodes per dimension of the fit's grid, without --task (default: the run's)",
    )
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--reference", action="store_true", help="also time the straightforward path (mlirl)"
    )
    args = ap.parse_args()
    method = args.method or DEFAULT_METHOD[args.env]
    if args.reference and method != "mlirl":
        raise SystemExit(f"--reference: only mlirl has a reference path; got --method {method}")
    inputs = _inputs(args, method)
    start = time.perf_counter()
    fitted = fit_method(method, inputs)
    seconds = time.perf_counter() - start
    shape = list(inputs.grid_model.grid.shape)
    row = {
        "source": args.task or f"irlkit demos generate {args.env} --expert human",
        "method": method,
        "episodes": args.episodes,
        "seed": args.seed,
        "grid": shape,
        "fit_seconds": round(seconds, 2),
        "load_average": round(os.getloadavg()[0], 2),
        "cpus": os.cpu_count(),
        "converged": fitted.info.get("converged"),
        # mlirl's: the iterates fitted (over every run) and the kept one's precision and lag
        **{k: fitted.info[k] for k in ("iterations", "l2", "lag") if k in fitted.info},
    }
    if args.reference:
        row.update(_reference(inputs, fitted, seconds))
    if args.json:
        print(json.dumps(row))
        return
    print(
        f"{method} from {args.episodes} episodes ({row['source']}, seed {args.seed}), grid "
        f"{'x'.join(map(str, shape))}: fit {seconds:.1f} s "
        f"(load average {row['load_average']}, {row['cpus']} CPUs)"
    )
    if args.reference:
        print(
            f"reference path: fit {row['reference_seconds']:.1f} s, {row['speedup']:.1f} times "
            f"slower; alpha apart by {row['alpha_rel_diff']:.1e} of its largest entry; the "
            f"same selected iterate, l2 and lag: {row['same_selection']}"
        )


def _reference(inputs: FitInputs, fitted: Any, seconds: float) -> dict[str, Any]:
    """The reference fit's time, the ratio, and how far its answer is from ``fitted``'s."""
    import numpy as np

    from irlkit.irl.likelihood.cross_validation import reference_computations

    start = time.perf_counter()
    with reference_computations():
        ref = fit_method("mlirl", inputs)
    ref_seconds = time.perf_counter() - start
    a, b = np.asarray(fitted.reward.alpha), np.asarray(ref.reward.alpha)
    keys = ("selected_iteration", "l2", "lag")
    return {
        "reference_seconds": round(ref_seconds, 2),
        "speedup": round(ref_seconds / seconds, 2),
        "alpha_rel_diff": float(np.max(np.abs(a - b)) / max(1e-300, float(np.max(np.abs(b))))),
        "same_selection": all(fitted.info[k] == ref.info[k] for k in keys),
        "selection": {k: fitted.info[k] for k in keys},
        "reference_selection": {k: ref.info[k] for k in keys},
    }


if __name__ == "__main__":
    main()
