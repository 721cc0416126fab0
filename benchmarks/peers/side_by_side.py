"""irlkit's default method beside imitation 1.0.1's MCE IRL, AIRL and GAIL, on the same
demonstrations, judged by the same judge, in one run (``docs/peers.md``).

    make peers                                   # .peers-venv: imitation 1.0.1, seals, torch
    python benchmarks/peers/side_by_side.py --steps 163840 --seeds 0,1,2 --workers 2 --json

1. writes the bench's demonstrations of every cell (``irlkit bench --save-demos``);
2. runs ``benchmarks/peers/run_peers.py`` on them with the peers' Python (imitation's MCE IRL
   on the finite tasks; AIRL, state-only reward, and GAIL, with PPO for ``--steps`` environment
   steps, on seals' MountainCar and CartPole), in ``--workers`` processes at once;
3. runs the bench's cells of irlkit's default method (:func:`irlkit.bench.methods.default_method`
   of each task) and the peers' cells (``--peers``): the same judge, starts and nulls; the run
   folder (``--out``) is the bench's, with every cell's judgement.

The JSON (``--json``: the last line) holds the bench's rows and, per task, irlkit's default's
mean gap closed against each peer's, and the ratio of their mean fit wall times (the peer's
over irlkit's, measured in this run), with the target (irlkit at or above AIRL's gap closed,
fit at least 10 times faster) checked.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
PEER_PYTHON = ROOT / ".peers-venv" / "bin" / "python"
PEER_SCRIPT = ROOT / "benchmarks" / "peers" / "run_peers.py"
TASKS = ("gridworld", "objectworld", "seals-mountaincar", "seals-cartpole")
#: The target: irlkit's fit at least this many times faster than AIRL's.
SPEEDUP = 10.0


def _config(args: argparse.Namespace, peers: str | None) -> Any:
    from irlkit.bench.config import BenchConfig
    from irlkit.cli._options import split_list

    return BenchConfig(
        tasks=split_list(args.task) or TASKS,
        demonstrators=(args.demonstrator,),
        methods=("mce",),  # a method of both kinds: every task has its cells
        sizes=(args.size,),
        seeds=_seeds(args.seeds),
        n_starts=args.n_starts,
        n_boot=args.n_boot,
        n_random=args.n_random,
        planner_grid=args.planner_grid,
        workers=args.workers,
        peers=peers,
    )


def _seeds(text: str) -> tuple[int, ...]:
    """The demonstration seeds of ``--seeds`` (a comma list); ``ValueError`` naming the bad one."""
    from irlkit.cli._options import split_list

    out = []
    for part in split_list([text]):
        try:
            out.append(int(part))
        except ValueError:
            raise ValueError(f"--seeds: {part!r} is not an integer (in {text!r})") from None
    return tuple(out)


def _cells(config: Any) -> list[Any]:
    """irlkit's default method's cells of each task, and every peer cell."""
    from irlkit.bench.cells import list_cells, load_task
    from irlkit.bench.config import Cell
    from irlkit.bench.methods import default_method
    from irlkit.bench.peers import peer_cells

    base = list_cells(config.__class__(**{**config.__dict__, "peers": None}))
    mine = []
    for c in dict.fromkeys(Cell(c.task, c.demonstrator, c.n_episodes, c.seed, "") for c in base):
        task = load_task(c.task, config.planner_grid)
        mine.append(Cell(c.task, c.demonstrator, c.n_episodes, c.seed, default_method(task)))
    return mine + peer_cells(config, mine, lambda name: load_task(name, config.planner_grid))


def _mean(values: list[float]) -> float | None:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else None


def compare(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per task: irlkit's default's and each peer's mean gap closed, transfer, fit time and
    judging time (the same judge: a peer's reward is planned as irlkit's is)."""
    out = []
    for task in dict.fromkeys(r["task"] for r in results):
        mine = [r for r in results if r["task"] == task and not r["method"].startswith("peer-")]
        row: dict[str, Any] = {"task": task, "irlkit_method": mine[0]["method"] if mine else None}
        for who, cells in [("irlkit", mine)] + [
            (m, [r for r in results if r["task"] == task and r["method"] == m])
            for m in dict.fromkeys(r["method"] for r in results if r["method"].startswith("peer-"))
            if any(r["task"] == task for r in results if r["method"] == m)
        ]:
            ok = [c for c in cells if c["status"] == "ok"]
            row[who] = {
                "gap": _mean([c["judgement"]["scores"]["method"]["gap"]["estimate"] for c in ok]),
                "transfer": _mean(
                    [
                        c["judgement"]["transfer"]["method"]["gap"]["estimate"]
                        for c in ok
                        if c["judgement"]["transfer"]
                    ]
                ),
                "fit_seconds": _mean([c["seconds"]["fit"] for c in ok]),
                # the judging of the cell's reward or policy (planning, rollouts, EPIC, transfer)
                "judge_seconds": _mean([c["seconds"].get("judge") for c in ok]),
                "budget": cells[0].get("peer", {}).get("budget") if cells else None,
                "failed": len(cells) - len(ok),
            }
        me = row["irlkit"]
        for key in [k for k in row if k.startswith("peer-")]:
            p = row[key]
            if p["fit_seconds"] and me["fit_seconds"]:
                p["fit_ratio"] = p["fit_seconds"] / me["fit_seconds"]
        airl = row.get("peer-imitation-airl")
        if airl is not None:
            row["at_or_above_airl"] = bool(
                me["gap"] is not None and (airl["gap"] is None or me["gap"] >= airl["gap"])
            )
            row["faster_10x"] = bool(airl.get("fit_ratio", 0.0) >= SPEEDUP)
        out.append(row)
    return out


