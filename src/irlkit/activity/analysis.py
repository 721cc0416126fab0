"""The activity analysis: export -> timeline -> activity MDP -> reward (MaxEnt, MCE or LP) with
bootstrap intervals over days -> metrics and a plain-language summary."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from irlkit.activity.categories import GroupMap, default_rules, load_rules
from irlkit.activity.export import Bucket, load_export
from irlkit.activity.localtime import DEFAULT_DAY_START, LocalClock
from irlkit.activity.model import (
    DEFAULT_EDGES,
    ActivityData,
    ActivitySpace,
    aggregate,
    build_mdp,
    estimate_policy,
    observe,
    stretch_lengths,
    transition_counts_of,
)
from irlkit.activity.personas import get_persona
from irlkit.activity.timeline import Timeline, build_timeline
from irlkit.irl.maxent import MaxCausalEntIRL, MaxEntIRL, mce_soft_vi
from irlkit.irl.profile import ProfileIntervals, profile_intervals
from irlkit.mdp import FiniteMDP
from irlkit.metrics import pearson, spearman

FloatArray = NDArray[np.float64]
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
            only; the resamples then all land near the estimate and percentile intervals miss
            the truth (measured on the ``needs-real-breaks`` persona), while the likelihood
            ratio sees the flat side.
        bootstrap: resamples over days for the bootstrap intervals (0 = none; shown
            bootstrap intervals are then NaN).
        level: the intervals' coverage (0.9: 5th to 95th percentile; chi2_1 at 0.9).
        min_visits: reward states seen fewer times are left out of rankings and summaries.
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
            raise ValueError("bootstrap and min_visits must be >= 0")
        if not 0.0 < self.level < 1.0:
            raise ValueError(f"level must be in (0, 1); got {self.level}")
        if self.l2 < 0:
            raise ValueError(f"l2 must be >= 0; got {self.l2}")
        if self.intervals not in INTERVALS:
            raise ValueError(
                f"intervals must be one of {', '.join(INTERVALS)}; got {self.intervals!r}"
            )
        if self.intervals == "profile" and self.method == "lp":
            raise ValueError("profile intervals need a likelihood: use --method mce or maxent")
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
        return np.asarray(est.theta_, dtype=np.float64)
    if method == "lp":
        try:
            from irlkit.irl.lp_finite import FiniteLPIRL
        except ImportError as e:  # pragma: no cover - depends on the LP module being present
            raise ValueError(f"--method lp needs irlkit.irl.lp_finite: {e}") from None
        n_sa = counts.sum(axis=2)
        expert = np.argmax(estimate_policy(n_sa), axis=1).astype(np.int64)
        lp = FiniteLPIRL(lam=0.0, r_max=1.0).fit(mdp, expert)
        return aggregate(np.asarray(lp.reward_, dtype=np.float64), space, n_sa.sum(axis=1))
    raise ValueError(f"method must be one of {', '.join(METHODS)}; got {method!r}")


@contextmanager
def _progress(label: str, total: int, enabled: bool) -> Iterator[Callable[[], None]]:
    """A transient rich progress bar of ``total`` steps (or nothing): yields "advance one"."""
    if not enabled:
        yield lambda: None
        return
    from rich.progress import Progress

    with Progress(transient=True) as bar:
        task = bar.add_task(label, total=total)
        yield lambda: bar.advance(task)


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
        raise ValueError(f"profile intervals need method mce or maxent; got {config.method!r}")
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


def analyze_buckets(
    buckets: Sequence[Bucket],
    config: AnalysisConfig,
    *,
    progress: bool = False,
) -> AnalysisResult:
    """Run the analysis of :class:`AnalysisConfig` on loaded buckets."""
    config.validate()
    rules = default_rules() if config.rules is None else load_rules(config.rules)
    gmap = GroupMap.parse(list(config.groups))
    space = config.space(gmap.names)
    timeline = build_timeline(
        buckets,
        rules=rules,
        groups=gmap,
        step=60.0 * config.step_minutes,
        session_gap=60.0 * config.session_gap_minutes,
        clock=config.clock(),
    )
    data = observe(timeline, space)
    if data.states.size == 0:
        raise ValueError("the timeline has no pair of consecutive steps to learn from")
    mdp = build_mdp(data, config.gamma)
    counts = transition_counts_of(data)
    theta = fit_reward(mdp, space, counts, config.method, l2=per_step_l2(config.l2, counts))
    rs = space.reward_state_of()
    visits = np.bincount(rs, weights=data.visits, minlength=space.n_reward_states).astype(
        np.float64
    )
    well = visits >= config.min_visits
    theta_c = centre(theta, well)

    boot = _bootstrap(data, mdp, space, config, theta, well, progress=progress)
    q = (1.0 - config.level) / 2.0
    if boot.shape[0]:
        b_lower = np.quantile(boot, q, axis=0)
        b_upper = np.quantile(boot, 1.0 - q, axis=0)
    else:
        b_lower = b_upper = np.full_like(theta_c, np.nan)
    p_lower = np.full_like(theta_c, np.nan)
    p_upper = np.full_like(theta_c, np.nan)
    p_open = np.zeros(theta_c.shape, dtype=bool)
    if config.interval_method == "profile" and well.any():
        prof = reward_profile_intervals(mdp, space, counts, config, theta, well, progress=progress)
        idx = np.flatnonzero(well)
        p_lower[idx], p_upper[idx] = prof.lower, prof.upper
        p_open[idx] = prof.open_lower | prof.open_upper
    if config.interval_method == "profile":
        lower, upper = p_lower, p_upper
    else:
        lower, upper = b_lower, b_upper

    n_sa = counts.sum(axis=2)
    policy = estimate_policy(n_sa)
    model_policy = mce_soft_vi(mdp.P, space.features() @ theta, mdp.gamma).pi
    truth = None
    if config.persona is not None:
        persona = get_persona(config.persona)
        if persona.space.break_edges != space.break_edges:
            want = persona.space.break_edges
            raise ValueError(
                f"persona {config.persona!r} is defined "
                + ("without --break-edges" if want is None else f"with --break-edges {_csv(want)}")
                + "; this analysis has "
                + (
                    "no --break-edges"
                    if space.break_edges is None
                    else f"--break-edges {_csv(space.break_edges)}"
                )
            )
        if persona.space != space:
            raise ValueError(
                f"persona {config.persona!r} is defined on {persona.space}; "
                f"the analysis uses {space}"
            )
        truth = centre(persona.theta(), well)
    res = AnalysisResult(
        config,
        space,
        timeline,
        data,
        mdp,
        theta_c,
        lower,
        upper,
        visits,
        policy,
        model_policy,
        truth,
        samples=boot,
        bootstrap_lower=b_lower,
        bootstrap_upper=b_upper,
        profile_lower=p_lower,
        profile_upper=p_upper,
        profile_open=p_open,
    )
    res.metrics = _metrics(res, buckets)
    res.summary = summarize(res)
    return res


def _bootstrap(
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


def _metrics(res: AnalysisResult, buckets: Sequence[Bucket]) -> dict[str, Any]:
    sp, tl = res.space, res.timeline
    well = res.visits >= res.config.min_visits
    names = sp.reward_state_names()
    m: dict[str, Any] = {
        "n_events": int(sum(b.n_events for b in buckets)),
        "n_steps": tl.n_steps,
        "n_sessions": tl.n_sessions,
        "n_days": int(np.unique(tl.day).size),
        "n_states": sp.n_states,
        "n_reward_states": sp.n_reward_states,
        "n_reward_states_visited": int(well.sum()),
        "method": res.config.method,
        "interval_method": res.config.interval_method,
        "profile_open_intervals": int(np.sum(res.profile_open & well)),
    }
    minutes = np.bincount(tl.group, minlength=sp.n_groups) * sp.step_minutes
    for g, name in enumerate(sp.groups):
        m[f"minutes_{name}"] = float(minutes[g])
    for i, n in enumerate(names):
        key = n.replace(" ", "_").replace("+", "plus")
        m[f"reward_{key}"] = float(res.theta[i])
        m[f"reward_{key}_lower"] = float(res.lower[i])
        m[f"reward_{key}_upper"] = float(res.upper[i])
        for kind in ("bootstrap", "profile"):
            m[f"reward_{key}_{kind}_lower"] = float(getattr(res, f"{kind}_lower")[i])
            m[f"reward_{key}_{kind}_upper"] = float(getattr(res, f"{kind}_upper")[i])
        m[f"visits_{key}"] = int(res.visits[i])
    if res.truth is not None:
        t, e = res.truth[well], res.theta[well]
        m["spearman_true"] = spearman(e, t) if e.size > 1 else None
        m["pearson_true"] = pearson(e, t) if e.size > 1 else None
        m["max_abs_error_true"] = float(np.max(np.abs(e - t))) if e.size else float("nan")
        for kind in ("", "bootstrap_", "profile_"):
            lo, hi = (
                (res.lower, res.upper)
                if not kind
                else (
                    getattr(res, f"{kind}lower"),
                    getattr(res, f"{kind}upper"),
                )
            )
            if well.any() and np.all(np.isfinite(lo[well])):
                inside = (res.truth >= lo) & (res.truth <= hi)
                m[f"{kind}interval_coverage_true"] = float(inside[well].mean())
        m["n_states_compared"] = int(well.sum())
    eff = break_effect(res)
    if eff is not None:
        m["break_restores_minutes"] = eff.minutes
        if eff.truth is not None:
            m["break_restores_minutes_true"] = eff.minutes_true
    return m


#: A previous-stretch bucket "restores" work if starting work after it is worth within this
#: fraction of the reward's range (over the states seen min_visits times) of the best bucket's,
#: or, with a bootstrap, if the interval of its difference from the best reaches 0.
RESTORE_FRACTION = 0.1


@dataclass(frozen=True)
class BreakEffect:
    """The reward of the first stretch bucket of the first group (Work) by previous-stretch
    bucket ``p`` (P,): ``value`` (visit-weighted over hour blocks), ``lower``/``upper`` (bootstrap,
    NaN without), ``visits``, ``seen`` (visited ``min_visits`` times), ``restores`` (about the
    best: see :data:`RESTORE_FRACTION`), ``first`` the shortest seen bucket that restores (None if
    fewer than two are seen) and ``minutes`` its lower edge; the same from the truth (``truth``,
    ``first_true``, ``minutes_true``; "about its best" is within the fraction there) when a
    persona is compared."""

    value: FloatArray
    lower: FloatArray
    upper: FloatArray
    visits: FloatArray
    seen: NDArray[np.bool_]
    restores: NDArray[np.bool_]
    first: int | None
    minutes: float | None
    truth: FloatArray | None = None
    first_true: int | None = None
    minutes_true: float | None = None


def _first_restoring(seen: NDArray[np.bool_], ok: NDArray[np.bool_]) -> int | None:
    """The smallest seen bucket that is ``ok`` (None: fewer than two buckets seen)."""
    idx = np.flatnonzero(seen & ok)
    if np.count_nonzero(seen) < 2 or idx.size == 0:
        return None
    return int(idx[0])


@dataclass(frozen=True)
class PreviousProfile:
    """One stretch bucket's reward by previous-stretch bucket (P,): ``value`` (visit-weighted
    over hour blocks, NaN where unseen), ``lower``/``upper`` (bootstrap percentiles of the same
    average; NaN without), ``truth`` (or None), ``visits`` of the states seen ``min_visits``
    times, ``seen``, and ``weights`` (P, R) the average's weights on the reward states."""

    value: FloatArray
    lower: FloatArray
    upper: FloatArray
    truth: FloatArray | None
    visits: FloatArray
    seen: NDArray[np.bool_]
    weights: FloatArray


