"""Synthetic personas: people with a known reward on the activity MDP, and the ActivityWatch
exports their minute-by-minute choices generate.

What "true reward" means. A persona has a reward ``theta`` (nats per minute) on the reward states
``(group, stretch bucket)`` of :class:`~irlkit.activity.model.ActivitySpace` with groups Work,
Entertainment, Other, one-minute steps and the default buckets 0-5, 5-15, 15-30, 30-60, 60+. At
every minute of a session it picks the group of the next minute from the discounted
maximum-causal-entropy (soft-optimal) policy of that reward in the activity MDP, whose dynamics
(stretch length + 1 on staying, 0 on switching) are the MDP's own. Sessions begin at set hours
(with jitter) and end at set lengths; events are written so that the default category rules map
every minute back to the persona's group. The first bucket of every group carries a settling-in
cost (a negative reward), which is what makes stretches last. So the analysis' model contains the
persona exactly, and recovery is well posed up to the invariance a state reward keeps: adding a
constant to every reward state (compare after centring). The analysis must use the persona's
discount (0.95).

A persona may also live in a space with the previous-stretch component (``break_edges``, see
:mod:`irlkit.activity.model`): its reward then depends on how long the stretch before lasted (for
Work, the break before it), the simulation tracks that bucket exactly as the MDP does (a session
starts after a long break), and the analysis must use the same ``--break-edges`` to compare.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit._io import atomic_path
from irlkit.activity.export import CHUNK_EVENTS, events_to_json
from irlkit.activity.model import ActivitySpace
from irlkit.irl.maxent import mce_soft_vi

__all__ = [
    "BREAK_PERSONA_EDGES",
    "CATALOG",
    "GROUPS",
    "PERSONAS",
    "PERSONA_GAMMA",
    "SESSION_GAP_MINUTES",
    "SIMULATION_MARKER",
    "Persona",
    "check_simulation",
    "get_persona",
    "has_simulation_marker",
    "persona_table",
    "simulate_export",
    "simulate_groups",
    "simulation_bytes",
    "write_window_export",
]


GROUPS = ("Work", "Entertainment", "Other")
PERSONA_GAMMA = 0.95
#: The previous-stretch buckets of the ``needs-real-breaks`` persona (minutes).
BREAK_PERSONA_EDGES = (0.0, 5.0, 10.0, 20.0)
#: The analysis' default session gap (minutes): a day's sessions are simulated at least this far
#: apart (a session ends early if needed), or the timeline would join them into one session and
#: read the next session's fresh start as the previous stretch going on.
SESSION_GAP_MINUTES = 15.0


@dataclass(frozen=True)
class Persona:
    """A synthetic person.

    Attributes:
        name: short id used by ``irlkit activity simulate --persona``.
        description: one line, plain language.
        reward: per group (Work, Entertainment, Other) the reward of its reward states in the
            space's order: the 5 stretch buckets; with ``space.break_edges`` the first bucket is
            split by previous-stretch bucket (``P + 4`` values, the first ``P`` the 0-5 minutes
            after a previous stretch in each break bucket).
        start: probability of each group at the start of a session.
        sessions: (start hour, length in hours) of each daily session, local time.
        jitter_minutes: uniform jitter of session starts and lengths (+-).
        utc_offset_hours: the zone of the exported timestamps.
        gamma: discount per minute of the persona's planning.
        space: the activity space the persona lives in (default: the analysis' default).
    """

    name: str
    description: str
    reward: dict[str, tuple[float, ...]]
    start: tuple[float, float, float] = (0.7, 0.2, 0.1)
    sessions: tuple[tuple[float, float], ...] = ((9.0, 3.5), (13.5, 4.0))
    jitter_minutes: float = 20.0
    utc_offset_hours: float = 1.0
    gamma: float = PERSONA_GAMMA
    space: ActivitySpace = field(default_factory=lambda: ActivitySpace(GROUPS))

    def __post_init__(self) -> None:
        if tuple(self.space.groups) != GROUPS or self.space.hour_blocks != 1:
            raise ValueError(
                f"persona {self.name!r}: the space must have the groups {GROUPS} and no hours"
            )
        if set(self.reward) != set(GROUPS):
            raise ValueError(f"persona {self.name!r}: reward needs the groups {GROUPS}")
        per = self.space.n_reward_states // len(GROUPS)
        for g in GROUPS:
            if len(self.reward[g]) != per:
                raise ValueError(
                    f"persona {self.name!r}: {g} has {len(self.reward[g])} rewards; its space "
                    f"has {per} reward states per group"
                )

    def theta(self) -> FloatArray:
        """``(R,)`` the true reward on the reward states, ordered as the space's."""
        return np.concatenate([np.asarray(self.reward[g], dtype=np.float64) for g in GROUPS])

    def policy(self) -> FloatArray:
        """``(S, 3)`` the persona's soft-optimal policy in the activity MDP."""
        r = self.space.features() @ self.theta()
        return mce_soft_vi(self.space.transitions(), r, self.gamma).pi


PERSONAS: dict[str, Persona] = {
    p.name: p
    for p in (
        Persona(
            "fading-focus",
            "works well for 15-45 minutes, then focus fades; a 5-15 minute entertainment break "
            "restores it",
            {
                "Work": (-1.0, 1.0, 1.3, 0.6, -0.8),
                "Entertainment": (-1.0, 1.6, -0.4, -1.5, -2.0),
                "Other": (-1.5, 0.1, -1.0, -1.6, -2.1),
            },
        ),
        Persona(
            "deep-worker",
            "warms up slowly and grows into long stretches of work; breaks are short",
            {
                "Work": (-1.2, 0.3, 1.0, 1.6, 0.0),
                "Entertainment": (-1.2, 1.25, -0.6, -1.6, -2.2),
                "Other": (-1.6, 0.1, -1.1, -1.7, -2.3),
            },
            start=(0.8, 0.1, 0.1),
        ),
        Persona(
            "distractible",
            "enjoys entertainment and drifts back to it; work pays off only in short bursts",
            {
                "Work": (-0.6, 1.1, 0.5, -0.3, -1.0),
                "Entertainment": (-0.6, 1.3, 0.4, -0.6, -1.5),
                "Other": (-1.2, 0.2, -0.8, -1.4, -2.0),
            },
            start=(0.5, 0.4, 0.1),
            sessions=((10.0, 3.0), (14.0, 3.5), (20.0, 2.0)),
            utc_offset_hours=-5.0,
        ),
        Persona(
            "needs-real-breaks",
            "work fades after about half an hour; after a break shorter than 10 minutes the "
            "first minutes of work are worth much less (analyse with --break-edges 0,5,10,20)",
            {
                # first bucket by previous stretch 0-5, 5-10, 10-20, 20+ min; then 5-15 ... 60+
                "Work": (-2.0, -1.2, -0.5, -0.5, 1.2, 1.3, 0.4, -0.8),
                "Entertainment": (-0.7, -0.6, -0.4, -0.2, 0.4, -0.6, -1.5, -2.0),
                "Other": (-1.5, -1.5, -1.5, -1.5, 0.1, -1.0, -1.6, -2.1),
            },
            space=ActivitySpace(GROUPS, break_edges=BREAK_PERSONA_EDGES),
        ),
    )
}


def get_persona(name: str) -> Persona:
    """The shipped persona called ``name``."""
    try:
        return PERSONAS[name]
    except KeyError:
        raise ValueError(f"unknown persona {name!r}; choose one of {', '.join(PERSONAS)}") from None


#: The first member of every export :func:`simulate_export` writes (``_`` sorts before
#: ``buckets``, so it opens the file): how a file irlkit's simulator wrote is told from a real
#: export, which ``--overwrite`` must never replace. Readers skip members other than ``buckets``.
SIMULATION_MARKER = "_irlkit_simulation"
_MARKER_HEAD = re.compile(
    rb'\A(?:\xef\xbb\xbf)?\s*\{\s*"' + SIMULATION_MARKER.encode() + rb'"\s*:\s*\{'
)

#: Peak bytes per simulated minute, measured with tracemalloc over the export and its JSON
#: text (2.2 to 2.8 KB for the shipped personas), with room to spare.
BYTES_PER_MINUTE = 4096


def has_simulation_marker(head: bytes) -> bool:
    """Whether ``head``, the first bytes of a file, opens with :data:`SIMULATION_MARKER`."""
    return _MARKER_HEAD.match(head) is not None


def simulation_bytes(persona: Persona, days: int) -> int:
    """An estimate of the memory simulating ``days`` days of ``persona`` needs (its export and
    the export's JSON text): :data:`BYTES_PER_MINUTE` per minute of its sessions."""
    minutes = sum(length_h * 60.0 + persona.jitter_minutes for _, length_h in persona.sessions)
    return int(days * minutes * BYTES_PER_MINUTE)


def check_simulation(persona: Persona, days: int) -> None:
    """Refuse ``days`` below 1, or more days than the available memory holds (the estimate of
    :func:`simulation_bytes` in the message, :func:`irlkit._memory.check_memory`), before
    anything is allocated."""
    from irlkit._memory import available_memory, check_memory

    if days < 1:
        raise ValueError(f"days must be >= 1; got {days}")
    need = simulation_bytes(persona, days)
    try:
        check_memory(need, f"days={days} of persona {persona.name!r}")
    except ValueError as exc:
        fits = int(days * available_memory() / max(need, 1))
        raise ValueError(f"{exc} (simulate at most {fits:,} days)") from None


def simulate_groups(
    persona: Persona, days: int, rng: np.random.Generator
) -> list[tuple[int, float, IntArray]]:
    """The persona's minute-by-minute groups: ``(day, session start hour, groups (L,))`` items.

    Each session slot is rolled out for all days at once (a loop over minutes only).
    """
    check_simulation(persona, days)
    sp = persona.space
    pi = persona.policy()
    cum = np.cumsum(pi, axis=1)
    out: list[tuple[int, float, IntArray]] = []
    J = persona.jitter_minutes
    for start_h, length_h in persona.sessions:
        starts = start_h + rng.uniform(-J, J, size=days) / 60.0
        lengths = np.maximum(np.round(length_h * 60 + rng.uniform(-J, J, size=days)), 10).astype(
            np.int64
        )
        L = int(lengths.max())
        g = rng.choice(3, size=days, p=np.asarray(persona.start))
        m = np.zeros(days, dtype=np.int64)
        # previous-stretch bucket: a session starts after a long break (unused without breaks)
        p = np.full(days, sp.session_start_previous, dtype=np.int64)
        h0 = np.zeros(days, dtype=np.int64)
        traj = np.empty((days, L), dtype=np.int64)
        for t in range(L):
            traj[:, t] = g
            s = sp.state_index(g, m, h0, p if sp.has_breaks else None)
            u = rng.random(days)
            a = np.minimum((u[:, None] > cum[s]).sum(axis=1), 2)
            stay = a == g
            p = np.where(stay, p, sp.previous_bucket(m + 1))  # m is exact up to the cap
            m = np.where(stay, np.minimum(m + 1, sp.cap), 0)
            g = a
        for d in range(days):
            out.append((d, float(starts[d]), traj[d, : lengths[d]]))
    out.sort(key=lambda x: (x[0], x[1]))
    return _keep_sessions_apart(persona, out)


def _keep_sessions_apart(
    persona: Persona, items: list[tuple[int, float, IntArray]]
) -> list[tuple[int, float, IntArray]]:
    """End each session (sorted ``(day, start hour, groups)`` items) early enough that the next
    one of its day starts at least ``SESSION_GAP_MINUTES`` later, counted in whole exported
    minutes (starts are floored to the minute on export; one minute of margin for that)."""
    if len(items) < 2:
        return items
    day = np.array([d for d, _, _ in items])
    start = np.array([h for _, h, _ in items])
    length = np.array([g.size for _, _, g in items])
    room = np.full(length.shape, np.inf)
    gap = np.floor((start[1:] - start[:-1]) * 60.0) - SESSION_GAP_MINUTES - 1.0
    room[:-1] = np.where(day[1:] == day[:-1], gap, np.inf)
    bad = np.flatnonzero(room < 1)
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"persona {persona.name!r}: on day {day[i]} the session at {start[i]:.3f} h and the "
            f"next at {start[i + 1]:.3f} h are less than {SESSION_GAP_MINUTES:g} minutes apart"
        )
    keep = np.minimum(length, room).astype(np.int64)
    return [(d, h, g[:k]) for (d, h, g), k in zip(items, keep.tolist(), strict=True)]


