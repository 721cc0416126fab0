"""The prose summary of a fitted activity analysis and the break effect it reports (how long a
break must be before starting work is worth its best)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from irlkit._arrays import FloatArray
from irlkit.activity.evidence import Evidence, evidence_of
from irlkit.activity.fit import AnalysisResult
from irlkit.activity.model import ActivitySpace
from irlkit.activity.timeline import Timeline

__all__ = [
    "NO_AFK",
    "RESTORE_FRACTION",
    "BreakEffect",
    "PreviousProfile",
    "break_effect",
    "devices_sentence",
    "previous_profile",
    "summarize",
]


#: A previous-stretch bucket "restores" work if starting work after it is worth within this
#: fraction of the reward's range (over the states seen min_visits times) of the best bucket's,
#: or, with a bootstrap, if the interval of its difference from the best reaches 0.
RESTORE_FRACTION = 0.1


@dataclass(frozen=True)
class BreakEffect:
    """The reward of the first stretch bucket of the first group (Work) by previous-stretch
    bucket ``p`` (P,): ``value`` (visit-weighted over hour blocks), ``lower``/``upper`` (the
    shown intervals of :class:`PreviousProfile`, NaN without), ``visits``, ``seen`` (visited
    ``min_visits`` times), ``restores`` (about the best: see :data:`RESTORE_FRACTION`),
    ``first`` the shortest seen bucket that restores (None if fewer than two are seen) and
    ``minutes`` its lower edge; the same from the truth (``truth``, ``first_true``,
    ``minutes_true``; "about its best" is within the fraction there) when a persona is
    compared."""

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
    over hour blocks, NaN where unseen), ``lower``/``upper`` the intervals of the kind the
    analysis shows (``kind``): bootstrap percentiles of the same average, or the profile
    interval of the one reward state the average is over (NaN where it is over several, or
    without intervals), ``truth`` (or None), ``visits`` of the states seen ``min_visits``
    times, ``seen``, and ``weights`` (P, R) the average's weights on the reward states."""

    value: FloatArray
    lower: FloatArray
    upper: FloatArray
    truth: FloatArray | None
    visits: FloatArray
    seen: NDArray[np.bool_]
    weights: FloatArray
    kind: str = "bootstrap"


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
    kind = res.config.interval_method
    if kind == "profile" and res.profile_lower.size:
        one = np.count_nonzero(A, axis=1) == 1  # the average is one state's reward
        state = np.argmax(A, axis=1)
        lower = np.where(seen & one, res.profile_lower[state], np.nan)
        upper = np.where(seen & one, res.profile_upper[state], np.nan)
    elif kind == "bootstrap" and res.samples.shape[0]:
        q = (1.0 - res.config.level) / 2.0
        sv = res.samples @ A.T  # (B, P)
        lower = np.where(seen, np.quantile(sv, q, axis=0), np.nan)
        upper = np.where(seen, np.quantile(sv, 1.0 - q, axis=0), np.nan)
    truth = None if res.truth is None else np.where(seen, A @ res.truth, np.nan)
    return PreviousProfile(value, lower, upper, truth, visits, seen, A, kind)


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
            f"different lengths ({', '.join(prev)} min; {int(np.count_nonzero(eff.seen))} of "
            f"them were) to tell how long a break must be."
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
    n_best = _n(eff.visits[int(np.nanargmax(eff.value))], "minute")

    def worth(i: int) -> str:
        minutes = _n(eff.visits[i], "minute")
        return f"{eff.value[i]:+.2f}{_interval(eff, i)} after {prev[i]} min ({minutes})"

    b = int(np.nanargmax(eff.value))
    shorter = [int(i) for i in seen if i < f]
    longer_bad = [int(i) for i in seen if i > f and not eff.restores[i]]
    rare = [prev[i] for i in range(f) if not eff.seen[i]]
    told = [i for i in shorter + longer_bad if _below(eff, i, b)]  # worth less: said
    untold = [i for i in shorter + longer_bad if i not in told]
    if not shorter and not rare and not longer_bad:
        text = (
            f"How long the break was does not change the value of starting {work}: after every "
            f"break length seen ({', '.join(prev[i] for i in seen)} min) its first {first_lab} "
            f"minutes are worth about its best ({best:+.2f} per minute, {n_best})"
        )
    else:
        text = (
            f"Starting {work} after a break of "
            + (f"{prev[f]} minutes" if longer_bad else f"at least {eff.minutes:g} minutes")
            + f" is worth about its best ({best:+.2f}{_interval(eff, b)} per minute in its "
            f"first {first_lab} minutes, {n_best})"
        )
        if low := [i for i in shorter if i in told]:
            text += "; after shorter breaks it is worth less: " + ", ".join(worth(i) for i in low)
        if low := [i for i in longer_bad if i in told]:
            text += "; after longer ones less again: " + ", ".join(worth(i) for i in low)
        if untold:
            text += "; " + _untold(res, eff, [worth(i) for i in untold])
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


