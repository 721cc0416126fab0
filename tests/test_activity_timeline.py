"""Tests of irlkit.activity.timeline and irlkit.activity.model on hand-made events."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irlkit.activity import timeline
from irlkit.activity.categories import GroupMap, categorize, parse_rules
from irlkit.activity.export import Bucket
from irlkit.activity.localtime import LocalClock
from irlkit.activity.model import (
    ActivitySpace,
    build_mdp,
    estimate_policy,
    observe,
    stretch_lengths,
    transition_counts_of,
)
from irlkit.activity.timeline import _event_groups, build_timeline, interval_coverage

T0 = 1_740_996_000.0  # 2025-03-03T10:00:00Z
RULES = parse_rules(
    {
        "categories": [
            {"name": ["Work"], "rule": {"type": "regex", "regex": "Code|github"}},
            {"name": ["Entertainment"], "rule": {"type": "regex", "regex": "youtube|Spotify"}},
        ]
    }
)


def bucket(btype: str, rows: list[tuple[float, float, dict[str, str]]], bid: str = "b") -> Bucket:
    keys = sorted({k for _, _, d in rows for k in d})
    return Bucket(
        bid,
        btype,
        "h",
        np.array([T0 + r[0] for r in rows]),
        np.array([r[1] for r in rows], dtype=float),
        np.zeros(len(rows)),
        {k: [d.get(k, "") for _, _, d in rows] for k in keys},
    )


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0, 100), st.floats(0, 30)), min_size=0, max_size=20),
    st.floats(1, 20),
)
def test_interval_coverage_matches_brute_force(iv: list[tuple[float, float]], width: float) -> None:
    s = np.array([a for a, _ in iv])
    e = np.array([a + d for a, d in iv])
    edges = np.arange(0, 140, width)
    got = interval_coverage(s, e, edges)
    want = np.array(
        [
            sum(max(0.0, min(b, ee) - max(a, ss)) for ss, ee in zip(s, e, strict=True))
            for a, b in itertools.pairwise(edges)
        ]
    )
    np.testing.assert_allclose(got, want, atol=1e-6)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from(["Code", "Spotify", "Files", ""]), st.sampled_from(["a", "b"])),
        min_size=1,
        max_size=40,
    ),
    st.booleans(),
)
def test_groups_per_distinct_strings_equal_groups_per_event(
    rows: list[tuple[str, str]], titles: bool
) -> None:
    apps = [a for a, _ in rows]
    data = {"app": apps, "title": [t for _, t in rows]} if titles else {"app": apps}
    b = bucket(
        "currentwindow", [(i, 1, {k: v[i] for k, v in data.items()}) for i in range(len(rows))]
    )
    gmap = GroupMap.from_mapping()
    per_event = gmap.assign(categorize(RULES, list(zip(*data.values(), strict=True))))
    np.testing.assert_array_equal(_event_groups(b, ("app", "title"), RULES, gmap), per_event)
    # Combined codes are renumbered before a product could pass the limit (2**62 normally).
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(timeline, "_COMBINED_CODES_LIMIT", 3)
        np.testing.assert_array_equal(_event_groups(b, ("app", "title"), RULES, gmap), per_event)


def test_web_inside_browser_afk_removed_and_sessions() -> None:
    win = bucket(
        "currentwindow",
        [
            (0, 180, {"app": "Code", "title": "a.py"}),  # minutes 0-2 work
            (180, 120, {"app": "Firefox", "title": "a page"}),  # minutes 3-4 browser
            (300, 120, {"app": "Spotify", "title": "x"}),  # minutes 5-6 entertainment
            (2400, 120, {"app": "Code", "title": "b.py"}),  # after a 33-minute gap
        ],
        "w",
    )
    web = bucket(
        "web.tab.current",
        [
            (180, 60, {"url": "https://www.youtube.com/watch", "title": "v"}),
            (240, 60, {"url": "https://github.com/x", "title": "pr"}),
            (900, 60, {"url": "https://www.youtube.com/", "title": "outside any browser window"}),
        ],
        "web",
    )
    afk = bucket(
        "afkstatus", [(360, 60, {"status": "afk"}), (0, 360, {"status": "not-afk"})], "afk"
    )
    tl = build_timeline(
        [win, web, afk], rules=RULES, groups=GroupMap.from_mapping(), clock=LocalClock("UTC")
    )
    # minute 6 is AFK; the web event at 900 s has no browser window and adds nothing.
    assert tl.group.tolist() == [0, 0, 0, 1, 0, 1, 0, 0]
    assert tl.session.tolist() == [0, 0, 0, 0, 0, 0, 1, 1]
    np.testing.assert_array_equal(tl.t[:3], T0 + np.array([0, 60, 120]))
    assert tl.hour.tolist()[0] == 10
    tl_local = build_timeline([win], rules=RULES, utc_offset_hours=-5)
    assert tl_local.hour[0] == 5


def test_stretch_lengths_and_observed_steps() -> None:
    g = np.array([0, 0, 0, 1, 1, 0, 0, 0])
    sess = np.array([0, 0, 0, 0, 0, 0, 1, 1])
    assert stretch_lengths(g, sess).tolist() == [0, 1, 2, 0, 1, 0, 0, 1]


def test_space_transitions_are_the_stretch_dynamics() -> None:
    sp = ActivitySpace(("W", "E"), edges=(0.0, 2.0))
    P = sp.transitions()
    assert sp.n_states == 6 and sp.cap == 2
    s = lambda g, m: int(sp.state_index(np.array(g), np.array(m), np.array(0)))  # noqa: E731
    assert P[0, s(0, 0), s(0, 1)] == 1.0  # stay: one more minute
    assert P[0, s(0, 2), s(0, 2)] == 1.0  # capped
    assert P[1, s(0, 1), s(1, 0)] == 1.0  # switch: fresh stretch
    assert sp.reward_state_of().tolist() == [0, 0, 1, 2, 2, 3]
    assert sp.reward_state_names() == ["W 0-2 min", "W 2+ min", "E 0-2 min", "E 2+ min"]
    sp4 = ActivitySpace(("W", "E"), edges=(0.0, 2.0), hour_blocks=4)
    P4 = sp4.transitions(np.array([0.1, 0.2, 0.3, 0.4]))
    np.testing.assert_allclose(P4.sum(axis=2), 1.0)


def test_observe_counts_and_policy_estimate() -> None:
    win = bucket(
        "currentwindow",
        [
            (0, 180, {"app": "Code", "title": "a"}),
            (180, 120, {"app": "Spotify", "title": "b"}),
            (300, 60, {"app": "Code", "title": "c"}),
        ],
    )
    tl = build_timeline([win], rules=RULES, groups=GroupMap.from_mapping())
    sp = ActivitySpace(tl.groups, edges=(0.0, 2.0))
    data = observe(tl, sp)
    # steps: W0 W1 W2 E0 E1 W0 -> 5 transitions, actions = next group
    assert data.actions.tolist() == [0, 0, 1, 1, 0]
    N = transition_counts_of(data)
    assert N.sum() == 5
    pi = estimate_policy(N.sum(axis=2))
    W0 = int(sp.state_index(np.array(0), np.array(0), np.array(0)))
    np.testing.assert_allclose(pi[W0], [1.5 / 2.5, 0.5 / 2.5, 0.5 / 2.5])
    mdp = build_mdp(data, 0.9)
    assert mdp.n_states == sp.n_states and mdp.initial is not None
    assert mdp.initial[W0] > mdp.initial.min()
