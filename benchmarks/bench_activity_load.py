"""Benchmark: loading a year of ActivityWatch events (1,000,000 by default).

Writes a full export with one window bucket (:func:`irlkit.activity.personas.write_window_export`,
30 s events, three apps, timestamps with microseconds as the Python server writes them), then
loads it in a fresh process per method, so that each peak is its own:

- ``stream``: :func:`irlkit.activity.load_export` (ijson stream, chunked columns);
- ``json.load``: the whole document with the standard library, nothing more (a lower bound for
  any loader that holds the document);
- ``json.load+columns``: the steps of the loader before streaming: ``json.load``, a list per
  column, ``datetime.fromisoformat`` per timestamp, sorting the lists by start.

Seconds are wall-clock for the load alone; memory is the growth of the process's peak resident
set (``VmHWM``) over its peak after imports.

    python benchmarks/bench_activity_load.py                 # 1,000,000 events
    python benchmarks/bench_activity_load.py --events 200000 --json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

METHODS = ("stream", "json.load", "json.load+columns")
APPS = [("Code", "model.py - Visual Studio Code"), ("Spotify", "Spotify"), ("Files", "Downloads")]


def peak_rss_mb() -> float:
    """This process's peak resident set (MB). Unlike ``ru_maxrss`` it is not inherited."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def _load(method: str, path: str) -> int:
    if method == "stream":
        from irlkit.activity import load_export

        return sum(b.n_events for b in load_export(path))
    with open(path, encoding="utf-8") as fh:
        obj = json.load(fh)
    events = [ev for b in obj["buckets"].values() for ev in b["events"]]
    if method == "json.load+columns":  # the steps of the loader before streaming
        stamps = [ev["timestamp"] for ev in events]
        durations = [ev["duration"] for ev in events]
        datas = [ev["data"] for ev in events]
        keys = set().union(*datas)
        parsed = [datetime.fromisoformat(v) for v in stamps]
        offsets = [d.utcoffset() for d in parsed]
        start = np.fromiter((d.timestamp() for d in parsed), dtype=np.float64, count=len(parsed))
        off = np.fromiter((o.total_seconds() for o in offsets if o is not None), dtype=np.float64)
        dur = np.array(durations, dtype=np.float64)
        data = {k: [d.get(k, "") for d in datas] for k in ("app", "title") if k in keys}
        order = np.argsort(start, kind="stable")
        idx = order.tolist()
        data = {k: [v[i] for i in idx] for k, v in data.items()}
        start, dur, off = start[order], dur[order], off[order]
        assert start.size == dur.size == off.size == len(data["app"])
    return len(events)


def worker(method: str, path: str) -> dict[str, Any]:
    import irlkit.activity  # noqa: F401  (imports are not part of the load)

    before = peak_rss_mb()
    t = time.perf_counter()
    n = _load(method, path)
    seconds = time.perf_counter() - t
    return {"method": method, "events": n, "seconds": seconds, "peak_mb": peak_rss_mb() - before}


def run(n_events: int, folder: Path, methods: tuple[str, ...]) -> dict[str, Any]:
    import ijson

    from irlkit.activity.personas import write_window_export

    path = folder / "year.json"
    which = np.random.default_rng(0).integers(0, len(APPS), size=n_events)
    t = time.perf_counter()
    write_window_export(path, APPS, which)
    print(
        f"wrote {n_events} events ({path.stat().st_size / 2**20:.0f} MB) in "
        f"{time.perf_counter() - t:.1f} s; ijson backend {ijson.backend}",
        file=sys.stderr,
    )
    rows = []
    for m in methods:
        out = subprocess.run(
            [sys.executable, __file__, "--worker", m, str(path)],
            capture_output=True,
            text=True,
            check=True,
        )
        row = json.loads(out.stdout)
        rows.append(row)
        print(
            f"{m:>18}: {row['seconds']:6.2f} s, peak +{row['peak_mb']:6.0f} MB",
            file=sys.stderr,
            flush=True,
        )
    res: dict[str, Any] = {
        "events": n_events,
        "file_mb": path.stat().st_size / 2**20,
        "ijson_backend": ijson.backend,
        "rows": rows,
    }
    base = next((r for r in rows if r["method"] == "stream"), None)
    if base is not None:
        for r in rows:
            if r is not base:
                res[f"{r['method']}_over_stream_seconds"] = r["seconds"] / base["seconds"]
                res[f"{r['method']}_over_stream_memory"] = r["peak_mb"] / max(base["peak_mb"], 1.0)
    return res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--events", type=int, default=1_000_000, help="events in the export")
    p.add_argument("--methods", default=",".join(METHODS), help="comma-separated methods")
    p.add_argument("--dir", type=Path, default=None, help="folder for the export (default: temp)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--worker", nargs=2, metavar=("METHOD", "PATH"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(*args.worker)))
        return 0
    methods = tuple(m for m in args.methods.split(",") if m)
    unknown = set(methods) - set(METHODS)
    if unknown:
        p.error(f"unknown methods {sorted(unknown)}; choose from {', '.join(METHODS)}")
    if args.dir is not None:
        args.dir.mkdir(parents=True, exist_ok=True)
        out = run(args.events, args.dir, methods)
    else:
        with tempfile.TemporaryDirectory() as d:
            out = run(args.events, Path(d), methods)
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            if k != "rows":
                print(f"{k}: {v:.2f}" if isinstance(v, float) else f"{k}: {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