def _below(eff: BreakEffect, i: int, best: int) -> bool:
    """Whether bucket ``i``'s interval lies wholly below the best bucket's (they do not
    overlap): only then is it said to be worth less."""
    lo, hi = eff.lower, eff.upper
    ok = np.isfinite([hi[i], lo[best]]).all()
    return bool(ok and hi[i] < lo[best])


def _interval(eff: BreakEffect, i: int) -> str:
    """`` [-0.12, +0.30]``: bucket ``i``'s interval ("" without)."""
    if not (np.isfinite(eff.lower[i]) and np.isfinite(eff.upper[i])):
        return ""
    return f" [{eff.lower[i]:+.2f}, {eff.upper[i]:+.2f}]"


def _untold(res: AnalysisResult, eff: BreakEffect, worths: list[str]) -> str:
    """The clause for break lengths whose value the intervals do not tell from the best's."""
    level = round(100 * res.config.level)
    if not np.isfinite(eff.lower).any():
        return (
            f"without {level}% intervals of these values the data do not tell them apart from "
            "it: " + ", ".join(worths)
        )
    return (
        f"the data do not tell these apart from it, their {level}% intervals overlapping its "
        "best's: " + ", ".join(worths)
    )


def _n(count: float, word: str, plural: str | None = None) -> str:
    """``"1 minute"``, ``"3 minutes"``."""
    c = round(float(count))
    return f"{c} {word if c == 1 else (plural or word + 's')}"


def _minutes(x: float) -> str:
    return f"{x:.0f} minute" + ("" if round(x) == 1 else "s")


