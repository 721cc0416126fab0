"""Does every named task separate rewards? The constant null against the optimum, per task.

For each task of :data:`irlkit.tasks.TASK_NAMES` (or ``--tasks``) this plans the true reward
and the constant null (:func:`irlkit.tasks.separation.constant_policy`: the planner under -1
per step where an episode can end, else the lowest action everywhere, the planner's tie rule
when every policy is optimal), scores both by the true reward from the same ``--starts`` starts
(finite tasks exactly), and prints one JSON table: task, optimum, constant, share lost
(``(optimum - constant) / |optimum|``) and whether it is at least 10%.

Where a continuous task has changed dynamics, the row also says whether they test a reward over
a policy (:func:`irlkit.tasks.separation.transfer`): the truth re-planned there against the
constant there (``changed_share_lost``, at least 10%: ``transfer_separates``) and the clones of
the planner's 20 episodes run there: how far below the re-planned truth they fall
(``clone_below_optimum``, at least 10%: ``clone_falls_short``; only then can a reward
re-planned there beat the clone by a margin) and, for information, the share of their own true
return they lose (``clone_share_lost``: a clone can lose much of its return where the
re-planned truth loses as much, and be no test). ``transfer_tests`` is both targets met.
``--no-transfer`` skips them.

    python scripts/task_separation.py                       # every task, 1,000 starts (minutes)
    python scripts/task_separation.py --tasks gridworld --starts 100 --max-nodes 9

``--max-nodes N`` caps the planner's nodes per dimension (a coarse, quick check; the table's
numbers are measured without it).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

from irlkit.tasks import TASK_NAMES, ContinuousTask, get_task
from irlkit.tasks.separation import CLONE_SEEDS, N_STARTS, separation, transfer

#: The smallest share of the optimum the constant null must lose.
TARGET = 0.10


def _coarse(task: ContinuousTask, max_nodes: int) -> ContinuousTask:
    shape = tuple(min(n, max_nodes) for n in task.planner.grid_shape)
    return replace(task, planner=replace(task.planner, grid_shape=shape))


def _seeds(text: str) -> tuple[int, ...]:
    try:
        seeds = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of integers: {text!r}"
        ) from None
    if not seeds:
        raise argparse.ArgumentTypeError("needs at least one seed")
    return seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASK_NAMES), help="task names")
    parser.add_argument("--starts", type=int, default=N_STARTS, help="starts scored from")
    parser.add_argument("--seed", type=int, default=0, help="seed of the starts")
    parser.add_argument("--max-nodes", type=int, default=None, help="cap nodes per dimension")
    parser.add_argument(
        "--no-transfer", dest="transfer", action="store_false", help="skip the changed dynamics"
    )
    parser.add_argument(
        "--clone-seeds",
        type=_seeds,
        default=CLONE_SEEDS,
        help="seeds of the clones under the changed dynamics (comma-separated; default 0,1,2)",
    )
    args = parser.parse_args(argv)
    if args.starts < 1:
        parser.error(f"--starts must be >= 1; got {args.starts}")
    if args.max_nodes is not None and args.max_nodes < 2:
        parser.error(f"--max-nodes must be >= 2; got {args.max_nodes}")
    try:
        tasks = [get_task(name) for name in args.tasks]
    except ValueError as exc:
        parser.error(f"--tasks: {exc}")
    rows = []
    for task in tasks:
        t0 = time.perf_counter()
        if args.max_nodes is not None and isinstance(task, ContinuousTask):
            task = _coarse(task, args.max_nodes)
        row = separation(task, n_starts=args.starts, seed=args.seed)
        row["separates"] = bool(row["share_lost"] >= TARGET)
        if args.transfer and isinstance(task, ContinuousTask) and task.changed_env is not None:
            moved = transfer(task, args.starts, args.seed, clone_seeds=args.clone_seeds)
            row.update({k: v for k, v in moved.items() if k != "task"})
            row["transfer_separates"] = bool(moved["changed_share_lost"] >= TARGET)
            row["clone_falls_short"] = bool(moved["clone_below_optimum"] >= TARGET)
            row["transfer_tests"] = row["transfer_separates"] and row["clone_falls_short"]
        row["seconds"] = round(time.perf_counter() - t0, 2)
        line = f"{task.name}: {row['share_lost']:.1%} lost"
        if "clone_share_lost" in row:
            line += (
                f"; changed dynamics: {row['changed_share_lost']:.1%} lost, the clone "
                f"{row['clone_below_optimum']:.1%} below the re-planned truth"
            )
        print(line, file=sys.stderr)
        rows.append(row)
    print(json.dumps({"target_share_lost": TARGET, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
