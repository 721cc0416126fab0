"""The demonstrated decisions the grid likelihood is taken over: every step, or the key changes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit.irl.demo_methods import DemoPairs
from irlkit.irl.likelihood.logit import BoolArray

__all__ = ["CHOICES", "DecisionEvents", "decision_events"]


#: The demonstrated steps taken as choices.
CHOICES = ("switches", "all")


@dataclass(frozen=True, eq=False)
class DecisionEvents:
    """The demonstrated choices the likelihood is taken over.

    Attributes:
        actions: ``(m,)`` the chosen actions.
        step: ``(m,)`` index into the :class:`DemoPairs` of the step the action was taken at.
        episode: ``(m,)`` its episode.
        previous: ``(m,)`` the action held before (-1 at an episode's first step, or for
            ``choices="all"``): with ``"switches"`` it is the one action not open to the choice.
    """

    actions: IntArray
    step: IntArray
    episode: IntArray
    previous: IntArray

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    def mask(self, n_actions: int) -> BoolArray | None:
        """``(m, A)`` the actions open to each choice (None when all are)."""
        if not np.any(self.previous >= 0):
            return None
        m = np.ones((len(self), n_actions), dtype=bool)
        held = self.previous >= 0
        m[np.flatnonzero(held), self.previous[held]] = False
        return m

    def states_at(self, pairs: DemoPairs, lag: int) -> FloatArray:
        """``(m, n)`` the state ``lag`` steps before each choice (the episode's first state when
        the episode is younger)."""
        first = np.searchsorted(pairs.episode, self.episode)  # pairs are grouped by episode
        return pairs.states[np.maximum(self.step - lag, first)]


def decision_events(pairs: DemoPairs, choices: str, *, first: bool = True) -> DecisionEvents:
    """The choices of ``pairs`` (grouped by episode, in time order, as
    :func:`~irlkit.irl.demo_methods.demonstrated_pairs` returns them).

    ``"all"``: every step. ``"switches"``: an episode's first step and every step whose action
    differs from the one before, each a choice among the actions *other than the one held* (a
    person holds a key for several steps and decides only now and then; a step that keeps the key
    may or may not be a decision, so only the changes are counted, and a change cannot pick the
    key already held: conditioning on the change is what the mask does).

    ``first=False`` leaves out each episode's first step (the key an episode starts with, a
    decision of another kind: :class:`GridLikelihoodIRL`'s ``first_key``)."""
    if choices not in CHOICES:
        raise ValueError(f"choices must be one of {CHOICES}; got {choices!r}")
    ep, a, t = pairs.episode, pairs.actions, pairs.t
    if ep.size > 1 and np.any(np.diff(ep) < 0):
        raise ValueError("the demonstrated pairs must be grouped by episode")
    new_episode = np.r_[True, ep[1:] != ep[:-1]]
    if np.any(~new_episode & (np.r_[0, t[:-1]] + 1 != t)):
        raise ValueError("the demonstrated pairs must be consecutive steps within an episode")
    prev = np.r_[-1, a[:-1]]
    prev[new_episode] = -1
    if choices == "all":
        keep = np.ones(a.size, dtype=bool)
        prev = np.full(a.size, -1, dtype=np.int64)
    else:
        keep = new_episode | (a != prev)
    if not first:
        keep &= ~new_episode
    idx = np.flatnonzero(keep)
    return DecisionEvents(a[idx], idx, ep[idx], prev[idx].astype(np.int64))