def _by_bucket(
    theta: FloatArray, visits: FloatArray, well: NDArray[np.bool_], sp: ActivitySpace
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """``(G, K)`` reward per group and stretch bucket over its ``well`` states (the mean over
    hour blocks; over the previous-stretch buckets weighted by visits; NaN where none is
    ``well``), whether any of its states is ``well``, and the visits of those states."""
    g, k, p, _h = sp.reward_index()
    gk = g * sp.n_buckets + k
    n = sp.n_groups * sp.n_buckets
    w = np.where(well, np.where(p < 0, 1.0, visits + 1e-12), 0.0)
    num = np.bincount(gk, weights=w * np.where(well, theta, 0.0), minlength=n)
    den = np.bincount(gk, weights=w, minlength=n)
    th = np.full(n, np.nan)
    np.divide(num, den, out=th, where=den > 0)
    ok = np.bincount(gk, weights=well.astype(np.float64), minlength=n) > 0
    seen = np.bincount(gk, weights=np.where(well, visits, 0.0), minlength=n).astype(np.float64)
    shape = (sp.n_groups, sp.n_buckets)
    return th.reshape(shape), ok.reshape(shape), seen.reshape(shape)


def _coverage(res: AnalysisResult, kind: str) -> str | None:
    """``"88% (7 of 8)"``: how many of the ``kind`` intervals cover the truth (None: none)."""
    cov = res.metrics.get(f"{kind}interval_coverage_true")
    if cov is None:
        return None
    n = int(res.metrics["n_states_compared"])
    return f"{100 * cov:.0f}% ({round(cov * n)} of {n})"


def _other_coverage(res: AnalysisResult) -> str:
    other = "bootstrap" if res.config.interval_method == "profile" else "profile"
    cov = _coverage(res, f"{other}_")
    return "" if cov is None else f" ({other}: {cov})"


#: Said when the input has no AFK data (phones): nothing tells idle time from active.
NO_AFK = "The input has no AFK data, so all foreground time is counted as active."


def devices_sentence(tl: Timeline) -> str:
    """What was merged and what has no AFK data: the devices (hostnames) with their minutes
    and buckets when there are several; :data:`NO_AFK` when no device has AFK data, else the
    devices without and their share of the minutes ("" when neither applies)."""
    parts = []
    devices, minutes = tl.devices, tl.minutes_by_device
    if len(devices) > 1:
        items = [
            f"{d.label} ({m:g} minutes; bucket{'' if len(d.buckets) == 1 else 's'} "
            f"{', '.join(d.buckets)})"
            for d, m in zip(devices, minutes, strict=True)
        ]
        parts.append(
            f"The input merges {len(devices)} devices (each step is counted once, for the device "
            f"in front): {_and(items)}."
        )
    if tl.all_foreground_active:
        parts.append(NO_AFK)
    elif (none := tl.minutes_without_afk) > 0:
        names = [d.label for d in devices if d.source == "foreground"]
        one = len(names) == 1
        parts.append(
            f"{_and(names)} {'has' if one else 'have'} no AFK data, so {'its' if one else 'their'} "
            f"{none:g} of the {tl.n_steps * tl.step / 60:g} active minutes are all counted as "
            "active."
        )
    return " ".join(parts)


def _and(items: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def bounds_sentence(n_dropped: int, n_clipped: int) -> str | None:
    """What reading left out or cut (:func:`irlkit.activity.timestamps.sane_events`): events
    dated before 1990 or more than a day ahead of now dropped, durations over a day clipped;
    None when neither happened."""
    parts = []
    if n_dropped:
        parts.append(
            f"{_n(n_dropped, 'event')} dated before 1990 or after tomorrow "
            f"{'was' if n_dropped == 1 else 'were'} left out"
        )
    if n_clipped:
        parts.append(
            f"{_n(n_clipped, 'event')} lasting over a day {'was' if n_clipped == 1 else 'were'} "
            "cut to one day"
        )
    if not parts:
        return None
    text = " and ".join(parts)
    return text[0].upper() + text[1:] + "."


def _overview(res: AnalysisResult, ev: Evidence) -> str:
    """How much data there is: minutes, days, sessions, switches, each group's share, and the
    events reading dropped or clipped."""
    sp, tl = res.space, res.timeline
    total = ev.n_steps * sp.step_minutes
    share = ev.steps * sp.step_minutes / max(total, 1e-9)
    return (
        f"{total / 60:.1f} hours of activity ({total:g} minutes) over {_n(ev.n_days, 'day')} and "
        f"{_n(ev.n_sessions, 'session')}, with {_n(ev.n_switches, 'switch', 'switches')} between "
        "groups: "
        + ", ".join(
            f"{g} {100 * s:.0f}% ({_n(n, 'stretch', 'stretches')})"
            for g, s, n in zip(sp.groups, share, ev.stretches, strict=True)
        )
        + "."
        + (" " + devices if (devices := devices_sentence(tl)) else "")
        + (" " + bounds if (bounds := bounds_sentence(tl.n_dropped, tl.n_clipped)) else "")
    )


def _median(lengths: FloatArray, what: str, noun: str) -> str | None:
    """``"The median {what} lasts 5 minutes (of 12 {noun}es)"`` or, for one, ``"The one
    {what} lasted 5 minutes"`` (None for none)."""
    if lengths.size == 0:
        return None
    if lengths.size == 1:
        return f"The one {what} lasted {_minutes(float(lengths[0]))}"
    return (
        f"The median {what} lasts {_minutes(float(np.median(lengths)))} "
        f"(of {_n(lengths.size, noun, noun + 'es' if noun.endswith('ch') else None)})"
    )


def summarize(res: AnalysisResult) -> str:
    """Plain-language sentences about the first group (work) and the second (the break), each
    number with its count; when nothing was fitted, the verdict and the counts."""
    sp, tl = res.space, res.timeline
    ev = res.evidence if res.evidence is not None else evidence_of(tl, sp)
    if not res.fitted:
        return f"{res.verdict} {_overview(res, ev)}"
    labels = sp.bucket_labels()
    n_min = res.config.min_visits
    th, ok, seen = _by_bucket(res.theta, res.visits, res.well, sp)
    work, brk = sp.groups[0], sp.groups[1]
    lines = [_overview(res, ev)]

    def counts(k: int) -> str:
        return (
            f"{_n(seen[0, k], 'minute')} in {_n(ev.bucket_stretches[0, k], 'stretch', 'stretches')}"
        )

    w = np.flatnonzero(ok[0])
    rare = [labels[k] for k in np.flatnonzero(~ok[0])]
    if w.size >= 2:
        peak = int(w[np.argmax(th[0, w])])
        later = w[w > peak]
        text = (
            f"Staying at {work} is most rewarding {labels[peak]} minutes into a stretch "
            f"({counts(peak)})"
        )
        if later.size:
            drop = int(later[np.argmin(th[0, later])])
            if th[0, drop] < th[0, peak]:
                text += (
                    f"; after about {sp.edges[peak + 1]:g} minutes its value falls "
                    f"(from {th[0, peak]:+.2f} to {th[0, drop]:+.2f} per minute "
                    f"at {labels[drop]} min: {counts(drop)})"
                )
        if rare:
            text += (
                f"; not enough data for {', '.join(rare)} min (each seen fewer than "
                f"{n_min} minutes)"
            )
        lines.append(text + ".")
    elif w.size == 1:
        lines.append(
            f"Only one stretch bucket of {work} was seen at least {n_min} minutes "
            f"({labels[int(w[0])]} min: {counts(int(w[0]))}): not enough data to tell when "
            "staying is most rewarding."
        )
    else:
        lines.append(
            f"No stretch bucket of {work} was seen at least {n_min} minutes: not enough data "
            "to tell when staying is most rewarding."
        )
    minutes = ev.stretch_length * sp.step_minutes
    med_work = _median(minutes[ev.stretch_group == 0], f"{work} stretch", "stretch")
    if med_work is not None:
        lines.append(med_work + ".")
    brk_minutes = minutes[(ev.stretch_group == 1) & ev.between]
    between = f"{brk} break between two {work} stretches"
    med_break = _median(brk_minutes, between, "break")
    if med_break is not None:
        fresh = f"reward {th[0, 0]:+.2f}" if ok[0, 0] else "not enough data for its reward"
        lines.append(
            med_break
            + (
                "."
                if sp.has_breaks
                else f", after which {work} starts again from its fresh state ({labels[0]} min, "
                f"{fresh})."
            )
        )
    lines += _break_sentences(res, break_effect(res))
    if res.metrics.get("spearman_true") is not None:
        cov = _coverage(res, "")
        lines.append(
            f"Against the persona's true reward: Spearman {res.metrics['spearman_true']:.3f} over "
            f"{res.metrics['n_states_compared']} states"
            + (
                f", {cov} of the {res.config.interval_method} intervals cover the truth"
                + _other_coverage(res)
                + "."
                if cov is not None
                else "."
            )
        )
    return " ".join(lines)