def _parser() -> argparse.ArgumentParser:
    from irlkit.bench.config import BenchConfig

    seeds = ",".join(str(s) for s in BenchConfig.__dataclass_fields__["seeds"].default)
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--task",
        action="append",
        help=f"tasks, comma lists or repeated (default: {','.join(TASKS)})",
    )
    parser.add_argument("--demonstrator", default="planner")
    parser.add_argument("--size", type=int, default=20, help="demonstrated episodes")
    parser.add_argument(
        "--seeds", default=seeds, help=f"demonstration seeds, comma list (the bench's: {seeds})"
    )
    parser.add_argument("--steps", type=int, default=163_840, help="AIRL's and GAIL's env steps")
    parser.add_argument("--n-starts", type=int, default=1000)
    parser.add_argument("--n-boot", type=int, default=1000)
    parser.add_argument("--n-random", type=int, default=5)
    parser.add_argument("--planner-grid", type=int, default=None)
    parser.add_argument(
        "--workers", type=int, default=1, help="processes running the bench's cells (as bench's)"
    )
    parser.add_argument("--folder", type=Path, default=ROOT / "runs" / "peers-demos")
    parser.add_argument("--bench-out", type=Path, default=None, help="the bench's run folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object last")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    from irlkit.bench.cells import load_task

    try:
        first = _config(args, None)
        for name in first.tasks:
            load_task(name, first.planner_grid)
    except ValueError as exc:  # a seed that is not an integer, a task unknown or named twice
        parser.error(str(exc))
    if not PEER_PYTHON.exists():
        parser.error(f"{PEER_PYTHON}: no peers' environment; make it with `make peers`")
    from irlkit.bench.peer_demos import save_demonstrations

    _clear(args.folder)
    t0 = time.perf_counter()
    folders = save_demonstrations(first, args.folder)
    t1 = time.perf_counter()
    peers_out = run_peers(args.folder, args.steps, min(args.workers, len(folders)))
    t2 = time.perf_counter()
    config = _config(args, str(args.folder))
    result = _bench(config, _cells(config), args.bench_out)
    t3 = time.perf_counter()
    summary = {
        "command": " ".join(sys.argv),
        "steps": args.steps,
        "seeds": config.seeds,
        "demonstrator": args.demonstrator,
        "n_episodes": args.size,
        "versions": peers_out["versions"],
        "peer_files": peers_out["written"],
        "peer_cpu_note": "torch and BLAS on one thread",
        "comparison": compare(result["cells"]),
        "rows": result["rows"],
        "n_cells": len(result["cells"]),
        "n_failed": sum(1 for c in result["cells"] if c["status"] != "ok"),
        "seconds": {
            "save_demos": t1 - t0,
            "peers": t2 - t1,
            "bench": t3 - t2,
            "folders": len(folders),
        },
    }
    cmp_ = summary["comparison"]
    summary["targets"] = {
        "at_or_above_airl": all(r.get("at_or_above_airl", True) for r in cmp_),
        "faster_10x": all(r.get("faster_10x", True) for r in cmp_),
    }
    if args.json:
        print(json.dumps(summary, default=float))
    else:
        for r in cmp_:
            print(json.dumps(r, default=float))
    return 0