# Realistic apps and pages per group: (app, window title, url or "" for a native app).
CATALOG: dict[str, tuple[tuple[str, str, str], ...]] = {
    "Work": (
        ("Code", "model.py - irlkit - Visual Studio Code", ""),
        ("Code", "test_timeline.py - irlkit - Visual Studio Code", ""),
        ("gnome-terminal-server", "Terminal - pytest -q", ""),
        (
            "Firefox",
            "Pull requests · irlkit/irlkit · GitHub",
            "https://github.com/irlkit/irlkit/pulls",
        ),
        (
            "Firefox",
            "python - numpy searchsorted - Stack Overflow",
            "https://stackoverflow.com/questions/1",
        ),
        ("Slack", "#research | Lab - Slack", ""),
        ("Firefox", "Inbox - mail.google.com", "https://mail.google.com/mail/u/0/"),
        ("Firefox", "[2405.01234] Inverse RL - arxiv.org", "https://arxiv.org/abs/2405.01234"),
        ("Obsidian", "notes - Obsidian", ""),
    ),
    "Entertainment": (
        ("Firefox", "Cats being cats - YouTube", "https://www.youtube.com/watch?v=cats"),
        ("Firefox", "r/aww - Reddit", "https://www.reddit.com/r/aww/"),
        ("Spotify", "Spotify Premium", ""),
        ("Firefox", "Hacker News", "https://news.ycombinator.com/"),
        ("steam", "Steam", ""),
        ("Firefox", "Netflix", "https://www.netflix.com/browse"),
    ),
    "Other": (
        ("org.gnome.Nautilus", "Downloads - Files", ""),
        ("gnome-control-center", "Settings", ""),
        ("Firefox", "Amazon.com: headphones", "https://www.amazon.com/s?k=headphones"),
    ),
}


