"""A year of events (about a million) loads and becomes a timeline: correctness at scale."""

from __future__ import annotations

import json
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

from irlkit.activity.export import load_export
from irlkit.activity.timeline import build_timeline

N_EVENTS = 1_000_000
APPS = [("Code", "model.py - Visual Studio Code"), ("Spotify", "Spotify"), ("Files", "Downloads")]


def write_year(path: Path, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` window events of 30 s back to back (newest first), app cycling randomly."""
    t0 = datetime(2025, 1, 1, tzinfo=UTC)
    which = rng.integers(0, 3, size=n)
    stamps = [(t0 + timedelta(seconds=30 * i)).isoformat() for i in range(n)]
    events = [
        {
            "timestamp": stamps[i],
            "duration": 30.0,
            "data": {"app": APPS[which[i]][0], "title": APPS[which[i]][1]},
        }
        for i in range(n - 1, -1, -1)
    ]
    bucket = {
        "id": "aw-watcher-window_h",
        "type": "currentwindow",
        "client": "c",
        "hostname": "h",
        "created": stamps[0],
        "events": events,
    }
    path.write_text(json.dumps({"buckets": {"aw-watcher-window_h": bucket}}))
    return which


@pytest.mark.slow
def test_a_million_events_load_and_resample(tmp_path: Path) -> None:
    path = tmp_path / "year.json"
    which = write_year(path, N_EVENTS, np.random.default_rng(0))
    t = time.perf_counter()
    (b,) = load_export(path)
    tl = build_timeline([b])
    elapsed = time.perf_counter() - t
    print(f"\nloaded {N_EVENTS} events and built {tl.n_steps} steps in {elapsed:.1f} s")
    assert b.n_events == N_EVENTS
    assert tl.n_steps == N_EVENTS // 2
    # Each minute holds two 30 s events; with a tie the lower group index wins (argmax).
    pairs = which.reshape(-1, 2)
    expect = np.where(pairs[:, 0] == pairs[:, 1], pairs[:, 0], pairs.min(axis=1))
    np.testing.assert_array_equal(tl.group, expect)
    assert tl.n_sessions == 1
