"""The timeline on real-shaped data: phones (package names, no AFK, screen and unlock buckets),
time matching no rule kept apart from a real Other rule, and spans that stay small."""

from __future__ import annotations

import numpy as np

from irlkit.activity.buckets import Bucket
from irlkit.activity.localtime import LocalClock
from irlkit.activity.timeline import _touched_cells, build_timeline

T0 = 1_740_996_000.0  # 2025-03-03T10:00:00Z
UTC = LocalClock("UTC")


def bucket(btype: str, rows: list[tuple[float, float, dict[str, str]]], bid: str) -> Bucket:
    keys = sorted({k for _, _, d in rows for k in d})
    return Bucket(
        bid,
        btype,
        "phone",
        np.array([T0 + r[0] for r in rows]),
        np.array([r[1] for r in rows], dtype=np.float64),
        np.zeros(len(rows)),
        {k: [d.get(k, "") for _, _, d in rows] for k in keys},
    )


def app(label: str, package: str) -> dict[str, str]:
    return {"app": label, "package": package, "classname": "x"}


def test_phone_packages_no_afk_and_unlocks() -> None:
    win = bucket(
        "currentwindow",
        [
            (0, 300, app("Éditeur", "com.google.android.apps.docs")),  # Work (package name)
            (300, 120, app("Vidéos", "com.google.android.youtube")),  # Entertainment
            (600, 180, app("Vidéos", "com.google.android.youtube")),  # after 3 locked minutes
        ],
        "aw-watcher-android-test",
    )
    tl = build_timeline([win], clock=UTC)
    assert tl.activity_source == "foreground" and tl.all_foreground_active
    assert tl.group.tolist() == [0] * 5 + [1] * 2 + [1] * 3
    assert tl.n_sessions == 1 and tl.n_unlocks == 0  # a 3-minute gap joins the stretch
    unlock = bucket("os.lockscreen.unlocks", [(600, 0, {})], "aw-watcher-android-unlock")
    tl = build_timeline([win, unlock], clock=UTC)
    assert tl.n_unlocks == 1
    assert tl.session.tolist() == [0] * 7 + [1] * 3  # the unlock after a gap starts a session


def test_screen_state_bucket_marks_the_phone_away() -> None:
    win = bucket("currentwindow", [(0, 600, app("Chat", "com.whatsapp"))], "w")
    screen = bucket(
        "os.screen.state",
        [
            (0, 240, {"screen": "interactive", "keyguard": "hidden"}),
            (240, 120, {"screen": "non-interactive", "keyguard": "shown"}),
            (360, 240, {"screen": "interactive", "keyguard": "hidden"}),
        ],
        "aw-watcher-android-screen",
    )
    tl = build_timeline([win, screen], clock=UTC)
    assert tl.activity_source == "screen" and not tl.all_foreground_active
    assert tl.n_steps == 8  # minutes 4 and 5 are away
    assert tl.group.tolist() == [2] * 8  # messaging: a rule of Other


def test_uncategorised_time_apart_from_a_real_other_rule() -> None:
    win = bucket(
        "currentwindow",
        [
            (0, 120, {"app": "Code", "title": "a.py"}),  # Work
            (120, 180, {"app": "Nautilus", "title": "Downloads"}),  # Other/System: a rule
            (300, 240, {"app": "Frobnicator", "title": "?"}),  # no rule at all
        ],
        "w",
    )
    tl = build_timeline([win], clock=UTC)
    assert tl.group.tolist() == [0] * 2 + [2] * 7
    assert tl.minutes_uncategorised == 4.0
    assert tl.minutes_other_rule == 3.0


def test_a_stray_old_event_does_not_stretch_the_timeline() -> None:
    old = 700_000_000.0 - T0  # 1992, inside the sane window
    win = bucket(
        "currentwindow",
        [(old, 60, {"app": "Code", "title": "a"}), (0, 120, {"app": "Code", "title": "b"})],
        "w",
    )
    tl = build_timeline([win], clock=UTC)
    assert tl.n_steps == 3 and tl.n_sessions == 2
    cells = _touched_cells(np.array([0.0, 1e9]), np.array([60.0, 1e9 + 61.0]), 60.0)
    assert cells.tolist() == [0, 16_666_666, 16_666_667]