def _session_events(
    t_start: float, groups: IntArray, rng: np.random.Generator
) -> tuple[list[tuple[float, float, str, str]], list[tuple[float, float, str, str]]]:
    """Window and web events ``(start, duration, a, b)`` for one session of minute groups."""
    windows: list[tuple[float, float, str, str]] = []
    web: list[tuple[float, float, str, str]] = []
    change = np.flatnonzero(np.diff(groups)) + 1
    bounds = np.concatenate([[0], change, [groups.size]])
    for i in range(bounds.size - 1):
        g = GROUPS[int(groups[bounds[i]])]
        a = t_start + 60.0 * bounds[i]
        end = t_start + 60.0 * bounds[i + 1]
        items = CATALOG[g]
        while a < end - 1e-6:
            d = min(float(rng.exponential(100.0)) + 5.0, end - a)
            app, title, url = items[int(rng.integers(len(items)))]
            if url:
                windows.append((a, d, app, f"{title} — Mozilla Firefox"))
                web.append((a, d, url, title))
            else:
                windows.append((a, d, app, title))
            a += d
    return windows, web


def simulate_export(
    persona: Persona, days: int, seed: int | np.random.Generator, *, rust: bool = False
) -> dict[str, Any]:
    """An ActivityWatch full export (window, web and AFK buckets) of ``days`` days of ``persona``.

    Day 0 is 2025-03-03 (a Monday) in the persona's zone; every day is a working day.
    """
    rng = np.random.default_rng(seed)
    sessions = simulate_groups(persona, days, rng)
    day0 = 1740960000.0  # 2025-03-03T00:00:00Z
    off = persona.utc_offset_hours * 3600.0
    win: list[tuple[float, float, str, str]] = []
    web: list[tuple[float, float, str, str]] = []
    afk: list[tuple[float, float, str]] = []
    prev_end: float | None = None
    for d, start_h, groups in sessions:
        t0 = day0 + d * 86400.0 + start_h * 3600.0 - off
        t0 = np.floor(t0 / 60.0) * 60.0 + float(rng.uniform(0.0, 25.0))
        w, b = _session_events(t0, groups, rng)
        win += w
        web += b
        end = t0 + 60.0 * groups.size
        if prev_end is not None:
            afk.append((prev_end, t0 - prev_end, "afk"))
        afk.append((t0, end - t0, "not-afk"))
        prev_end = end
    host = f"{persona.name}-laptop"

    def bucket(watcher: str, kind: str, events: list[Any], data: list[Any], client: str) -> Any:
        name = f"{watcher}_{host}"
        starts, durations = [e[0] for e in events], [e[1] for e in events]
        return name, events_to_json(
            name,
            kind,
            starts,
            durations,
            data,
            hostname=host,
            utc_offset=off,
            client=client,
            rust=rust,
        )

    web_data = [
        {"url": e[2], "title": e[3], "audible": False, "incognito": False, "tabCount": 7}
        for e in web
    ]
    buckets = dict(
        (
            bucket(
                "aw-watcher-window",
                "currentwindow",
                win,
                [{"app": e[2], "title": e[3]} for e in win],
                "aw-watcher-window",
            ),
            bucket("aw-watcher-web-firefox", "web.tab.current", web, web_data, "aw-client-web"),
            bucket(
                "aw-watcher-afk",
                "afkstatus",
                afk,
                [{"status": e[2]} for e in afk],
                "aw-watcher-afk",
            ),
        )
    )
    marker = {
        "simulator": "irlkit activity simulate",
        "persona": persona.name,
        "days": days,
        "seed": seed if isinstance(seed, int) else None,
    }
    return {SIMULATION_MARKER: marker, "buckets": buckets}


