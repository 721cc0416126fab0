"""The activity MDP: states, actions, and the person's transitions and policy from a timeline.

States are (group, steps in the current stretch[, previous-stretch bucket][, hour block]); actions
are "be in group g at the next step" (staying = choosing the current group).

Dynamics. The state tracks the stretch length exactly, in steps, up to a cap (``max_minutes``,
60 by default; longer stretches share the last state, "60+"): staying moves ``m`` to
``min(m + 1, cap)``, switching to group ``g'`` moves to ``(g', 0)``. This part is known from the
definition of the state and is not estimated. With ``hour_blocks = H > 1`` the day is cut into
``H`` blocks; the probability that a step moves to the next block is estimated per block from the
timeline with add-one smoothing (``(moves + 1) / (steps + 2)``), pooled over groups.

Reward states. The reward is tied over stretch buckets (default edges 0, 5, 15, 30, 60 minutes:
0-5, 5-15, 15-30, 30-60, 60+): the reward features are one-hot of
``(group, bucket[, hour block])``. So the MDP is exactly Markov at the step resolution while the
reward has ``G * K * H`` values, the "states" of the report.

The previous stretch (optional, ``break_edges``, off by default). Without it every switch
restarts the stretch, so the model cannot tell a 2-minute break from a 20-minute one. With
``break_edges`` (minutes, from 0, e.g. 0, 5, 15: 0-5, 5-15, 15+) the state also carries the
bucket ``p`` of the length of the *previous* stretch: the stretch, in another group, that ended
when the current one began (for a Work stretch, the break before it; with three groups it is the
last stretch only, e.g. the Other minutes of Work -> Entertainment -> Other -> Work). Its length
is its number of steps (a stretch whose last state has ``m`` lasted ``m + 1`` steps).

- Dynamics, still known and deterministic: staying keeps ``p``; switching from ``(g, m, p)``
  moves to ``(g', 0, bucket(m + 1 steps))``. The cap does not blur it: the last break edge must
  be at most the longest stretch the state tells apart (``cap + 1`` steps), so a capped stretch
  falls in the last break bucket whatever its true length (checked).
- A session start counts as a long break: its first stretch has ``p`` = the last bucket (a
  session begins after at least ``session_gap_minutes`` away, 15 by default).
- Reward: ``p`` enters only the first ``break_span`` stretch buckets of each group (default 1:
  the first 0-5 minutes); the features are one-hot of ``(group, bucket, p[, hour])`` there and of
  ``(group, bucket[, hour])`` after. So the reward has ``G * (K + span * (P - 1)) * H`` values
  (``P`` previous buckets; 3 * (5 + 2) = 21 for 0, 5, 15) rather than ``G * K * P * H``.
- As the reward after the first ``break_span`` buckets does not depend on ``p``, neither does
  anything that follows (switching sets a new ``p`` from the current stretch), so ``p`` is
  carried only while the stretch is in those buckets and dropped after: the MDP stays exact with
  ``G * (M + c * (P - 1)) * H`` states (``M = cap + 1`` stretch lengths, ``c`` of them in the
  first ``break_span`` buckets; 3 * (61 + 5 * 2) = 213 rather than 549 for 0, 5, 15).

Policy estimate: ``pi(a|s) = (N(s, a) + beta) / (N(s) + A beta)`` with ``beta = 0.5``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit.activity.timeline import Timeline
from irlkit.mdp import FiniteMDP

__all__ = [
    "DEFAULT_EDGES",
    "MAX_STATES",
    "ActivityData",
    "ActivitySpace",
    "aggregate",
    "build_mdp",
    "estimate_policy",
    "observe",
    "previous_lengths",
    "stretch_lengths",
    "transition_counts_of",
]


DEFAULT_EDGES: tuple[float, ...] = (0.0, 5.0, 15.0, 30.0, 60.0)
MAX_STATES = 3000


def _unpack(
    index: IntArray, hours: int, per_group: int, n_split: int, n_previous: int
) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """``(g, j, p, h)`` of flat indices laid out as group, then the first ``n_split`` positions
    times ``n_previous`` previous buckets, then the remaining positions (``p = -1``), then the
    hour block fastest. States (positions = steps) and reward states (= buckets) share it."""
    h = index % hours
    rest = index // hours
    local = rest % per_group
    g = rest // per_group
    split = local < n_split * n_previous
    j = np.where(split, local // n_previous, n_split + local - n_split * n_previous)
    p = np.where(split, local % n_previous, -1)
    return (
        g.astype(np.int64),
        j.astype(np.int64),
        p.astype(np.int64),
        h.astype(np.int64),
    )


@dataclass(frozen=True)
class ActivitySpace:
    """The state space. ``groups`` names, ``step_minutes`` per step, bucket ``edges`` (minutes,
    starting at 0; the last edge is the cap), ``hour_blocks`` (1 = no hour of day),
    ``break_edges`` (minutes, starting at 0; None = no previous-stretch component) and
    ``break_span`` (how many first stretch buckets the previous-stretch bucket enters); see the
    module docstring."""

    groups: tuple[str, ...]
    step_minutes: float = 1.0
    edges: tuple[float, ...] = DEFAULT_EDGES
    hour_blocks: int = 1
    break_edges: tuple[float, ...] | None = None
    break_span: int = 1

    def __post_init__(self) -> None:
        if self.break_edges is not None:
            object.__setattr__(self, "break_edges", tuple(float(x) for x in self.break_edges))
        if len(self.groups) < 2:
            raise ValueError(f"at least two groups are needed; got {self.groups}")
        e = np.asarray(self.edges, dtype=np.float64)
        if e.size < 1 or e[0] != 0 or np.any(np.diff(e) <= 0) or not np.all(np.isfinite(e)):
            raise ValueError(f"edges must start at 0 and increase; got {self.edges}")
        if not (np.isfinite(self.step_minutes) and self.step_minutes > 0):
            raise ValueError(f"step_minutes must be positive; got {self.step_minutes}")
        if self.hour_blocks < 1 or 24 % self.hour_blocks:
            raise ValueError(f"hour_blocks must divide 24; got {self.hour_blocks}")
        if self.break_edges is None:
            if self.break_span != 1:
                raise ValueError(
                    f"break_span {self.break_span} needs break_edges (the previous-stretch buckets)"
                )
        else:
            b = np.asarray(self.break_edges, dtype=np.float64)
            if (
                b.ndim != 1
                or b.size < 2
                or b[0] != 0
                or np.any(np.diff(b) <= 0)
                or not np.all(np.isfinite(b))
            ):
                raise ValueError(
                    "break_edges must be at least two minutes, starting at 0 and increasing "
                    f"(e.g. 0,5,15); got {self.break_edges}"
                )
            longest = (self.cap + 1) * self.step_minutes
            if b[-1] > longest + 1e-9:
                raise ValueError(
                    f"the last break edge ({b[-1]:g} min) is beyond the longest stretch the state "
                    f"tells apart ({longest:g} min: the stretch cap {e[-1]:g} min plus one step); "
                    "lower the break edges or raise the last stretch edge"
                )
            if not 1 <= self.break_span <= self.n_buckets:
                raise ValueError(
                    f"break_span must be between 1 and the {self.n_buckets} stretch buckets; "
                    f"got {self.break_span}"
                )
        if self.n_states > MAX_STATES:
            raise ValueError(
                f"{self.n_states} states (> {MAX_STATES}); use a longer step, fewer hour blocks, "
                "fewer break edges or a lower cap"
            )

    @property
    def n_groups(self) -> int:
        return len(self.groups)

    @property
    def cap(self) -> int:
        """The stretch length, in steps, of the last state."""
        return int(np.ceil(self.edges[-1] / self.step_minutes - 1e-9))

    @property
    def n_minutes(self) -> int:
        return self.cap + 1

    @property
    def n_buckets(self) -> int:
        return len(self.edges)

    @property
    def has_breaks(self) -> bool:
        """Whether the state carries the previous stretch's bucket."""
        return self.break_edges is not None

    @property
    def n_previous(self) -> int:
        """Previous-stretch buckets (1 without ``break_edges``)."""
        return 1 if self.break_edges is None else len(self.break_edges)

    @property
    def session_start_previous(self) -> int:
        """The previous-stretch bucket of a session's first stretch: the last (a long break)."""
        return self.n_previous - 1

    @property
    def _span(self) -> int:
        return self.break_span if self.has_breaks else 0

    @property
    def n_carry(self) -> int:
        """Stretch lengths ``m = 0 .. n_carry - 1`` whose state carries the previous bucket (those
        in the first ``break_span`` buckets; 0 without ``break_edges``)."""
        if not self.has_breaks:
            return 0
        k = self.bucket_of_steps(np.arange(self.n_minutes))
        return int(np.count_nonzero(k < self.break_span))

    @property
    def _per_group(self) -> int:
        return self.n_minutes + self.n_carry * (self.n_previous - 1)

    @property
    def _reward_per_group(self) -> int:
        return self.n_buckets + self._span * (self.n_previous - 1)

    @property
    def n_states(self) -> int:
        return self.n_groups * self._per_group * self.hour_blocks

    @property
    def n_reward_states(self) -> int:
        return self.n_groups * self._reward_per_group * self.hour_blocks

    def bucket_of_steps(self, m: IntArray) -> IntArray:
        """Bucket index of stretch lengths ``m`` (steps)."""
        minutes = np.asarray(m) * self.step_minutes
        return (np.searchsorted(np.asarray(self.edges), minutes + 1e-9, side="right") - 1).astype(
            np.int64
        )

    def previous_bucket(self, length: IntArray) -> IntArray:
        """Previous-stretch bucket of a previous stretch that lasted ``length`` steps (0 = none:
        a session start, which counts as the last bucket). All 0 without ``break_edges``."""
        length = np.asarray(length, dtype=np.int64)
        if self.break_edges is None:
            return np.zeros(length.shape, dtype=np.int64)
        minutes = length * self.step_minutes
        b = np.searchsorted(np.asarray(self.break_edges), minutes + 1e-9, side="right") - 1
        return np.where(length > 0, b, self.session_start_previous).astype(np.int64)

    def state_index(
        self, g: IntArray, m: IntArray, h: IntArray, p: IntArray | None = None
    ) -> IntArray:
        """State of group ``g``, ``m`` steps into the stretch (capped), hour block ``h`` and
        previous-stretch bucket ``p`` (needed with ``break_edges``; ignored where not carried)."""
        m = np.minimum(m, self.cap)
        c, P = self.n_carry, self.n_previous
        if p is None:
            if self.has_breaks:
                raise ValueError("this space has break_edges: state_index needs p")
            local = np.asarray(m)
        else:
            local = np.where(m < c, m * P + np.asarray(p), c * P + (m - c))
        return ((np.asarray(g) * self._per_group + local) * self.hour_blocks + h).astype(np.int64)

    def decode(self) -> tuple[IntArray, IntArray, IntArray]:
        """``(g, m, h)`` of every state, each (S,)."""
        g, m, _p, h = self.decode_all()
        return g, m, h

    def decode_all(self) -> tuple[IntArray, IntArray, IntArray, IntArray]:
        """``(g, m, p, h)`` of every state, each (S,); ``p`` is -1 where it is not carried."""
        return _unpack(
            np.arange(self.n_states),
            self.hour_blocks,
            self._per_group,
            self.n_carry,
            self.n_previous,
        )

    def reward_state_of(self) -> IntArray:
        """``(S,)`` reward-state index of each state."""
        g, m, p, h = self.decode_all()
        k = self.bucket_of_steps(m)
        span, P = self._span, self.n_previous
        local = np.where(k < span, k * P + p, span * P + (k - span))
        return ((g * self._reward_per_group + local) * self.hour_blocks + h).astype(np.int64)

    def reward_index(self) -> tuple[IntArray, IntArray, IntArray, IntArray]:
        """``(g, k, p, h)`` of every reward state, each (R,): group, stretch bucket, previous
        bucket (-1 where the reward does not depend on it) and hour block."""
        return _unpack(
            np.arange(self.n_reward_states),
            self.hour_blocks,
            self._reward_per_group,
            self._span,
            self.n_previous,
        )

    def features(self) -> FloatArray:
        """``(S, R)`` one-hot reward features."""
        F = np.zeros((self.n_states, self.n_reward_states))
        F[np.arange(self.n_states), self.reward_state_of()] = 1.0
        return F

    def bucket_labels(self) -> list[str]:
        return _labels(self.edges)

    def break_labels(self) -> list[str]:
        """Labels of the previous-stretch buckets (empty without ``break_edges``)."""
        return [] if self.break_edges is None else _labels(self.break_edges)

    def reward_state_names(self) -> list[str]:
        g, k, p, h = self.reward_index()
        labels, prev = self.bucket_labels(), self.break_labels()
        names = []
        for gi, ki, pi, hi in zip(g.tolist(), k.tolist(), p.tolist(), h.tolist(), strict=True):
            pb = "" if pi < 0 else f" prev {prev[pi]} min"
            hb = "" if self.hour_blocks == 1 else f" h{hi * 24 // self.hour_blocks:02d}"
            names.append(f"{self.groups[gi]} {labels[ki]} min{pb}{hb}")
        return names

    def transitions(self, block_advance: FloatArray | None = None) -> FloatArray:
        """``P`` (A, S, S) with actions = target groups; ``block_advance`` (H,) per-block moves."""
        G, M, H = self.n_groups, self.n_minutes, self.hour_blocks
        adv = np.zeros(H) if block_advance is None else np.asarray(block_advance, dtype=np.float64)
        g, m, p, h = self.decode_all()
        S = self.n_states
        P = np.zeros((G, S, S))
        rows = np.arange(S)
        p_new = self.previous_bucket(m + 1)  # the stretch that ends on a switch lasted m + 1 steps
        for a in range(G):
            stay = g == a
            g2 = np.full(S, a)
            m2 = np.where(stay, np.minimum(m + 1, M - 1), 0)
            p2 = np.where(stay, p, p_new)
            for dh, w in ((0, 1.0 - adv[h]), (1, adv[h])):
                s2 = self.state_index(g2, m2, (h + dh) % H, p2)
                np.add.at(P[a], (rows, s2), w)
        return P


