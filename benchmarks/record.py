"""Record one run or benchmark as ``benchmarks/results/NAME.json``, for the results page.

Runs the command (after any ``--setup`` commands) from the repository root, finds its JSON
output and writes one record, atomically, with the date, the commit, the machine (CPU model,
cores, memory), the 1-minute load average before and after, the exact commands and their wall
and CPU times:

    python benchmarks/record.py mountaincar -- irlkit run mountaincar
    python benchmarks/record.py bench-values -- python benchmarks/bench_values.py --json
    python benchmarks/record.py mountaincar-demos \\
        --setup "irlkit demos generate mountaincar --expert human --episodes 20 --seed 0 \\
                 --out runs/mc0.npz --overwrite" \\
        -- irlkit run mountaincar --demos runs/mc0.npz

The output is found, in this order: the folder given to the command's ``--out`` (a run folder),
a folder that appeared under ``runs/`` while it ran, or the last line of its standard output
that is a JSON object (a benchmark's ``--json``). A run folder's ``metrics.json`` (or, for a
run of several methods, each ``METHOD/metrics.json``) becomes the record's ``result`` and its
``timings.json`` the record's ``timings``. A command that fails, or whose output is not found,
writes nothing. ``python scripts/results_page.py`` renders the records into ``docs/results.md``
and the README's table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from irlkit._io import write_json

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

#: Environment variables that change a run's speed or numbers, kept in the record when set.
ENV_KEYS = ("IRLKIT_KERNELS", "IRLKIT_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")

__all__ = ["RecordError", "find_output", "machine", "main", "record"]


class RecordError(RuntimeError):
    """The command failed or its output was not found."""


def machine() -> dict[str, Any]:
    """The CPU model, the cores the process may use and the memory of this machine."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory_gb = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                memory_gb = round(int(line.split()[1]) / 1024**2, 1)
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "cpu": model,
        "cores": cores,
        "memory_gb": memory_gb,
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
    }


def _git(*args: str) -> str:
    out = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False)
    return out.stdout.strip()


def _out_flag(argv: list[str]) -> Path | None:
    """The value of ``--out`` (``--out DIR`` or ``--out=DIR``) in ``argv``, if any."""
    for i, word in enumerate(argv):
        if word == "--out" and i + 1 < len(argv):
            return Path(argv[i + 1])
        if word.startswith("--out="):
            return Path(word.split("=", 1)[1])
    return None


def _read_folder(folder: Path) -> tuple[dict[str, Any], dict[str, Any] | None] | None:
    """A run folder's metrics (per method for a run of several) and timings, or None."""
    top = folder / "metrics.json"
    if top.is_file():
        metrics: dict[str, Any] = json.loads(top.read_text())
    else:
        parts = sorted(p for p in folder.glob("*/metrics.json") if p.is_file())
        if not parts:
            return None
        metrics = {p.parent.name: json.loads(p.read_text()) for p in parts}
    timings_file = folder / "timings.json"
    timings = json.loads(timings_file.read_text()) if timings_file.is_file() else None
    return metrics, timings


def find_output(
    argv: list[str], stdout: str, cwd: Path, before: set[str]
) -> tuple[str, dict[str, Any], dict[str, Any] | None]:
    """(where it was found, the result, the timings) of a finished command.

    ``before`` names the folders under ``cwd/runs`` that existed before the command ran.
    """
    out = _out_flag(argv)
    if out is not None and (cwd / out).is_dir():
        found = _read_folder(cwd / out)
        if found is not None:
            return out.as_posix(), *found
    runs = cwd / "runs"
    new = (
        sorted(p for p in runs.iterdir() if p.is_dir() and p.name not in before)
        if runs.is_dir()
        else []
    )
    for folder in reversed(new):
        found = _read_folder(folder)
        if found is not None:
            return folder.relative_to(cwd).as_posix(), *found
    for line in reversed(stdout.splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(obj, dict):
                return "stdout", obj, None
    raise RecordError(
        f"no output found for `{shlex.join(argv)}`: no run folder (--out or a new folder "
        "under runs/) with a metrics.json, and no JSON object on its standard output"
    )


def _run(argv: list[str], cwd: Path) -> tuple[str, float, float]:
    """Run ``argv``; returns (its standard output, wall seconds, CPU seconds of its children)."""
    usage0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(argv, cwd=cwd, stdout=subprocess.PIPE, text=True, check=False)
    except OSError as exc:
        raise RecordError(f"`{shlex.join(argv)}` could not be started: {exc}") from exc
    wall = time.perf_counter() - t0
    usage1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (usage1.ru_utime - usage0.ru_utime) + (usage1.ru_stime - usage0.ru_stime)
    sys.stdout.write(proc.stdout)
    if proc.returncode != 0:
        raise RecordError(f"`{shlex.join(argv)}` exited with status {proc.returncode}")
    return proc.stdout, wall, cpu


def record(
    name: str,
    argv: list[str],
    *,
    setup: tuple[list[str], ...] = (),
    cwd: Path = ROOT,
    results: Path = RESULTS,
) -> Path:
    """Run ``setup`` then ``argv`` in ``cwd`` and write ``results/NAME.json``; returns its path."""
    if not name or "/" in name or name.startswith("."):
        raise RecordError(f"NAME {name!r} must be a plain file name (no '/', no leading '.')")
    if not argv:
        raise RecordError("no command given after '--'")
    load_before = os.getloadavg()[0]
    date = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    setups = []
    for step in setup:
        _, wall, cpu = _run(step, cwd)
        setups.append(
            {
                "command": shlex.join(step),
                "wall_seconds": round(wall, 2),
                "cpu_seconds": round(cpu, 2),
            }
        )
    runs = cwd / "runs"
    before = {p.name for p in runs.iterdir()} if runs.is_dir() else set()
    stdout, wall, cpu = _run(argv, cwd)
    load_after = os.getloadavg()[0]
    source, result, timings = find_output(argv, stdout, cwd, before)
    rec = {
        "name": name,
        "date": date,
        "commit": _git("rev-parse", "--short=12", "HEAD") or None,
        "src_modified": bool(_git("status", "--porcelain", "--", "src")),
        "machine": machine(),
        "load_before": round(load_before, 2),
        "load_after": round(load_after, 2),
        "environment": {k: os.environ[k] for k in ENV_KEYS if k in os.environ},
        "setup": setups,
        "command": shlex.join(argv),
        "wall_seconds": round(wall, 2),
        "cpu_seconds": round(cpu, 2),
        "source": source,
        "result": result,
        "timings": timings,
    }
    return write_json(results / f"{name}.json", rec)


def main(args: list[str] | None = None) -> int:
    """``record.py NAME [--setup CMD]... -- COMMAND...``"""
    args = sys.argv[1:] if args is None else list(args)
    if "--" not in args:
        print("error: usage: record.py NAME [--setup CMD]... -- COMMAND...", file=sys.stderr)
        return 2
    cut = args.index("--")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", help="the record's name: benchmarks/results/NAME.json")
    parser.add_argument("--setup", action="append", default=[], help="a command run first")
    parser.add_argument("--results", type=Path, default=RESULTS, help="folder of the records")
    opts = parser.parse_args(args[:cut])
    try:
        path = record(
            opts.name,
            args[cut + 1 :],
            setup=tuple(shlex.split(s) for s in opts.setup),
            results=opts.results,
        )
    except RecordError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"recorded {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