def previous_profile(res: AnalysisResult, group: int, bucket: int) -> PreviousProfile:
    """The reward of stretch bucket ``bucket`` of group ``group`` by previous-stretch bucket
    (``bucket`` must be below ``break_span``)."""
    sp = res.space
    if sp.break_edges is None or not 0 <= bucket < sp.break_span:
        raise ValueError(f"stretch bucket {bucket} does not depend on the previous stretch")
    g, k, p, _h = sp.reward_index()
    P, R = sp.n_previous, sp.n_reward_states
    well = res.visits >= res.config.min_visits
    sel = np.flatnonzero((g == group) & (k == bucket))
    W = np.zeros((P, R))
    W[p[sel], sel] = np.where(well[sel], res.visits[sel], 0.0)
    visits = W.sum(axis=1)
    seen = visits > 0
    A = W / np.where(seen, visits, 1.0)[:, None]
    value = np.where(seen, A @ res.theta, np.nan)
    lower = upper = np.full(P, np.nan)
    if res.samples.shape[0]:
        q = (1.0 - res.config.level) / 2.0
        sv = res.samples @ A.T  # (B, P)
        lower = np.where(seen, np.quantile(sv, q, axis=0), np.nan)
        upper = np.where(seen, np.quantile(sv, 1.0 - q, axis=0), np.nan)
    truth = None if res.truth is None else np.where(seen, A @ res.truth, np.nan)
    return PreviousProfile(value, lower, upper, truth, visits, seen, A)