def _labels(edges: tuple[float, ...]) -> list[str]:
    e = list(edges)
    lab = [f"{_fmt(a)}-{_fmt(b)}" for a, b in itertools.pairwise(e)]
    return [*lab, f"{_fmt(e[-1])}+"]


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True, eq=False)
class ActivityData:
    """Observed steps on an :class:`ActivitySpace`: ``states``, ``actions``, ``next_states``
    (N,) for every pair of consecutive steps in a session, their local ``day`` (N,), the first
    state of each session ``starts`` (n,) with its ``start_day``, ``visits`` (S,) of all steps,
    and per hour block the observed block changes ``block_moves`` over ``block_steps`` (H,)."""

    space: ActivitySpace
    states: IntArray
    actions: IntArray
    next_states: IntArray
    day: IntArray
    starts: IntArray
    start_day: IntArray
    visits: IntArray
    block_moves: FloatArray
    block_steps: FloatArray


def stretch_lengths(group: IntArray, session: IntArray) -> IntArray:
    """``(N,)`` steps already spent in the current stretch (0 on its first step)."""
    n = group.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    new = np.ones(n, dtype=bool)
    new[1:] = (group[1:] != group[:-1]) | (session[1:] != session[:-1])
    starts = np.flatnonzero(new)
    run = np.cumsum(new) - 1
    return (np.arange(n) - starts[run]).astype(np.int64)


