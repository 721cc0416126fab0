"""What a timeline holds, counted: days, sessions, stretches, switches and breaks, and the verdict
when it is too thin to fit a reward.

Every number the summary and report give carries one of these counts. A *stretch* is a run of
consecutive active steps in one group within a session; a *switch* is a stretch that follows
another in the same session (so a session of ``n`` stretches has ``n - 1`` switches); a *break*
is a stretch of the second group between two stretches of the first in the same session.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import comb

import numpy as np
from numpy.typing import NDArray

from irlkit._arrays import IntArray
from irlkit.activity.model import ActivitySpace, stretch_lengths
from irlkit.activity.timeline import Timeline

__all__ = [
    "MIN_SWITCHES",
    "Evidence",
    "distinct_resamples",
    "evidence_of",
    "thin_data_verdict",
]


@dataclass(frozen=True, eq=False)
class Evidence:
    """Counts of a timeline on a space.

    Attributes:
        n_steps: active steps; ``n_days``: distinct local days; ``n_sessions``: sessions.
        steps: ``(G,)`` active steps per group; ``stretches``: ``(G,)`` stretches per group.
        n_switches: stretches that follow another in the same session.
        stretch_group, stretch_length: ``(n,)`` group and length in steps of every stretch.
        between: ``(n,)`` whether the stretch has a stretch of the first group on both sides
            in its session (a break, when it is of the second group).
        bucket_steps: ``(G, K)`` steps per group and stretch bucket (hour blocks and previous
            buckets pooled); ``bucket_stretches``: ``(G, K)`` stretches that reach each bucket.
        switches_from: ``(G,)`` switches away from each group (its stretches followed by another
            in the same session).
    """

    n_steps: int
    n_days: int
    n_sessions: int
    steps: IntArray
    stretches: IntArray
    n_switches: int
    stretch_group: IntArray
    stretch_length: IntArray
    between: NDArray[np.bool_]
    bucket_steps: IntArray
    bucket_stretches: IntArray
    switches_from: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def groups_seen(self) -> int:
        """Groups with at least one active step."""
        return int(np.count_nonzero(self.steps))


def evidence_of(tl: Timeline, space: ActivitySpace) -> Evidence:
    """The counts of :class:`Evidence` (vectorised over steps and stretches)."""
    G, K, n = space.n_groups, space.n_buckets, tl.n_steps
    m = stretch_lengths(tl.group, tl.session)
    starts = np.flatnonzero(m == 0)
    length = np.diff(np.append(starts, n)).astype(np.int64)
    grp = tl.group[starts].astype(np.int64)
    sess = tl.session[starts]
    same_prev = np.zeros(starts.size, dtype=bool)
    same_prev[1:] = sess[1:] == sess[:-1]
    first_before = np.zeros(starts.size, dtype=bool)
    first_before[1:] = (grp[:-1] == 0) & same_prev[1:]
    first_after = np.zeros(starts.size, dtype=bool)
    first_after[:-1] = (grp[1:] == 0) & same_prev[1:]
    k = space.bucket_of_steps(np.minimum(m, space.cap))
    bucket_steps = np.bincount(tl.group * K + k, minlength=G * K).reshape(G, K)
    # a stretch of L steps reaches bucket j when its last step (m = L - 1, capped) is in j or later
    last = space.bucket_of_steps(np.minimum(length - 1, space.cap))
    reach = last[:, None] >= np.arange(K)[None, :]
    bucket_stretches = np.stack(
        [reach[grp == g].sum(axis=0) for g in range(G)] if starts.size else [np.zeros(K)] * G
    ).astype(np.int64)
    return Evidence(
        n_steps=n,
        n_days=int(np.unique(tl.day).size),
        n_sessions=tl.n_sessions,
        steps=np.bincount(tl.group, minlength=G).astype(np.int64),
        stretches=np.bincount(grp, minlength=G).astype(np.int64),
        n_switches=int(np.count_nonzero(same_prev)),
        stretch_group=grp,
        stretch_length=length,
        between=first_before & first_after,
        bucket_steps=bucket_steps.astype(np.int64),
        bucket_stretches=bucket_stretches,
        switches_from=np.bincount(grp[:-1][same_prev[1:]], minlength=G).astype(np.int64),
    )


def distinct_resamples(n_days: int) -> int:
    """How many different samples of ``n`` days drawn with replacement exist (multisets:
    ``C(2n - 1, n)``; 3 for 2 days, 92,378 for 10)."""
    return comb(2 * n_days - 1, n_days) if n_days > 0 else 0


#: A group supports a fit when it has at least this many switches away from it (and at least
#: ``min_visits`` minutes): a reward of staying against switching is told from how often and
#: when a person leaves, so one or two switches cannot fix it. A fit needs two such groups.
MIN_SWITCHES = 5


def thin_data_verdict(
    ev: Evidence, space: ActivitySpace, min_days: int, min_visits: int = 20
) -> str | None:
    """Why the data is too thin to fit a reward (None when it is not).

    The rule: a fit needs at least ``min_days`` days and two groups that each have at least
    ``min_visits`` active minutes and at least :data:`MIN_SWITCHES` switches away from them.
    Each reason that fails is named with its counts: a single group with time in it, no
    switch at all, too few groups with enough minutes and switches, too few days.
    """
    reasons = []
    step = space.step_minutes
    if ev.groups_seen < 2:
        only = space.groups[int(np.argmax(ev.steps))]
        minutes = ev.n_steps * step
        reasons.append(f"all {minutes:g} active minutes are in one group ({only})")
    if ev.n_switches == 0:
        reasons.append(f"there is no switch between groups in {ev.n_sessions} sessions")
    elif ev.groups_seen >= 2:
        left = ev.switches_from if ev.switches_from.size else np.zeros(space.n_groups, int)
        enough = (ev.steps * step >= min_visits) & (left >= MIN_SWITCHES)
        if np.count_nonzero(enough) < 2:
            counts = ", ".join(
                f"{g} {ev.steps[i] * step:g} minutes and {_switches(int(left[i]))} away"
                for i, g in enumerate(space.groups)
                if ev.steps[i]
            )
            who = (
                "no group has"
                if not enough.any()
                else f"only one group ({space.groups[int(np.argmax(enough))]}) has"
            )
            reasons.append(
                f"{who} at least {min_visits:g} minutes and {MIN_SWITCHES} switches away from "
                f"it ({counts})"
            )
    if ev.n_days < min_days:
        reasons.append(
            f"the data span {ev.n_days} day{'' if ev.n_days == 1 else 's'}, fewer than the "
            f"{min_days} needed"
        )
    if not reasons:
        return None
    return (
        "Too little data to fit a reward: "
        + "; ".join(reasons)
        + f". A reward of staying and switching needs two groups with at least {min_visits:g} "
        f"minutes and {MIN_SWITCHES} switches away from each, and at least {min_days} days, so "
        "no reward was fitted."
    )


def _switches(n: int) -> str:
    return f"{n} switch" + ("" if n == 1 else "es")
