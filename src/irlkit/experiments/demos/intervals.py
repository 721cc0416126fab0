"""Uncertainty on a demonstration run's recovered rewards: intervals on alpha, and the recovered
reward against the constant reward from the same starts.

**Intervals on alpha.** Where the method has a profile likelihood (``likelihood`` with at most 40
features, :mod:`irlkit.irl.profile`), its likelihood-ratio intervals are used as they are
(``alpha_interval_kind`` ``profile``). Every other method gets a resampling interval over
episodes (``half-sampling``, the delete-half jackknife of Shao and Wu 1989): ``B``
(``alpha_resamples``) random halves of the fitted episodes, ``m = floor(n / 2)`` of the ``n``
drawn without replacement by a seeded :class:`numpy.random.Generator`, the method fitted again
on each half exactly as on the data (same basis, planner and grid model). The spread of the
half-sample estimates about their mean estimates the whole estimate's variance:
``v_k = m / (n - m) * var_k`` (``var_k`` the refits' sample variance of ``alpha_k``), and the
interval of weight ``k`` is ``alpha_k +- t * sqrt(v_k)`` with ``t`` Student's quantile at the
level with ``B - 1`` degrees of freedom.

Why halves and not the bootstrap's draws with replacement: a resample that repeats an episode
puts its copies in different folds of the methods' own cross-validation over episodes (mlirl's
prior), which then scores the fit on an episode it was trained on: on MountainCar from 20
episodes such refits chose ridges 10 to 1e5 times weaker than the fit's. A half holds each
episode once, so its cross-validation is honest (on fewer episodes: it too may choose another
prior, which is part of the estimator's spread). Why Student's ``t`` and not percentiles: a
refit costs about a whole fit (the planning on the grid dominates), so ``B`` is small, and
percentiles of three numbers are their range. ``B = 3`` by default: on MountainCar from 20
episodes a default run (mlirl) took 5 CPU s without refits and 12.4 with 3 (a half's weaker
prior makes mlirl iterate longer: a refit costs 1.2 to 2 fits); 2 would keep the run within
twice its time, but with one degree of freedom ``t`` is 12.7 and every interval holds the
constant. The clone's methods (``lp``, and ``likelihood`` beyond 40 features) keep the cloned
expert and its value basis: their halves take the demonstrated pairs of the value basis by
episode. A refit that raises is counted (``alpha_resamples_failed``) and left out; with fewer
than 2 refits, or fewer than 4 episodes, there is no interval.

**The varying part.** The run's basis is step functions (one cell each, 0 inside and -1
outside), so a constant reward is one whose weights are all equal: the reward's *varying part*
is ``alpha - mean(alpha)``. The reward *is* the constant when that part is zero to rounding
(:data:`CONSTANT_RTOL` of ``max |alpha|``). It is *zero within its interval* when a constant
reward is inside every weight's interval: with half-sampling, every cell's varying-part
interval (the same ``+- t * sqrt(v)`` of the refitted varying parts) covers 0; with the profile
intervals, which are of the weights alone, the intervals share a common point
(``max lower <= min upper``).

**Against the constant reward.** The constant reward (-1 per step, the null of ``irlkit bench``
and the prior's default) is planned by the run's planner and run from the run's starts like
every recovered reward; each reward's per-start return (the env's own reward) minus the
constant's, its mean and a paired bootstrap 95% interval over the starts (the same resampled
starts for every method, percentile, :data:`START_RESAMPLES` resamples).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.stats import t as student_t

from irlkit.envs.base import FloatArray, IntArray

__all__ = [
    "CONSTANT_RTOL",
    "HALF_SAMPLING",
    "MIN_EPISODES",
    "START_RESAMPLES",
    "AlphaIntervals",
    "episode_halves",
    "half_sample_intervals",
    "is_constant",
    "paired_difference",
    "profile_intervals_of",
    "refit_alphas",
    "resampled_inputs",
    "varying_part",
]

#: A reward whose varying part is at most this share of ``max |alpha|`` is the constant.
CONSTANT_RTOL = 1e-9
#: Resamples of the starts in the paired interval against the constant reward.
START_RESAMPLES = 1000
#: The interval kind of the refits on halves of the episodes.
HALF_SAMPLING = "half-sampling"
#: The fewest fitted episodes the half-sampling intervals are drawn from (halves of 2).
MIN_EPISODES = 4


def varying_part(alpha: FloatArray) -> FloatArray:
    """``alpha - mean(alpha)``: the part of a step-basis reward that is not its level."""
    a = np.asarray(alpha, dtype=np.float64)
    return a - a.mean()


def is_constant(alpha: FloatArray) -> bool:
    """Whether the step-basis reward of ``alpha`` is constant (:data:`CONSTANT_RTOL`)."""
    a = np.asarray(alpha, dtype=np.float64)
    scale = float(np.max(np.abs(a))) if a.size else 0.0
    return bool(np.max(np.abs(varying_part(a)), initial=0.0) <= CONSTANT_RTOL * scale)


@dataclass(frozen=True)
class AlphaIntervals:
    """Intervals ``[lower[k], upper[k]]`` on the weights (module docstring), and for
    half-sampling the same on the varying part; ``n_resamples`` refits drawn, ``n_failed`` of
    them raised."""

    kind: str
    level: float
    lower: FloatArray
    upper: FloatArray
    varying_lower: FloatArray | None = None
    varying_upper: FloatArray | None = None
    n_resamples: int = 0
    n_failed: int = 0

    def varying_zero(self) -> bool:
        """Whether a constant reward lies inside every weight's interval (module docstring)."""
        if self.varying_lower is not None and self.varying_upper is not None:
            return bool(np.all((self.varying_lower <= 0.0) & (self.varying_upper >= 0.0)))
        return bool(np.max(self.lower) <= np.min(self.upper))

    def cells_moved(self) -> int | None:
        """Cells whose varying part is nonzero within its interval (half-sampling only)."""
        if self.varying_lower is None or self.varying_upper is None:
            return None
        return int(np.sum((self.varying_lower > 0.0) | (self.varying_upper < 0.0)))

    def to_metrics(self) -> dict[str, Any]:
        """The ``alpha_*`` keys of a method's ``metrics.json``."""
        out: dict[str, Any] = {
            "alpha_interval_kind": self.kind,
            "alpha_interval_level": self.level,
            "alpha_interval_lower": self.lower.tolist(),
            "alpha_interval_upper": self.upper.tolist(),
        }
        if self.varying_lower is not None and self.varying_upper is not None:
            out["alpha_varying_lower"] = self.varying_lower.tolist()
            out["alpha_varying_upper"] = self.varying_upper.tolist()
        if self.kind == HALF_SAMPLING:
            out["alpha_resamples"] = self.n_resamples
            out["alpha_resamples_failed"] = self.n_failed
        out["alpha_varying_zero_within_interval"] = self.varying_zero()
        out["alpha_cells_moved"] = self.cells_moved()
        return out