def previous_lengths(group: IntArray, session: IntArray) -> IntArray:
    """``(N,)`` length in steps of the stretch before the current one in the same session (0 in
    a session's first stretch)."""
    n = group.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    new = np.ones(n, dtype=bool)
    new[1:] = (group[1:] != group[:-1]) | (session[1:] != session[:-1])
    starts = np.flatnonzero(new)
    lengths = np.diff(np.append(starts, n))
    prev = np.zeros(starts.size, dtype=np.int64)
    same = session[starts[1:]] == session[starts[:-1]]
    prev[1:] = np.where(same, lengths[:-1], 0)
    return prev[np.cumsum(new) - 1]


def observe(timeline: Timeline, space: ActivitySpace) -> ActivityData:
    """The steps of ``timeline`` as states and actions of ``space``."""
    if tuple(timeline.groups) != tuple(space.groups):
        raise ValueError(
            f"timeline groups {timeline.groups} differ from the space's {space.groups}"
        )
    if abs(timeline.step / 60.0 - space.step_minutes) > 1e-9:
        raise ValueError(f"timeline step {timeline.step} s differs from {space.step_minutes} min")
    m = stretch_lengths(timeline.group, timeline.session)
    hb = (timeline.hour * space.hour_blocks // 24).astype(np.int64)
    p = (
        space.previous_bucket(previous_lengths(timeline.group, timeline.session))
        if space.has_breaks
        else None
    )
    s = space.state_index(timeline.group, m, hb, p)
    cont = timeline.session[1:] == timeline.session[:-1]
    first = np.concatenate([[True], ~cont])
    H = space.hour_blocks
    block_moves = np.bincount(
        hb[:-1][cont], weights=(hb[1:] != hb[:-1])[cont].astype(float), minlength=H
    ).astype(np.float64)
    block_steps = np.bincount(hb[:-1][cont], minlength=H).astype(np.float64)
    return ActivityData(
        space=space,
        states=s[:-1][cont],
        actions=timeline.group[1:][cont],
        next_states=s[1:][cont],
        day=timeline.day[:-1][cont],
        starts=s[first],
        start_day=timeline.day[first],
        visits=np.bincount(s, minlength=space.n_states).astype(np.int64),
        block_moves=block_moves,
        block_steps=block_steps,
    )


def transition_counts_of(data: ActivityData, weights: FloatArray | None = None) -> FloatArray:
    """``N(s, a, s')`` (S, A, S) of the observed steps (optionally weighted per step)."""
    S, A = data.space.n_states, data.space.n_groups
    flat = (data.states * A + data.actions) * S + data.next_states
    return (
        np.bincount(flat, weights=weights, minlength=S * A * S).astype(np.float64).reshape(S, A, S)
    )


def estimate_policy(counts_sa: FloatArray, beta: float = 0.5) -> FloatArray:
    """``(S, A)`` smoothed empirical policy ``(N(s, a) + beta) / (N(s) + A beta)``."""
    A = counts_sa.shape[1]
    return (counts_sa + beta) / (counts_sa.sum(axis=1, keepdims=True) + A * beta)


def build_mdp(data: ActivityData, gamma: float, weights: FloatArray | None = None) -> FiniteMDP:
    """The estimated activity MDP (see the module docstring), start distribution from sessions
    (add-one smoothed over the session-start states ``(g, 0[, last previous bucket], h)``)."""
    sp = data.space
    adv = (data.block_moves + 1.0) / (data.block_steps + 2.0) if sp.hour_blocks > 1 else None
    P = sp.transitions(adv)
    g, m, p, h = sp.decode_all()
    init = np.bincount(data.starts, minlength=sp.n_states).astype(np.float64)
    # a session starts a fresh stretch after a long break (p = the last bucket, if carried)
    init = init + ((m == 0) & ((p < 0) | (p == sp.session_start_previous)))
    init /= init.sum()
    prev = sp.break_labels()
    names = tuple(
        f"{sp.groups[gi]} {mi * sp.step_minutes:g}m"
        + ("" if pi < 0 else f" prev {prev[pi]}")
        + f" h{hi}"
        for gi, mi, pi, hi in zip(g, m, p, h, strict=True)
    )
    return FiniteMDP(P, gamma, init, None, names)


def aggregate(
    values: FloatArray, space: ActivitySpace, weights: FloatArray | None = None
) -> FloatArray:
    """Average a per-state ``(S,)`` array over each reward state -> ``(G*K*H,)`` (weighted)."""
    rs = space.reward_state_of()
    w = (
        np.ones(space.n_states)
        if weights is None
        else np.asarray(weights, dtype=np.float64) + 1e-12
    )
    num = np.bincount(rs, weights=w * values, minlength=space.n_reward_states)
    den = np.bincount(rs, weights=w, minlength=space.n_reward_states)
    return num / den
