"""A year of events (about a million) loads in bounded memory and becomes a timeline."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from irlkit.activity.export import load_export
from irlkit.activity.personas import write_window_export
from irlkit.activity.timeline import build_timeline

N_EVENTS = 1_000_000
APPS = [("Code", "model.py - Visual Studio Code"), ("Spotify", "Spotify"), ("Files", "Downloads")]

# Peak memory of loading, measured in a fresh process as the growth of its peak RSS (VmHWM; not
# ru_maxrss, which a child inherits from its parent on Linux) over the peak after imports.
# Streaming a million events needs the numeric columns (start, duration, offset: 24 MB), int32
# codes (8 MB), their sorted copies and one chunk: about 95 MB measured (see
# benchmarks/bench_activity_load.py). Holding the document, as json.load does, grows it by
# ~720 MB for this 120 MB file, and the loader before streaming peaked higher still. 300 MB
# leaves room for allocator slack and still fails for anything keeping events as Python objects.
MAX_LOAD_MB = 300.0

_MEASURE = """
import json, sys
from irlkit.activity.export import load_export

def peak_mb():
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmHWM")) / 1024

before = peak_mb()
buckets = load_export(sys.argv[1])
print(json.dumps({"n": sum(b.n_events for b in buckets), "mb": peak_mb() - before}))
"""


@pytest.mark.slow
def test_a_million_events_load_and_resample(tmp_path: Path) -> None:
    path = tmp_path / "year.json"
    which = np.random.default_rng(0).integers(0, len(APPS), size=N_EVENTS)
    write_window_export(path, APPS, which)
    t = time.perf_counter()
    (b,) = load_export(path)
    tl = build_timeline([b])
    elapsed = time.perf_counter() - t
    print(f"\nloaded {N_EVENTS} events and built {tl.n_steps} steps in {elapsed:.1f} s")
    assert b.n_events == N_EVENTS
    np.testing.assert_array_equal(np.diff(b.start), 30.0)
    for key, pos in (("app", 0), ("title", 1)):
        col = b.data[key]
        assert len(col.values) == len(APPS) + 1  # each string once, and ""
        names = np.array([a[pos] for a in APPS])
        np.testing.assert_array_equal(np.asarray(col.values)[col.codes], names[which])
    assert tl.n_steps == N_EVENTS // 2
    # Each minute holds two 30 s events; with a tie the lower group index wins (argmax).
    pairs = which.reshape(-1, 2)
    expect = np.where(pairs[:, 0] == pairs[:, 1], pairs[:, 0], pairs.min(axis=1))
    np.testing.assert_array_equal(tl.group, expect)
    assert tl.n_sessions == 1


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
def test_a_million_events_load_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "year.json"
    write_window_export(path, APPS, np.random.default_rng(1).integers(0, 3, size=N_EVENTS))
    out = subprocess.run(
        [sys.executable, "-c", _MEASURE, str(path)], capture_output=True, text=True, check=True
    )
    got = json.loads(out.stdout)
    print(f"\nloading {got['n']} events grew the peak RSS by {got['mb']:.0f} MB")
    assert got["n"] == N_EVENTS
    assert got["mb"] < MAX_LOAD_MB