def break_effect(res: AnalysisResult) -> BreakEffect | None:
    """How long a break must be, from the recovered reward (None without ``break_edges``)."""
    sp = res.space
    if sp.break_edges is None:
        return None
    prof = previous_profile(res, 0, 0)
    seen, value = prof.seen, prof.value
    well = res.visits >= res.config.min_visits
    span = float(np.ptp(res.theta[well])) if well.any() else 0.0
    restores = np.zeros(sp.n_previous, dtype=bool)
    first = None
    if seen.any():
        best = int(np.flatnonzero(seen)[np.argmax(value[seen])])
        restores = seen & (value >= value[best] - RESTORE_FRACTION * span)
        if res.samples.shape[0]:
            q = (1.0 - res.config.level) / 2.0
            sv = res.samples @ prof.weights.T  # (B, P)
            diff_hi = np.quantile(sv - sv[:, best : best + 1], 1.0 - q, axis=0)
            restores |= seen & (diff_hi >= 0.0)
        first = _first_restoring(seen, restores)
    first_true = None
    truth = prof.truth
    if truth is not None and res.truth is not None and seen.any():
        t_tol = RESTORE_FRACTION * float(np.ptp(res.truth[well]))
        first_true = _first_restoring(seen, seen & (truth >= np.nanmax(truth) - t_tol))
    edges = sp.break_edges
    return BreakEffect(
        value=value,
        lower=prof.lower,
        upper=prof.upper,
        visits=prof.visits,
        seen=seen,
        restores=restores,
        first=first,
        minutes=None if first is None else float(edges[first]),
        truth=truth,
        first_true=first_true,
        minutes_true=None if first_true is None else float(edges[first_true]),
    )


