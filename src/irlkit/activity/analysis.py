"""The activity analysis: export -> timeline -> activity MDP -> reward (MaxEnt, MCE or LP) with
intervals (:mod:`irlkit.activity.fit`) -> metrics and a plain-language summary
(:mod:`irlkit.activity.summary`)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from irlkit._arrays import FloatArray
from irlkit.activity.categories import GroupMap, default_rules, load_rules
from irlkit.activity.evidence import distinct_resamples, evidence_of, thin_data_verdict
from irlkit.activity.export import Bucket, load_export
from irlkit.activity.fit import (
    AnalysisConfig,
    AnalysisResult,
    bootstrap_days,
    centre,
    fit_reward,
    per_step_l2,
    reward_profile_intervals,
)
from irlkit.activity.model import (
    ActivitySpace,
    build_mdp,
    estimate_policy,
    observe,
    transition_counts_of,
)
from irlkit.activity.personas import get_persona
from irlkit.activity.summary import break_effect, summarize
from irlkit.activity.timeline import build_timeline
from irlkit.irl.maxent import mce_soft_vi
from irlkit.metrics import pearson, spearman

__all__ = ["analyze", "analyze_buckets"]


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
    foreground = timeline.all_foreground_active
    truth_theta = _persona_truth(config, space)
    mdp = build_mdp(data, config.gamma)
    counts = transition_counts_of(data)
    rs = space.reward_state_of()
    visits = np.bincount(rs, weights=data.visits, minlength=space.n_reward_states).astype(
        np.float64
    )
    well = visits >= config.min_visits
    ev = evidence_of(timeline, space)
    policy = estimate_policy(counts.sum(axis=2))
    nan = np.full(space.n_reward_states, np.nan)
    verdict = thin_data_verdict(ev, space, config.min_days, config.min_visits)
    if verdict is not None:
        res = AnalysisResult(
            config, space, timeline, data, mdp, nan, nan, nan, visits, policy,
            np.full_like(policy, np.nan), None, bootstrap_lower=nan, bootstrap_upper=nan,
            profile_lower=nan, profile_upper=nan, profile_open=np.zeros(nan.shape, dtype=bool),
            evidence=ev, verdict=verdict, all_foreground_active=foreground,
        )  # fmt: skip
        res.metrics = _metrics(res, buckets)
        res.summary = summarize(res)
        return res
    theta = fit_reward(mdp, space, counts, config.method, l2=per_step_l2(config.l2, counts))
    theta_c = centre(theta, well)

    note = _bootstrap_note(config, ev.n_days)
    if note is not None:
        boot = np.zeros((0, space.n_reward_states))
    else:
        boot = bootstrap_days(data, mdp, space, config, theta, well, progress=progress)
    q = (1.0 - config.level) / 2.0
    if boot.shape[0]:
        b_lower = np.quantile(boot, q, axis=0)
        b_upper = np.quantile(boot, 1.0 - q, axis=0)
    else:
        b_lower = b_upper = nan
    p_lower, p_upper = nan.copy(), nan.copy()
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

    model_policy = mce_soft_vi(mdp.P, space.features() @ theta, mdp.gamma).pi
    truth = None if truth_theta is None else centre(truth_theta, well)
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
        evidence=ev,
        bootstrap_note=note,
        all_foreground_active=foreground,
    )
    res.metrics = _metrics(res, buckets)
    res.summary = summarize(res)
    return res


def _bootstrap_note(config: AnalysisConfig, n_days: int) -> str | None:
    """Why bootstrap intervals asked for are not computed: too few days (None: they are)."""
    if not config.bootstrap or n_days >= config.min_bootstrap_days:
        return None
    return (
        f"Bootstrap intervals are not shown: the data span {n_days} "
        f"day{'' if n_days == 1 else 's'}, and resampling days needs at least "
        f"{config.min_bootstrap_days} ({n_days} days have only "
        f"{distinct_resamples(n_days)} distinct resamples)."
    )


def _persona_truth(config: AnalysisConfig, space: ActivitySpace) -> FloatArray | None:
    """The true reward of ``config.persona`` (None without), checked against the space."""
    if config.persona is None:
        return None
    persona = get_persona(config.persona)
    if persona.space.break_edges != space.break_edges:
        want, have = persona.space.break_edges, space.break_edges
        raise ValueError(
            f"persona {config.persona!r} is defined with break_edges={_edges(want)}; "
            f"this analysis has break_edges={_edges(have)}"
        )
    if persona.space != space:
        raise ValueError(
            f"persona {config.persona!r} is defined on {persona.space}; the analysis uses {space}"
        )
    return persona.theta()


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
        "fitted": res.fitted,
        "verdict": res.verdict,
        "bootstrap_resamples": int(res.samples.shape[0]),
        "bootstrap_note": res.bootstrap_note,
        "all_foreground_active": res.all_foreground_active,
        "minutes_uncategorised": tl.minutes_uncategorised,
        "n_events_dropped": tl.n_dropped,  # dated outside 1990 .. now + 1 day: left out
        "n_events_clipped": tl.n_clipped,  # lasting over a day: cut to one day
        "timezone": tl.timezone,  # the zone hours and days are in (the machine's by default)
        "day_start": tl.day_start,
        "devices": [
            {"name": d.name, "minutes": float(mins), "buckets": list(d.buckets), "idle": d.source}
            for d, mins in zip(tl.devices, tl.minutes_by_device, strict=True)
        ],
        "minutes_without_afk": tl.minutes_without_afk,
    }
    ev = res.evidence
    if ev is not None:
        m["n_switches"] = ev.n_switches
    minutes = np.bincount(tl.group, minlength=sp.n_groups) * sp.step_minutes
    for g, name in enumerate(sp.groups):
        m[f"minutes_{name}"] = float(minutes[g])
        if ev is not None:
            m[f"stretches_{name}"] = int(ev.stretches[g])
    nan = float("nan")
    for i, n in enumerate(names):
        key = n.replace(" ", "_").replace("+", "plus")
        # a state seen fewer than min_visits times has no estimate: null, never a number
        ok = bool(well[i])
        m[f"reward_{key}"] = float(res.theta[i]) if ok else nan
        m[f"reward_{key}_lower"] = float(res.lower[i]) if ok else nan
        m[f"reward_{key}_upper"] = float(res.upper[i]) if ok else nan
        for kind in ("bootstrap", "profile"):
            lo, hi = getattr(res, f"{kind}_lower")[i], getattr(res, f"{kind}_upper")[i]
            m[f"reward_{key}_{kind}_lower"] = float(lo) if ok else nan
            m[f"reward_{key}_{kind}_upper"] = float(hi) if ok else nan
        m[f"visits_{key}"] = int(res.visits[i])
    if res.truth is not None and res.fitted:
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
    eff = break_effect(res) if res.fitted else None
    if eff is not None:
        m["break_restores_minutes"] = eff.minutes
        if eff.truth is not None:
            m["break_restores_minutes_true"] = eff.minutes_true
    return m


def analyze(
    paths: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    config: AnalysisConfig,
    *,
    progress: bool = False,
) -> AnalysisResult:
    """Load export file(s) and run :func:`analyze_buckets`."""
    return analyze_buckets(load_export(paths), config, progress=progress)


def _edges(edges: Sequence[float] | None) -> str:
    return "None" if edges is None else "(" + ", ".join(f"{x:g}" for x in edges) + ")"
