"""The activity analysis: export -> timeline -> activity MDP -> reward (MaxEnt, MCE or LP) with
bootstrap intervals over days -> metrics and a plain-language summary."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from irlkit.activity.categories import GroupMap, default_rules, load_rules
from irlkit.activity.export import Bucket, load_export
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
from irlkit.mdp import FiniteMDP
from irlkit.metrics import pearson, spearman

FloatArray = NDArray[np.float64]
Method = Literal["maxent", "mce", "lp"]
METHODS: tuple[str, ...] = ("maxent", "mce", "lp")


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
        l2: L2 weight of the MaxEnt/MCE objective (mean log-likelihood per step).
        bootstrap: resamples over days for the intervals (0 = none).
        level: the intervals' coverage (0.9 = 5th to 95th percentile).
        min_visits: reward states seen fewer times are left out of rankings and summaries.
        seed: seeds the bootstrap.
        utc_offset_hours: fixes local time (None: the timestamps' own zones).
        persona: if the export was made by ``simulate``, the persona whose true reward the
            metrics compare with (used after fitting only).
    """

    method: str = "mce"
    rules: str | None = None
    groups: tuple[str, ...] = ()
    step_minutes: float = 1.0
    edges: tuple[float, ...] = DEFAULT_EDGES
    hour_blocks: int = 1
    session_gap_minutes: float = 15.0
    gamma: float = 0.95
    l2: float = 1e-4
    bootstrap: int = 50
    level: float = 0.9
    min_visits: int = 20
    seed: int = 0
    utc_offset_hours: float | None = None
    persona: str | None = None

    def validate(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}; got {self.method!r}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1); got {self.gamma}")
        if self.bootstrap < 0 or self.min_visits < 0:
            raise ValueError("bootstrap and min_visits must be >= 0")
        if not 0.0 < self.level < 1.0:
            raise ValueError(f"level must be in (0, 1); got {self.level}")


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
    timeline = build_timeline(
        buckets,
        rules=rules,
        groups=gmap,
        step=60.0 * config.step_minutes,
        session_gap=60.0 * config.session_gap_minutes,
        utc_offset_hours=config.utc_offset_hours,
    )
    space = ActivitySpace(gmap.names, config.step_minutes, tuple(config.edges), config.hour_blocks)
    data = observe(timeline, space)
    if data.states.size == 0:
        raise ValueError("the timeline has no pair of consecutive steps to learn from")
    mdp = build_mdp(data, config.gamma)
    counts = transition_counts_of(data)
    theta = fit_reward(mdp, space, counts, config.method, l2=config.l2)
    rs = space.reward_state_of()
    visits = np.bincount(rs, weights=data.visits, minlength=space.n_reward_states).astype(
        np.float64
    )
    well = visits >= config.min_visits
    theta_c = centre(theta, well)

    boot = _bootstrap(data, mdp, space, config, theta, well, progress=progress)
    q = (1.0 - config.level) / 2.0
    if boot.shape[0]:
        lower = np.quantile(boot, q, axis=0)
        upper = np.quantile(boot, 1.0 - q, axis=0)
    else:
        lower = upper = np.full_like(theta_c, np.nan)

    n_sa = counts.sum(axis=2)
    policy = estimate_policy(n_sa)
    model_policy = mce_soft_vi(mdp.P, space.features() @ theta, mdp.gamma).pi
    truth = None
    if config.persona is not None:
        persona = get_persona(config.persona)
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
    step: Callable[[], None] = lambda: None  # noqa: E731
    ctx: Any = None
    if progress:
        from rich.progress import Progress

        ctx = Progress(transient=True)
        ctx.start()
        task = ctx.add_task("bootstrap over days", total=B)

        def step() -> None:
            ctx.advance(task)

    try:
        for b in range(B):
            pick = rng.integers(0, days.size, size=days.size)
            w = np.bincount(pick, minlength=days.size).astype(np.float64)[day_idx]
            counts = transition_counts_of(data, w)
            th = fit_reward(mdp, space, counts, config.method, l2=config.l2, theta0=theta)
            out[b] = centre(th, well)
            step()
    finally:
        if ctx is not None:
            ctx.stop()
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
    }
    minutes = np.bincount(tl.group, minlength=sp.n_groups) * sp.step_minutes
    for g, name in enumerate(sp.groups):
        m[f"minutes_{name}"] = float(minutes[g])
    for i, n in enumerate(names):
        key = n.replace(" ", "_").replace("+", "plus")
        m[f"reward_{key}"] = float(res.theta[i])
        m[f"reward_{key}_lower"] = float(res.lower[i])
        m[f"reward_{key}_upper"] = float(res.upper[i])
        m[f"visits_{key}"] = int(res.visits[i])
    if res.truth is not None:
        t, e = res.truth[well], res.theta[well]
        m["spearman_true"] = spearman(e, t) if e.size > 1 else None
        m["pearson_true"] = pearson(e, t) if e.size > 1 else None
        m["max_abs_error_true"] = float(np.max(np.abs(e - t))) if e.size else float("nan")
        if res.config.bootstrap:
            inside = (res.truth >= res.lower) & (res.truth <= res.upper)
            m["interval_coverage_true"] = float(inside[well].mean()) if well.any() else float("nan")
        m["n_states_compared"] = int(well.sum())
    return m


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


def summarize(res: AnalysisResult) -> str:
    """Plain-language sentences about the first group (work) and the second (the break)."""
    sp, tl = res.space, res.timeline
    K, H = sp.n_buckets, sp.hour_blocks
    labels = sp.bucket_labels()
    well = res.visits >= res.config.min_visits
    th = res.theta.reshape(sp.n_groups, K, H).mean(axis=2)
    ok = np.asarray(well.reshape(sp.n_groups, K, H).any(axis=2), dtype=bool)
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
            f"The median {brk} break between two {work} stretches lasts {_minutes(med_break)}, "
            f"after which {work} starts again from its fresh state ({labels[0]} min, "
            f"reward {th[0, 0]:+.2f})."
        )
    if res.metrics.get("spearman_true") is not None:
        lines.append(
            f"Against the persona's true reward: Spearman {res.metrics['spearman_true']:.3f} over "
            f"{res.metrics['n_states_compared']} states"
            + (
                f", {100 * res.metrics['interval_coverage_true']:.0f}% of intervals cover "
                "the truth."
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
    return d