def _break_sentences(res: AnalysisResult, eff: BreakEffect | None) -> list[str]:
    """The summary's sentences about how long a break must be."""
    sp = res.space
    work = sp.groups[0]
    if eff is None:
        return [
            "The model restarts the stretch at every switch, so it cannot tell how long a break "
            "must be; --break-edges (e.g. 0,5,15) adds the length of the previous stretch to "
            "the state."
        ]
    prev = sp.break_labels()
    first_lab = sp.bucket_labels()[0]
    if eff.first is None:
        return [
            f"Too few {work} starts were seen {res.config.min_visits} times after breaks of "
            f"different lengths ({', '.join(prev)} min) to tell how long a break must be."
        ]
    level = round(100 * res.config.level)
    how = f"within {100 * RESTORE_FRACTION:.0f}% of the reward's range" + (
        f" or within the {level}% bootstrap interval of the difference"
        if res.samples.shape[0]
        else ""
    )
    note = (
        f"(A break is the stretch before, in any other group; a session start counts as "
        f'{prev[-1]} min. "About its best": {how}.)'
    )
    seen = np.flatnonzero(eff.seen)
    f = eff.first
    best = float(np.nanmax(eff.value))

    def worth(i: int) -> str:
        iv = f" [{eff.lower[i]:+.2f}, {eff.upper[i]:+.2f}]" if np.isfinite(eff.lower[i]) else ""
        return f"{eff.value[i]:+.2f}{iv} after {prev[i]} min"

    shorter = [int(i) for i in seen if i < f]
    longer_bad = [int(i) for i in seen if i > f and not eff.restores[i]]
    rare = [prev[i] for i in range(f) if not eff.seen[i]]
    if not shorter and not rare and not longer_bad:
        text = (
            f"How long the break was does not change the value of starting {work}: after every "
            f"break length seen ({', '.join(prev[i] for i in seen)} min) its first {first_lab} "
            f"minutes are worth about its best ({best:+.2f} per minute)"
        )
    else:
        text = (
            f"Starting {work} after a break of "
            + (f"{prev[f]} minutes" if longer_bad else f"at least {eff.minutes:g} minutes")
            + f" is worth about its best ({best:+.2f} per minute in its first {first_lab} "
            "minutes)"
        )
        if shorter:
            text += "; after shorter breaks it is worth less: " + ", ".join(
                worth(i) for i in shorter
            )
        if longer_bad:
            text += "; after longer ones less again: " + ", ".join(worth(i) for i in longer_bad)
        if rare:
            text += (
                f"; breaks of {', '.join(rare)} min are too rare to judge (fewer than "
                f"{res.config.min_visits} visits)"
            )
    lines = [text + ". " + note]
    if eff.truth is not None:
        lines.append(
            "The persona's true reward: "
            + (
                "too few break lengths seen to compare."
                if eff.minutes_true is None
                else f"at least {eff.minutes_true:g} minutes."
            )
        )
    return lines