def persona_table(names: Sequence[str] | None = None) -> list[tuple[str, str]]:
    """``(name, description)`` of the shipped personas."""
    return [(p.name, p.description) for n, p in PERSONAS.items() if names is None or n in names]


def write_window_export(
    path: str | os.PathLike[str],
    apps: Sequence[tuple[str, str]],
    which: IntArray,
    *,
    step: float = 30.0,
    t0: float = 1735689600.0,
    bucket_id: str = "aw-watcher-window_h",
) -> Path:
    """Write a plain full export for scale tests and benchmarks: one window bucket whose event
    ``i`` starts at ``t0 + step * i`` (UTC; default 2025-01-01), lasts ``step`` seconds and shows
    ``apps[which[i]]`` (an ``(app, title)`` pair), newest first as the server writes it.

    Written a chunk of events at a time (memory independent of the number of events), atomically.
    """
    which = np.asarray(which, dtype=np.int64)
    n = which.size
    datas = [json.dumps({"app": a, "title": t}) for a, t in apps]
    start = np.datetime64(int(t0 * 1e6), "us")
    first = np.datetime_as_string(start, unit="s")
    head = {"id": bucket_id, "type": "currentwindow", "client": "c", "hostname": "h"}
    header = json.dumps(head)[:-1] + f', "created": "{first}+00:00", "events": ['
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        fh.write(f'{{"buckets": {{{json.dumps(bucket_id)}: {header}')
        for hi in range(n, 0, -CHUNK_EVENTS):
            idx = np.arange(hi - 1, max(hi - CHUNK_EVENTS, 0) - 1, -1)
            us = np.round(idx * step * 1e6).astype(np.int64)
            stamps = np.datetime_as_string(start + us.astype("timedelta64[us]"), unit="us")
            fh.write(", " if hi < n else "")
            fh.write(
                ", ".join(
                    f'{{"timestamp": "{ts}+00:00", "duration": {step!r}, "data": {datas[w]}}}'
                    for ts, w in zip(stamps.tolist(), which[idx].tolist(), strict=True)
                )
            )
        fh.write("]}}}")
    return Path(path)