def run_peers(folder: Path, steps: int, n: int = 1) -> dict[str, Any]:
    """``benchmarks/peers/run_peers.py`` on ``folder`` in ``n`` processes at once (each every
    ``n``-th folder, ``--shard``; torch and BLAS one thread each), their outputs merged: the
    files written and the versions. ``SystemExit`` naming the shard that failed."""
    import tempfile

    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [str(PEER_PYTHON), str(PEER_SCRIPT), str(folder), "--steps", str(steps)]
    n = max(1, int(n))
    with tempfile.TemporaryDirectory(prefix="peers-out-") as tmp:
        logs = [(Path(tmp) / f"{k}.out", Path(tmp) / f"{k}.err") for k in range(n)]
        procs = []
        for k, (out, err) in enumerate(logs):
            with open(out, "w") as fo, open(err, "w") as fe:  # the child keeps its own handles
                shard = [*cmd, "--shard", f"{k}/{n}"]
                procs.append(subprocess.Popen(shard, env=env, stdout=fo, stderr=fe, text=True))
        codes = [p.wait() for p in procs]
        merged: dict[str, Any] = {"written": [], "versions": None}
        for k, ((out, err), code) in enumerate(zip(logs, codes, strict=True)):
            if code != 0:
                sys.stderr.write(err.read_text()[-4000:])
                raise SystemExit(f"error: the peers' script failed (shard {k}/{n}, exit {code})")
            last = json.loads(out.read_text().strip().splitlines()[-1])
            merged["written"] += last["written"]
            merged["versions"] = merged["versions"] or last["versions"]
    return merged


def _clear(folder: Path) -> None:
    """Remove a demonstrations folder of an earlier run (its peers' files would be judged
    again); refuse one that holds anything else."""
    if not folder.exists():
        return
    keys = list(folder.iterdir())
    if not all((k / "cell.json").is_file() for k in keys):
        raise SystemExit(f"error: {folder} holds files that are not peers' cells; not replaced")
    shutil.rmtree(folder)


def _bench(config: Any, cells: list[Any], out: Path | None) -> dict[str, Any]:
    """Run ``cells`` as the bench does (its run folder at ``out``, if given)."""
    from irlkit._io import atomic_write_text
    from irlkit._run_folder import run_folder, write_metrics
    from irlkit.bench.cells import task_facts
    from irlkit.bench.report import cell_summary, report_lines, summary_rows
    from irlkit.bench.runner import run_cells

    results = run_cells(config, cells, progress=False)
    tasks = {name: task_facts(config, name) for name in config.tasks}
    rows = summary_rows([cell_summary(c) for c in results], tasks)
    if out is not None:
        with run_folder(
            out, config, experiment="bench", metrics={"tasks": tasks, "rows": rows}
        ) as tmp:
            for c in results:
                (tmp / "cells" / c["cell"]).mkdir(parents=True)
                write_metrics(tmp / "cells" / c["cell"], c)
            lines = report_lines("irlkit beside imitation 1.0.1", tasks, rows, " ".join(sys.argv))
            atomic_write_text(tmp / "report.md", "\n".join(lines))
    return {"cells": results, "rows": rows}


if __name__ == "__main__":
    sys.exit(main())