def _csv(edges: Sequence[float]) -> str:
    return ",".join(f"{x:g}" for x in edges)


def _median_stretch(tl: Timeline, g: int, between: int | None = None) -> float:
    """Median length (minutes) of stretches in group ``g`` (optionally only those between two
    stretches of group ``between`` in the same session)."""
    m = stretch_lengths(tl.group, tl.session)
    n = tl.n_steps
    new = m == 0
    starts = np.flatnonzero(new)
    ends = np.concatenate([starts[1:], [n]])
    lengths = (ends - starts).astype(np.float64)
    grp = tl.group[starts]
    keep = grp == g
    if between is not None:
        prev_ok = np.zeros(starts.size, dtype=bool)
        next_ok = np.zeros(starts.size, dtype=bool)
        same_prev = tl.session[starts[1:]] == tl.session[starts[:-1]]
        prev_ok[1:] = (grp[:-1] == between) & same_prev
        next_ok[:-1] = (grp[1:] == between) & same_prev
        keep &= prev_ok & next_ok
    if not keep.any():
        return float("nan")
    return float(np.median(lengths[keep]) * tl.step / 60.0)


def _minutes(x: float) -> str:
    return f"{x:.0f} minute" + ("" if round(x) == 1 else "s")


def _by_bucket(
    theta: FloatArray, visits: FloatArray, well: NDArray[np.bool_], sp: ActivitySpace
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``(G, K)`` reward per group and stretch bucket (the mean over hour blocks; over the
    previous-stretch buckets weighted by visits) and whether any of its states is ``well`` seen."""
    g, k, p, _h = sp.reward_index()
    gk = g * sp.n_buckets + k
    n = sp.n_groups * sp.n_buckets
    w = np.where(p < 0, 1.0, visits + 1e-12)
    th = np.bincount(gk, weights=w * theta, minlength=n) / np.bincount(gk, weights=w, minlength=n)
    ok = np.bincount(gk, weights=well.astype(np.float64), minlength=n) > 0
    return th.reshape(sp.n_groups, sp.n_buckets), ok.reshape(sp.n_groups, sp.n_buckets)


def _other_coverage(res: AnalysisResult) -> str:
    other = "bootstrap" if res.config.interval_method == "profile" else "profile"
    cov = res.metrics.get(f"{other}_interval_coverage_true")
    return "" if cov is None else f" ({other}: {100 * cov:.0f}%)"


def summarize(res: AnalysisResult) -> str:
    """Plain-language sentences about the first group (work) and the second (the break)."""
    sp, tl = res.space, res.timeline
    labels = sp.bucket_labels()
    well = res.visits >= res.config.min_visits
    th, ok = _by_bucket(res.theta, res.visits, well, sp)
    work, brk = sp.groups[0], sp.groups[1]
    lines = []
    total = tl.n_steps * sp.step_minutes
    share = np.bincount(tl.group, minlength=sp.n_groups) * sp.step_minutes / max(total, 1e-9)
    lines.append(
        f"{total / 60:.0f} hours of activity over {np.unique(tl.day).size} days and "
        f"{tl.n_sessions} sessions: "
        + ", ".join(f"{g} {100 * s:.0f}%" for g, s in zip(sp.groups, share, strict=True))
        + "."
    )
    w = np.flatnonzero(ok[0])
    if w.size:
        peak = int(w[np.argmax(th[0, w])])
        later = w[w > peak]
        text = f"Staying at {work} is most rewarding {labels[peak]} minutes into a stretch"
        if later.size:
            drop = int(later[np.argmin(th[0, later])])
            if th[0, drop] < th[0, peak]:
                text += (
                    f"; after about {sp.edges[peak + 1]:g} minutes its value falls "
                    f"(from {th[0, peak]:+.2f} to {th[0, drop]:+.2f} per minute "
                    f"at {labels[drop]} min)"
                )
        lines.append(text + ".")
    med_work = _median_stretch(tl, 0)
    med_break = _median_stretch(tl, 1, between=0)
    if np.isfinite(med_work):
        lines.append(f"The median {work} stretch lasts {_minutes(med_work)}.")
    if np.isfinite(med_break):
        lines.append(
            f"The median {brk} break between two {work} stretches lasts {_minutes(med_break)}"
            + (
                "."
                if sp.has_breaks
                else f", after which {work} starts again from its fresh state ({labels[0]} min, "
                f"reward {th[0, 0]:+.2f})."
            )
        )
    lines += _break_sentences(res, break_effect(res))
    if res.metrics.get("spearman_true") is not None:
        lines.append(
            f"Against the persona's true reward: Spearman {res.metrics['spearman_true']:.3f} over "
            f"{res.metrics['n_states_compared']} states"
            + (
                f", {100 * res.metrics['interval_coverage_true']:.0f}% of the "
                f"{res.config.interval_method} intervals cover the truth"
                + _other_coverage(res)
                + "."
                if "interval_coverage_true" in res.metrics
                else "."
            )
        )
    return " ".join(lines)


def analyze(
    paths: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    config: AnalysisConfig,
    *,
    progress: bool = False,
) -> AnalysisResult:
    """Load export file(s) and run :func:`analyze_buckets`."""
    return analyze_buckets(load_export(paths), config, progress=progress)


def config_dict(config: AnalysisConfig) -> dict[str, Any]:
    d = asdict(config)
    d["edges"] = list(config.edges)
    d["groups"] = list(config.groups)
    d["break_edges"] = None if config.break_edges is None else list(config.break_edges)
    return d