def episode_halves(rng: np.random.Generator, n_episodes: int, n_resamples: int) -> IntArray:
    """``(n_resamples, n_episodes // 2)`` episode indices, each row a random half drawn without
    replacement, in order."""
    if n_episodes < 2 or n_resamples < 0:
        raise ValueError(f"need n_episodes >= 2, n_resamples >= 0; got {n_episodes}, {n_resamples}")
    order = np.argsort(rng.random((n_resamples, n_episodes)), axis=1)
    return np.sort(order[:, : n_episodes // 2], axis=1)


def resampled_inputs(inputs: Any, method: str, episodes: IntArray) -> Any:
    """``inputs`` (:class:`~irlkit.experiments.demos.methods.FitInputs`) on the resampled
    ``episodes``: the demonstrations drawn so, or for a clone method (its ``basis`` given) the
    value basis's pairs of those episodes (a repeated episode's copies each an episode of its
    own)."""
    from irlkit.data import Demonstrations
    from irlkit.experiments.demos.methods import CLONE_METHODS, CloneBasis
    from irlkit.irl.demo_methods import DemoPairs

    idx = np.asarray(episodes, dtype=np.int64)
    if method not in CLONE_METHODS:
        d = inputs.demos
        trajs = tuple(d.trajectories[i] for i in idx)
        return replace(inputs, demos=Demonstrations(trajs, env_id=d.env_id, metadata=d.metadata))
    b = inputs.needs_basis(method)
    p = b.pairs
    rows = [np.flatnonzero(p.episode == e) for e in idx]  # one entry per episode drawn
    new_episode = np.repeat(np.arange(idx.size), [r.size for r in rows])
    take = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
    pairs = DemoPairs(p.states[take], p.actions[take], new_episode, p.t[take])
    basis = CloneBasis(b.clone, pairs, b.successor_values[take], b.accuracy)
    return replace(inputs, basis=basis)


def refit_alphas(
    fit: Callable[[Any], Any],
    inputs: Any,
    method: str,
    resamples: IntArray,
    *,
    progress: bool = False,
) -> tuple[FloatArray, int]:
    """``(alphas (B', d), failed)``: ``fit`` (inputs to a fitted reward with ``.alpha``) on each
    row of ``resamples`` (episode indices, :func:`resampled_inputs`); the refits that raise are
    counted."""
    from irlkit._progress import ProgressBar

    draws: list[FloatArray] = []
    failed = 0
    bar = ProgressBar(progress, f"refits on halves of the episodes: {method}", total=len(resamples))
    try:
        for row in resamples:
            try:
                draws.append(np.asarray(fit(resampled_inputs(inputs, method, row)).alpha))
            except Exception:  # a resample the method cannot fit is counted, not fatal
                failed += 1
            bar.step()
    finally:
        bar.close()
    d = int(inputs.features.n_features)
    return (np.stack(draws) if draws else np.zeros((0, d))), failed


def _t_interval(
    centre: FloatArray, draws: FloatArray, level: float, scale: float
) -> tuple[FloatArray, FloatArray]:
    sd = np.sqrt(scale) * draws.std(axis=0, ddof=1)
    half = student_t.ppf(0.5 * (1.0 + level), draws.shape[0] - 1) * sd
    return centre - half, centre + half


def half_sample_intervals(
    alpha: FloatArray,
    draws: FloatArray,
    n_episodes: int,
    level: float = 0.95,
    failed: int = 0,
) -> AlphaIntervals | None:
    """The half-sampling intervals (module docstring) around ``alpha`` from the refits
    ``draws`` ``(B, d)`` on halves of ``n_episodes`` episodes; None with fewer than 2 refits."""
    a = np.asarray(alpha, dtype=np.float64)
    draws = np.asarray(draws, dtype=np.float64).reshape(-1, a.size)
    if draws.shape[0] < 2:
        return None
    m = n_episodes // 2
    scale = m / (n_episodes - m)
    lo, hi = _t_interval(a, draws, level, scale)
    vd = draws - draws.mean(axis=1, keepdims=True)
    vlo, vhi = _t_interval(varying_part(a), vd, level, scale)
    n = draws.shape[0] + failed
    return AlphaIntervals(HALF_SAMPLING, level, lo, hi, vlo, vhi, n, failed)


def profile_intervals_of(info: dict[str, Any]) -> AlphaIntervals | None:
    """The profile-likelihood intervals a fit reported (``alpha_interval_lower`` / ``_upper``
    in its info), if any."""
    if "alpha_interval_lower" not in info or "alpha_interval_upper" not in info:
        return None
    lo = np.asarray(info["alpha_interval_lower"], dtype=np.float64)
    hi = np.asarray(info["alpha_interval_upper"], dtype=np.float64)
    return AlphaIntervals("profile", float(info.get("alpha_interval_level", 0.95)), lo, hi)


def paired_difference(
    mine: FloatArray, constant: FloatArray, resamples: IntArray | None, level: float = 0.95
) -> tuple[float, float, float]:
    """``(mean, lower, upper)`` of the per-start ``mine - constant``: the percentile interval of
    the resampled means (``resamples`` ``(n_boot, B)`` start indices; None or no spread: the
    interval is the mean itself)."""
    d = np.asarray(mine, dtype=np.float64) - np.asarray(constant, dtype=np.float64)
    if d.ndim != 1 or d.size == 0:
        raise ValueError(f"per-start returns must be one non-empty row; got shape {d.shape}")
    mean = float(d.mean())
    if resamples is None or np.all(d == d[0]):
        return mean, mean, mean
    means = d[resamples].mean(axis=1)
    lo, hi = np.percentile(means, [50 * (1 - level), 50 * (1 + level)])
    return mean, float(lo), float(hi)
