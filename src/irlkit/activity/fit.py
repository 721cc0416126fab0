"""Fitting the activity reward and its intervals: the analysis' configuration and result, the
fit (MaxEnt, MCE or LP), profile-likelihood intervals and the bootstrap over days."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from irlkit._arrays import FloatArray
from irlkit._progress import ProgressBar
from irlkit.activity.categories import GroupMap
from irlkit.activity.evidence import Evidence
from irlkit.activity.localtime import DEFAULT_DAY_START, LocalClock
from irlkit.activity.model import (
    DEFAULT_EDGES,
    ActivityData,
    ActivitySpace,
    aggregate,
    estimate_policy,
    transition_counts_of,
)
from irlkit.activity.timeline import Timeline
from irlkit.irl.maxent import MaxCausalEntIRL, MaxEntIRL
from irlkit.irl.profile import ProfileIntervals, profile_intervals
from irlkit.mdp import FiniteMDP

__all__ = [
    "INTERVALS",
    "METHODS",
    "AnalysisConfig",
    "AnalysisResult",
    "bootstrap_days",
    "centre",
    "config_dict",
    "fit_reward",
    "per_step_l2",
    "reward_profile_intervals",
]

Method = Literal["maxent", "mce", "lp"]
METHODS: tuple[str, ...] = ("maxent", "mce", "lp")
#: ``auto``: profile-likelihood intervals for MaxEnt and MCE, bootstrap ones for the LP.
INTERVALS: tuple[str, ...] = ("auto", "profile", "bootstrap")


@dataclass(frozen=True)
class AnalysisConfig:
    """Everything that decides an activity analysis (stored as ``config.json``).

    Attributes:
        method: ``mce`` (maximum causal entropy, default), ``maxent`` (Ziebart 2008) or ``lp``
            (NR00 section 3 on the most likely action per state: a deterministic expert).
        rules: a category rules file (ActivityWatch format) or None for the shipped defaults.
        groups: ``NAME=CATEGORY[,CATEGORY]`` specs; empty = Work, Entertainment (+ Other).
        step_minutes: the timeline's step.
        edges: stretch bucket edges in minutes (the last one caps the stretch).
        hour_blocks: blocks of the day in the state (1 = no hour of day).
        session_gap_minutes: a gap at least this long starts a new session.
        gamma: discount per step of the modelled person.
        l2: precision of a Gaussian prior on each reward (nats^-2): ``l2 / 2 * |theta|^2`` is
            added to the total negative log-likelihood of MaxEnt/MCE. Its weight does not grow
            with the data, so its pull towards 0 fades as days accumulate (0.1 is a prior
            standard deviation of about 3 nats per step).
        intervals: which intervals the figures, report and summary show: ``profile``
            (likelihood ratio, :mod:`irlkit.irl.profile`), ``bootstrap`` (percentiles of the
            resamples over days) or ``auto`` (profile for maxent and mce, bootstrap for lp).
            Bootstrap intervals are computed whenever ``bootstrap`` > 0 (the break-length
            sentences use them), profile ones when shown; ``metrics.json`` has the coverage of
            each computed kind. Where nobody leaves a state its reward is pinned from one side
            only; the resamples then all land near the estimate and percentile intervals can
            miss the truth, while the likelihood ratio sees the flat side.
        bootstrap: resamples over days for the bootstrap intervals (0 = none; shown
            bootstrap intervals are then NaN).
        level: the intervals' coverage (0.9: 5th to 95th percentile; chi2_1 at 0.9).
        min_visits: reward states seen fewer times (steps) are shown as "not enough data" in
            the summary, report, figures and metrics (null there), never as estimates.
        min_days: fewer local days give a verdict instead of a fit (as do fewer than two groups
            with ``min_visits`` minutes and
            :data:`~irlkit.activity.evidence.MIN_SWITCHES` switches away from each); see
            :func:`irlkit.activity.evidence.thin_data_verdict`.
        min_bootstrap_days: the bootstrap over days runs only with at least this many days
            (``n`` days have ``C(2n - 1, n)`` distinct resamples: 3 for 2 days, 92,378 for 10);
            with fewer the report says why it is not shown.
        seed: seeds the bootstrap.
        utc_offset_hours: fixes local time to this offset (None: ``timezone``).
        timezone: the person's zone, an IANA name (``Europe/Berlin``, daylight saving
            included) or None for the machine's zone (:mod:`irlkit.activity.localtime`).
        day_start: the local time (``HH:MM``) days begin at; ActivityWatch's default 04:00.
        persona: if the export was made by ``simulate``, the persona whose true reward the
            metrics compare with (used after fitting only).
        break_edges: previous-stretch bucket edges in minutes (e.g. 0, 5, 15), or None (off):
            the state then also carries how long the stretch before lasted (for Work: the break
            before it), so the summary can say how long a break must be (see
            :mod:`irlkit.activity.model`).
        break_span: how many first stretch buckets the previous-stretch bucket enters.
    """

    method: str = "mce"
    rules: str | None = None
    groups: tuple[str, ...] = ()
    step_minutes: float = 1.0
    edges: tuple[float, ...] = DEFAULT_EDGES
    hour_blocks: int = 1
    session_gap_minutes: float = 15.0
    gamma: float = 0.95
    l2: float = 0.1
    intervals: str = "auto"
    bootstrap: int = 50
    level: float = 0.9
    min_visits: int = 20
    min_days: int = 2
    min_bootstrap_days: int = 10
    seed: int = 0
    utc_offset_hours: float | None = None
    timezone: str | None = None
    day_start: str = DEFAULT_DAY_START
    persona: str | None = None
    break_edges: tuple[float, ...] | None = None
    break_span: int = 1

    def validate(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}; got {self.method!r}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1); got {self.gamma}")
        if self.bootstrap < 0 or self.min_visits < 0:
            raise ValueError(
                f"bootstrap and min_visits must be >= 0; got bootstrap={self.bootstrap} and "
                f"min_visits={self.min_visits}"
            )
        if self.min_days < 1 or self.min_bootstrap_days < 2:
            raise ValueError(
                f"min_days must be >= 1 and min_bootstrap_days >= 2; got min_days={self.min_days} "
                f"and min_bootstrap_days={self.min_bootstrap_days}"
            )
        if not 0.0 < self.level < 1.0:
            raise ValueError(f"level must be in (0, 1); got {self.level}")
        if self.l2 < 0:
            raise ValueError(f"l2 must be >= 0; got {self.l2}")
        if self.intervals not in INTERVALS:
            raise ValueError(
                f"intervals must be one of {', '.join(INTERVALS)}; got {self.intervals!r}"
            )
        if self.intervals == "profile" and self.method == "lp":
            raise ValueError(
                "profile intervals need a likelihood: use method='mce' or method='maxent'"
            )
        self.space(GroupMap.parse(list(self.groups)).names)  # the space's own checks
        self.clock()

    def clock(self) -> LocalClock:
        """The zone and day start of the analysis (the machine's zone when none is given)."""
        return LocalClock.resolve(
            self.timezone, self.day_start, utc_offset_hours=self.utc_offset_hours
        )

    @property
    def interval_method(self) -> str:
        """``profile`` or ``bootstrap``: what ``auto`` means for this method."""
        if self.intervals != "auto":
            return self.intervals
        return "bootstrap" if self.method == "lp" else "profile"

    def space(self, groups: tuple[str, ...]) -> ActivitySpace:
        """The activity space of this configuration for the group names ``groups``."""
        return ActivitySpace(
            groups,
            self.step_minutes,
            tuple(self.edges),
            self.hour_blocks,
            None if self.break_edges is None else tuple(self.break_edges),
            self.break_span,
        )


@dataclass(eq=False)
class AnalysisResult:
    """The fitted analysis. Reward-state arrays have shape ``(R,)``, ``R = G * K * H``."""

    config: AnalysisConfig
    space: ActivitySpace
    timeline: Timeline
    data: ActivityData
    mdp: FiniteMDP
    theta: FloatArray
    lower: FloatArray
    upper: FloatArray
    visits: FloatArray
    policy: FloatArray
    model_policy: FloatArray
    truth: FloatArray | None
    metrics: dict[str, Any] = field(default_factory=dict)
    summary: str = ""
    #: ``(B, R)`` the centred reward of each bootstrap resample (B = 0 without bootstrap).
    samples: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    #: Both kinds of interval, ``(R,)`` each, NaN where not computed (``lower``/``upper`` are
    #: one of them: :attr:`AnalysisConfig.interval_method`). Profile intervals are computed for
    #: the states seen ``min_visits`` times; ``profile_open`` marks those with an end at the
    #: search box (the likelihood barely constrains that side).
    bootstrap_lower: FloatArray = field(default_factory=lambda: np.zeros(0))
    bootstrap_upper: FloatArray = field(default_factory=lambda: np.zeros(0))
    profile_lower: FloatArray = field(default_factory=lambda: np.zeros(0))
    profile_upper: FloatArray = field(default_factory=lambda: np.zeros(0))
    profile_open: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    #: The counts behind every number of the summary and report (None: not computed).
    evidence: Evidence | None = None
    #: Why nothing was fitted (:func:`~irlkit.activity.evidence.thin_data_verdict`); ``theta``
    #: and the intervals are then NaN.
    verdict: str | None = None
    #: Why bootstrap intervals were asked for but not computed (None: computed or not asked).
    bootstrap_note: str | None = None
    #: True when the input has neither AFK nor screen-state data (a phone export): all
    #: foreground time is then counted as active (the timeline's ``all_foreground_active``).
    all_foreground_active: bool = False

    @property
    def fitted(self) -> bool:
        """Whether a reward was fitted (False when the data is too thin: see ``verdict``)."""
        return self.verdict is None

    @property
    def well(self) -> NDArray[np.bool_]:
        """``(R,)`` reward states seen at least ``min_visits`` times: the ones with estimates."""
        return self.visits >= self.config.min_visits


def centre(theta: FloatArray, mask: NDArray[np.bool_]) -> FloatArray:
    """``theta`` minus its mean over ``mask`` (a state reward is identified up to a constant)."""
    if not mask.any():
        return theta - theta.mean()
    return theta - theta[mask].mean()


def fit_reward(
    mdp: FiniteMDP,
    space: ActivitySpace,
    counts: FloatArray,
    method: str,
    *,
    l2: float,
    theta0: FloatArray | None = None,
) -> FloatArray:
    """Reward-state values ``(R,)`` from transition counts ``N(s, a, s')`` (S, A, S)."""
    if method in ("mce", "maxent"):
        cls = MaxCausalEntIRL if method == "mce" else MaxEntIRL
        est = cls(features=space.features(), l2=l2, theta0=theta0, gtol=1e-6).fit(mdp, counts)
        return np.asarray(est.alpha_, dtype=np.float64)
    if method == "lp":
        try:
            from irlkit.irl.lp_finite import FiniteLPIRL
        except ImportError as e:  # pragma: no cover - depends on the LP module being present
            raise ValueError(f"method='lp' needs irlkit.irl.lp_finite: {e}") from None
        n_sa = counts.sum(axis=2)
        expert = np.argmax(estimate_policy(n_sa), axis=1).astype(np.int64)
        lp = FiniteLPIRL(lam=0.0, r_max=1.0).fit(mdp, expert)
        return aggregate(np.asarray(lp.reward_table_, dtype=np.float64), space, n_sa.sum(axis=1))
    raise ValueError(f"method must be one of {', '.join(METHODS)}; got {method!r}")


@contextmanager
def _progress(label: str, total: int, enabled: bool) -> Iterator[Callable[[], None]]:
    """A progress bar of ``total`` steps whose text counts them (``label 3/50``), or nothing:
    yields "one more done"."""
    bar = ProgressBar(enabled, f"{label} 0/{total}", total=total)
    done = 0

    def step() -> None:
        nonlocal done
        done += 1
        bar.step(f"{label} {done}/{total}")

    try:
        yield step
    finally:
        bar.close()


def per_step_l2(l2: float, counts: FloatArray) -> float:
    """The estimators' L2 weight (on the mean log-likelihood per step) of a prior of precision
    ``l2`` on the total log-likelihood of ``counts``."""
    return float(l2) / max(float(np.sum(counts)), 1.0)


def reward_profile_intervals(
    mdp: FiniteMDP,
    space: ActivitySpace,
    counts: FloatArray,
    config: AnalysisConfig,
    theta: FloatArray,
    well: NDArray[np.bool_],
    *,
    progress: bool = False,
) -> ProfileIntervals:
    """Likelihood-ratio intervals of the centred reward of each ``well`` state.

    The likelihood is the one the reward was fitted by (MaxEnt or MCE, total nats, with the
    prior of :attr:`AnalysisConfig.l2`); each contrast is a state's reward minus the mean over
    ``well`` states, as the reported reward is.
    """
    from irlkit.irl.maxent import discounted_objective, state_action_features

    if config.method not in ("mce", "maxent"):
        raise ValueError(
            f"profile intervals need method='mce' or method='maxent'; got {config.method!r}"
        )
    phi = state_action_features(space.features(), mdp.n_states, mdp.n_actions)
    n = float(np.sum(counts))
    lam = float(config.l2)
    cache: dict[str, FloatArray] = {}
    kind: Literal["mce", "maxent"] = "mce" if config.method == "mce" else "maxent"

    def nll(th: FloatArray) -> tuple[float, FloatArray]:
        loss, grad = discounted_objective(th, mdp.P, mdp.gamma, phi, counts, kind, cache)
        return n * loss + 0.5 * lam * float(th @ th), n * grad + lam * th

    idx = np.flatnonzero(well)
    C = np.eye(space.n_reward_states)[idx] - well / well.sum()
    with _progress("profile-likelihood intervals", idx.size, progress) as step:
        return profile_intervals(nll, theta, C, level=config.level, on_step=step)


def bootstrap_days(
    data: ActivityData,
    mdp: FiniteMDP,
    space: ActivitySpace,
    config: AnalysisConfig,
    theta: FloatArray,
    well: NDArray[np.bool_],
    *,
    progress: bool,
) -> FloatArray:
    """``(B, R)`` centred reward of ``B`` resamples of whole days (with replacement)."""
    days, day_idx = np.unique(data.day, return_inverse=True)
    B = config.bootstrap
    out = np.zeros((B, space.n_reward_states))
    if B == 0:
        return out
    rng = np.random.default_rng(config.seed)
    with _progress("bootstrap over days", B, progress) as step:
        for b in range(B):
            pick = rng.integers(0, days.size, size=days.size)
            w = np.bincount(pick, minlength=days.size).astype(np.float64)[day_idx]
            counts = transition_counts_of(data, w)
            th = fit_reward(
                mdp,
                space,
                counts,
                config.method,
                l2=per_step_l2(config.l2, counts),
                theta0=theta,
            )
            out[b] = centre(th, well)
            step()
    return out


def config_dict(config: AnalysisConfig) -> dict[str, Any]:
    d = asdict(config)
    d["edges"] = list(config.edges)
    d["groups"] = list(config.groups)
    d["break_edges"] = None if config.break_edges is None else list(config.break_edges)
    return d
