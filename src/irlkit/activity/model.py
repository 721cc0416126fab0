"""The activity MDP: states, actions, and the person's transitions and policy from a timeline.

States are (group, steps in the current stretch[, hour block]); actions are "be in group g at the
next step" (staying = choosing the current group).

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

Policy estimate: ``pi(a|s) = (N(s, a) + beta) / (N(s) + A beta)`` with ``beta = 0.5``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from irlkit.activity.timeline import Timeline
from irlkit.mdp import FiniteMDP

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DEFAULT_EDGES: tuple[float, ...] = (0.0, 5.0, 15.0, 30.0, 60.0)
MAX_STATES = 3000


@dataclass(frozen=True)
class ActivitySpace:
    """The state space. ``groups`` names, ``step_minutes`` per step, bucket ``edges`` (minutes,
    starting at 0; the last edge is the cap), ``hour_blocks`` (1 = no hour of day)."""

    groups: tuple[str, ...]
    step_minutes: float = 1.0
    edges: tuple[float, ...] = DEFAULT_EDGES
    hour_blocks: int = 1

    def __post_init__(self) -> None:
        if len(self.groups) < 2:
            raise ValueError(f"at least two groups are needed; got {self.groups}")
        e = np.asarray(self.edges, dtype=np.float64)
        if e.size < 1 or e[0] != 0 or np.any(np.diff(e) <= 0):
            raise ValueError(f"edges must start at 0 and increase; got {self.edges}")
        if self.step_minutes <= 0:
            raise ValueError(f"step_minutes must be positive; got {self.step_minutes}")
        if self.hour_blocks < 1 or 24 % self.hour_blocks:
            raise ValueError(f"hour_blocks must divide 24; got {self.hour_blocks}")
        if self.n_states > MAX_STATES:
            raise ValueError(
                f"{self.n_states} states (> {MAX_STATES}); use a longer step, fewer hour blocks "
                "or a lower cap"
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
    def n_states(self) -> int:
        return self.n_groups * self.n_minutes * self.hour_blocks

    @property
    def n_reward_states(self) -> int:
        return self.n_groups * self.n_buckets * self.hour_blocks

    def bucket_of_steps(self, m: IntArray) -> IntArray:
        """Bucket index of stretch lengths ``m`` (steps)."""
        minutes = np.asarray(m) * self.step_minutes
        return (np.searchsorted(np.asarray(self.edges), minutes + 1e-9, side="right") - 1).astype(
            np.int64
        )

    def state_index(self, g: IntArray, m: IntArray, h: IntArray) -> IntArray:
        return (
            (np.asarray(g) * self.n_minutes + np.minimum(m, self.cap)) * self.hour_blocks + h
        ).astype(np.int64)

    def decode(self) -> tuple[IntArray, IntArray, IntArray]:
        """``(g, m, h)`` of every state, each (S,)."""
        s = np.arange(self.n_states)
        h = s % self.hour_blocks
        m = (s // self.hour_blocks) % self.n_minutes
        g = s // (self.hour_blocks * self.n_minutes)
        return g, m, h

    def reward_state_of(self) -> IntArray:
        """``(S,)`` reward-state index of each state."""
        g, m, h = self.decode()
        return ((g * self.n_buckets + self.bucket_of_steps(m)) * self.hour_blocks + h).astype(
            np.int64
        )

    def features(self) -> FloatArray:
        """``(S, G*K*H)`` one-hot reward features."""
        F = np.zeros((self.n_states, self.n_reward_states))
        F[np.arange(self.n_states), self.reward_state_of()] = 1.0
        return F

    def bucket_labels(self) -> list[str]:
        e = list(self.edges)
        lab = [f"{_fmt(a)}-{_fmt(b)}" for a, b in itertools.pairwise(e)]
        return [*lab, f"{_fmt(e[-1])}+"]

    def reward_state_names(self) -> list[str]:
        names = []
        for g in self.groups:
            for b in self.bucket_labels():
                for h in range(self.hour_blocks):
                    hb = "" if self.hour_blocks == 1 else f" h{h * 24 // self.hour_blocks:02d}"
                    names.append(f"{g} {b} min{hb}")
        return names

    def transitions(self, block_advance: FloatArray | None = None) -> FloatArray:
        """``P`` (A, S, S) with actions = target groups; ``block_advance`` (H,) per-block moves."""
        G, M, H = self.n_groups, self.n_minutes, self.hour_blocks
        adv = np.zeros(H) if block_advance is None else np.asarray(block_advance, dtype=np.float64)
        g, m, h = self.decode()
        S = self.n_states
        P = np.zeros((G, S, S))
        rows = np.arange(S)
        for a in range(G):
            stay = g == a
            g2 = np.full(S, a)
            m2 = np.where(stay, np.minimum(m + 1, M - 1), 0)
            for dh, w in ((0, 1.0 - adv[h]), (1, adv[h])):
                s2 = self.state_index(g2, m2, (h + dh) % H)
                np.add.at(P[a], (rows, s2), w)
        return P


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
    s = space.state_index(timeline.group, m, hb)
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
    (add-one smoothed over the stretch-start states ``(g, 0, h)``)."""
    sp = data.space
    adv = (data.block_moves + 1.0) / (data.block_steps + 2.0) if sp.hour_blocks > 1 else None
    P = sp.transitions(adv)
    g, m, h = sp.decode()
    init = np.bincount(data.starts, minlength=sp.n_states).astype(np.float64)
    init = init + (m == 0)
    init /= init.sum()
    names = tuple(
        f"{sp.groups[gi]} {mi * sp.step_minutes:g}m h{hi}"
        for gi, mi, hi in zip(g, m, h, strict=True)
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
