"""The activity run folder: config.json, metrics.json, figures and report.md, written atomically."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from irlkit._io import atomic_dir, atomic_write_text, to_json, write_json
from irlkit._run_folder import write_manifest
from irlkit.activity.fit import AnalysisResult, config_dict
from irlkit.activity.summary import break_effect, devices_sentence, previous_profile

__all__ = [
    "BREAK_FIGURE",
    "FIGURES",
    "GROUP_COLOURS",
    "INTERVAL_NAMES",
    "METHOD_NOTES",
    "break_figure",
    "figures",
    "group_colour",
    "policy_figure",
    "report_markdown",
    "reward_figure",
    "switch_counts",
    "time_figure",
    "wilson",
    "write_run",
]

FIGURES = ("reward.png", "policy.png", "time.png")
#: Written too when the space carries the previous stretch (``break_edges``).
BREAK_FIGURE = "break.png"


#: How each kind of interval is named in figures and reports.
INTERVAL_NAMES = {"profile": "profile-likelihood", "bootstrap": "bootstrap"}

#: The one colour table of the figures: group ``g`` is drawn in ``GROUP_COLOURS[g % 10]`` in
#: every figure (matplotlib's ten default colours, named so that no figure's own cycle decides).
GROUP_COLOURS = tuple(f"C{i}" for i in range(10))


def group_colour(g: int) -> str:
    """The colour of group ``g`` in every figure (:data:`GROUP_COLOURS`)."""
    return GROUP_COLOURS[g % len(GROUP_COLOURS)]


#: The report's closing note on each method.
METHOD_NOTES = {
    "mce": "The MCE method (maximum causal entropy) finds the reward under which the observed "
    "switching is the soft-optimal policy, by maximum likelihood with a Gaussian prior on the "
    "rewards.",
    "maxent": "The MaxEnt method (Ziebart 2008) finds the reward under which the observed "
    "steps are most likely in a maximum-entropy distribution over paths, with a Gaussian prior "
    "on the rewards.",
    "lp": "The LP method uses the most likely action in each state as a deterministic expert.",
}


def _by_group_bucket(res: AnalysisResult, values: np.ndarray) -> np.ndarray:
    """``(G, K)`` mean of a reward-state array over hour blocks (plain) and previous-stretch
    buckets (weighted by visits), ignoring NaN (all-NaN cells give NaN)."""
    sp = res.space
    g, k, p, _h = sp.reward_index()
    gk = g * sp.n_buckets + k
    n = sp.n_groups * sp.n_buckets
    w = np.where(p < 0, 1.0, res.visits)
    ok = np.isfinite(values) & (w > 0)
    num = np.bincount(gk[ok], weights=(w * values)[ok], minlength=n)
    den = np.bincount(gk[ok], weights=w[ok], minlength=n)
    out = np.full(n, np.nan)
    np.divide(num, den, out=out, where=den > 0)
    return out.reshape(sp.n_groups, sp.n_buckets)


def reward_figure(res: AnalysisResult) -> Figure:
    """Reward by group and stretch bucket, with intervals (and the truth if known); buckets seen
    fewer than ``min_visits`` times are marked "not enough data" at the foot of the plot."""
    sp = res.space
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(sp.n_buckets)
    # States seen fewer than min_visits times are not drawn: their reward is the L2 prior's.
    # Hour blocks and previous-stretch buckets are averaged (see break.png for the latter).
    seen = res.well
    masked = [np.where(seen, a, np.nan) for a in (res.theta, res.lower, res.upper)]
    th, lo, hi = (_by_group_bucket(res, a) for a in masked)
    truth = None if res.truth is None else _by_group_bucket(res, np.where(seen, res.truth, np.nan))
    foot = ax.get_xaxis_transform()  # x in data, y in axes fraction
    g_of, k_of, _p, _h = sp.reward_index()
    cell_visits = np.bincount(g_of * sp.n_buckets + k_of, weights=res.visits, minlength=th.size)
    visited = cell_visits.reshape(th.shape) > 0
    unseen_drawn = False
    for g, name in enumerate(sp.groups):
        off = (g - (sp.n_groups - 1) / 2) * 0.12
        has = np.isfinite(th[g])
        color = group_colour(g)
        if has.any():
            # The full-data estimate can sit outside a percentile interval: clip the bars at 0.
            yerr = np.vstack([th[g] - lo[g], hi[g] - th[g]])
            yerr = np.where(np.isfinite(yerr), np.maximum(yerr, 0.0), 0.0)
            ax.errorbar(x + off, th[g], yerr=yerr, marker="o", capsize=3, label=name, color=color)
            if truth is not None:
                ax.plot(x + off, truth[g], "kx", ms=6)
        rare = ~has & visited[g]  # seen, but too rarely for an estimate; never-seen: not drawn
        if rare.any():
            ax.plot(
                x[rare] + off,
                np.full(int(rare.sum()), 0.03),
                "o",
                mfc="none",
                color=color,
                transform=foot,
                label=None if unseen_drawn else f"not enough data (< {res.config.min_visits})",
            )
            unseen_drawn = True
    ax.set_xticks(x, sp.bucket_labels())
    ax.set_xlabel("minutes in the current stretch")
    ax.set_ylabel(f"reward per step (centred; states seen >= {res.config.min_visits} times)")
    level = int(100 * res.config.level)
    kind = INTERVAL_NAMES[res.config.interval_method]
    shown = np.isfinite(res.lower[seen]).any() if seen.any() else False
    title = f"Recovered reward ({res.config.method}), " + (
        f"{level}% {kind} intervals" if shown else f"no {kind} intervals"
    )
    ax.set_title(title + (" ; x = truth" if res.truth is not None else ""), fontsize=9)
    ax.axhline(0.0, color="0.8", lw=0.8)
    _legend(ax, fontsize=8)
    return fig


def _legend(ax: Any, **kw: Any) -> None:
    """A legend of the labelled artists (none when nothing labelled was drawn)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, **kw)


def wilson(k: np.ndarray, n: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of ``k`` successes in ``n`` trials at ``level`` (NaN for n = 0)."""
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + level / 2.0))
    n = np.asarray(n, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.asarray(k, dtype=np.float64) / n
        d = 1.0 + z * z / n
        c = (p + z * z / (2 * n)) / d
        h = z / d * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return np.clip(c - h, 0.0, 1.0), np.clip(c + h, 0.0, 1.0)


def switch_counts(res: AnalysisResult, group: int) -> tuple[np.ndarray, np.ndarray]:
    """``(M,)`` steps observed in ``group`` at each stretch length (pooled over hour blocks and
    previous-stretch buckets) that have a next step, and how many of them switch away: the
    observed counts, unsmoothed."""
    sp = res.space
    g, m, _h = sp.decode()
    d = res.data
    at = g[d.states] == group
    steps = np.bincount(m[d.states[at]], minlength=sp.n_minutes)
    switched = np.bincount(m[d.states[at & (d.actions != group)]], minlength=sp.n_minutes)
    return steps.astype(np.int64), switched.astype(np.int64)


def policy_figure(res: AnalysisResult) -> Figure:
    """Probability of switching away from each group by minutes in the stretch.

    Top: the observed rates (switches / steps, unsmoothed): per stretch bucket (a segment with
    its Wilson band and its ``switches/steps`` count) where the bucket was seen ``min_visits``
    times, and per minute (points) where that minute was; the soft-optimal model's rate only
    over the minutes observed in those buckets. Bottom: the steps observed at each length."""
    sp = res.space
    g, m, _h = sp.decode()
    M = sp.n_minutes
    n_s = np.bincount(res.data.states, minlength=sp.n_states).astype(np.float64)
    fig = Figure(figsize=(7, 5), layout="constrained")
    ax, axn = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    minutes = np.arange(M) * sp.step_minutes
    bucket = sp.bucket_of_steps(np.arange(M))
    lo_edge = np.asarray(sp.edges, dtype=np.float64)
    hi_edge = np.append(lo_edge[1:], M * sp.step_minutes)
    n_min, level = max(res.config.min_visits, 1), res.config.level
    for gi, name in enumerate(sp.groups):
        color = group_colour(gi)
        steps, switched = switch_counts(res, gi)
        if steps.any():
            axn.step(minutes, steps, where="mid", color=color, lw=1)
        k_steps = np.bincount(bucket, weights=steps, minlength=sp.n_buckets).astype(np.int64)
        k_switch = np.bincount(bucket, weights=switched, minlength=sp.n_buckets).astype(np.int64)
        k_seen = k_steps >= n_min
        labelled = False
        for k in np.flatnonzero(k_seen):
            rate = k_switch[k] / k_steps[k]
            lo, hi = wilson(k_switch[k : k + 1], k_steps[k : k + 1], level)
            span = (lo_edge[k], hi_edge[k])
            ax.fill_between(span, lo[0], hi[0], color=color, alpha=0.15, lw=0)
            ax.plot(span, (rate, rate), "-", color=color, lw=2,
                    label=None if labelled else f"{name} (observed, per bucket)")  # fmt: skip
            ax.annotate(f"{k_switch[k]}/{k_steps[k]}", (sum(span) / 2, hi[0]), fontsize=6,
                        ha="center", va="bottom", color=color)  # fmt: skip
            labelled = True
        seen = steps >= n_min
        if seen.any():
            rate = switched[seen] / steps[seen]
            lo, hi = wilson(switched[seen], steps[seen], level)
            yerr = np.maximum(np.vstack([rate - lo, hi - rate]), 0.0)  # rounding at 0 and 1
            ax.errorbar(
                minutes[seen], rate, yerr=yerr, fmt="o", ms=3,
                lw=0.6, color=color, label=f"{name} (observed)",
            )  # fmt: skip
        observed = k_seen[bucket] & (steps > 0)
        if res.fitted and observed.any():
            # pooled over hour blocks and previous-stretch buckets, weighted by visits
            sel = g == gi
            w = n_s[sel] + 1e-12
            stay = np.bincount(m[sel], weights=res.model_policy[sel, gi] * w, minlength=M)
            mod = 1.0 - stay / np.bincount(m[sel], weights=w, minlength=M)
            ax.plot(minutes, np.where(observed, mod, np.nan), "--", color=color, lw=1,
                    label=f"{name} (model)")  # fmt: skip
    ax.set_ylabel("P(switch at the next step)")
    ax.set_title(
        f"Switching: observed ({int(100 * level)}% Wilson intervals; where seen >= {n_min} "
        "times) and the model's",
        fontsize=9,
    )
    _legend(ax, fontsize=7, ncol=2)
    axn.set_yscale("symlog", linthresh=10)
    axn.set_ylabel("steps seen", fontsize=8)
    axn.axhline(n_min, color="0.6", lw=0.8, ls="--")
    axn.set_xlabel("minutes in the current stretch")
    return fig


def break_figure(res: AnalysisResult) -> Figure:
    """The reward of each group's first stretch bucket(s) by the length of the stretch before
    (for Work: the break before it), with the shown kind of intervals where they exist (and
    the truth if known); each group in its colour, the first bucket solid."""
    sp = res.space
    prev = sp.break_labels()
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(sp.n_previous)
    labels = sp.bucket_labels()
    n_lines = sp.n_groups * sp.break_span
    for i, (gi, k) in enumerate((gi, k) for gi in range(sp.n_groups) for k in range(sp.break_span)):
        prof = previous_profile(res, gi, k)
        off = (i - (n_lines - 1) / 2) * 0.08
        if not prof.seen.any():
            continue  # nothing seen min_visits times: no line, no legend entry
        yerr = np.vstack([prof.value - prof.lower, prof.upper - prof.value])
        yerr = np.where(np.isfinite(yerr), np.maximum(yerr, 0.0), 0.0)
        ax.errorbar(
            x + off,
            prof.value,
            yerr=yerr,
            marker="osD^v"[k % 5],
            capsize=3,
            lw=2.0 if gi == 0 else 1.0,
            ls="-" if k == 0 else "--",
            color=group_colour(gi),
            label=f"{sp.groups[gi]} {labels[k]} min",
        )
        if prof.truth is not None:
            ax.plot(x + off, prof.truth, "kx", ms=6)
    ax.set_xticks(x, prev)
    ax.set_xlabel(
        f"minutes of the stretch before (for Work: the break); a session start counts as {prev[-1]}"
    )
    ax.set_ylabel(f"reward per step (centred; states seen >= {res.config.min_visits} times)")
    level = int(100 * res.config.level)
    kind = INTERVAL_NAMES[res.config.interval_method]
    shown = any(
        np.isfinite(previous_profile(res, gi, k).lower).any()
        for gi in range(sp.n_groups)
        for k in range(sp.break_span)
    )
    title = "First minutes of a stretch by the one before, " + (
        f"{level}% {kind} intervals" if shown else f"no {kind} intervals"
    )
    ax.set_title(title + (" ; x = truth" if res.truth is not None else ""), fontsize=9)
    ax.axhline(0.0, color="0.8", lw=0.8)
    _legend(ax, fontsize=8)
    return fig


def figures(res: AnalysisResult) -> list[tuple[str, Callable[[AnalysisResult], Figure]]]:
    """``(file name, maker)`` of the run's figures (only the time figure without a fit)."""
    if not res.fitted:
        return [(FIGURES[2], time_figure)]
    out: list[tuple[str, Callable[[AnalysisResult], Figure]]] = list(
        zip(FIGURES, (reward_figure, policy_figure, time_figure), strict=True)
    )
    if res.space.has_breaks:
        out.append((BREAK_FIGURE, break_figure))
    return out


def time_figure(res: AnalysisResult) -> Figure:
    """Minutes spent per group and local hour of day, averaged over days."""
    sp, tl = res.space, res.timeline
    days = max(np.unique(tl.day).size, 1)
    M = np.zeros((sp.n_groups, 24))
    np.add.at(M, (tl.group, tl.hour), sp.step_minutes / days)
    fig = Figure(figsize=(7, 3.5), layout="constrained")
    ax = fig.add_subplot()
    bottom = np.zeros(24)
    for gi, name in enumerate(sp.groups):
        if M[gi].any():  # a group without time draws nothing and gets no legend entry
            ax.bar(np.arange(24), M[gi], bottom=bottom, color=group_colour(gi), label=name)
            bottom += M[gi]
    ax.set_xlabel(f"hour of day (local time, {tl.timezone}; days start at {tl.day_start})")
    ax.set_ylabel(f"minutes per day (mean over {days} day{'' if days == 1 else 's'})")
    ax.set_xticks(range(0, 24, 2))
    _legend(ax, fontsize=8)
    ax.set_title("Time spent per group and hour", fontsize=9)
    return fig


def _method_line(res: AnalysisResult) -> str:
    """What was fitted and which intervals are shown (or why none are)."""
    cfg, sp = res.config, res.space
    level = int(100 * cfg.level)
    line = _local_time(res) + " "
    line += f"Method: `{cfg.method}` (discount {cfg.gamma} per {sp.step_minutes:g}-minute step). "
    if res.samples.shape[0]:
        n_days = res.evidence.n_days if res.evidence is not None else 0
        line += f"{res.samples.shape[0]} bootstrap resamples over {n_days} days. "
    elif res.bootstrap_note is not None:
        line += res.bootstrap_note + " "
    else:
        line += "No bootstrap (0 resamples asked for). "
    shown = np.isfinite(res.lower[res.well]).any() if res.well.any() else False
    kind = INTERVAL_NAMES[cfg.interval_method]
    if shown:
        line += f"The figures and the table below show the {kind} intervals ({level}%)"
        eff = break_effect(res) if res.fitted else None
        in_summary = eff is not None and np.isfinite(eff.lower).any()
        line += ", as the summary does for the break lengths." if in_summary else "."
    else:
        line += f"No {kind} intervals are shown."
    return line


def _local_time(res: AnalysisResult) -> str:
    """Which clock the hours and days are on."""
    tl = res.timeline
    return (
        (
            f"Hours and days are local time in {tl.timezone}; a day starts at {tl.day_start} "
            f"({_plural(tl.n_days, 'day')} with activity)."
        )
        + (" " + devices if (devices := devices_sentence(tl)) else "")
        + _uncategorised(res)
    )


def _uncategorised(res: AnalysisResult) -> str:
    """How much of the last group (Other) no rule matched, apart from a rule's own Other."""
    tl = res.timeline
    unc, rule = tl.minutes_uncategorised, tl.minutes_other_rule
    if unc + rule <= 0:
        return ""
    return (
        f" {tl.groups[-1]} holds {unc + rule:g} minutes: {unc:g} that no rule matched "
        f"(uncategorised; `irlkit activity uncategorised EXPORT` lists their apps and sites) "
        f"and {rule:g} that a rule put there."
    )


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def report_markdown(res: AnalysisResult) -> str:
    """``report.md``: the verdict when nothing was fitted; else what was run, the summary,
    figures and the reward table (states seen fewer than ``min_visits`` times: "not enough
    data")."""
    if not res.fitted:
        return "\n".join(
            [
                *_opening(res, f"**Verdict.** {res.verdict}", "", _local_time(res)),
                *_metrics_block(res),
                "Notes: titles and URLs were used only to categorise events; no output contains "
                "them.",
                "",
            ]
        )
    sp = res.space
    names = sp.reward_state_names()
    well = res.well
    never = res.visits == 0
    kinds = [k for k in ("profile", "bootstrap") if np.isfinite(getattr(res, f"{k}_lower")).any()]
    lines = [
        *_opening(res, _method_line(res)),
        "## Reward by state",
        "",
        "Rewards are per step, centred on the states seen at least "
        f"{res.config.min_visits} times (a state reward is identified only up to a constant); "
        "the others have not enough data for an estimate"
        + (
            f"; the {_plural(int(never.sum()), 'state')} never visited "
            f"{'is' if never.sum() == 1 else 'are'} not listed. "
            if never.any()
            else ". "
        )
        + (
            "Profile-likelihood intervals are computed for those states only; an open one "
            "reached the search box on a side the data barely constrain."
            if "profile" in kinds
            else ""
        ),
        "",
        "| state | visits | reward |"
        + "".join(f" {INTERVAL_NAMES[k]} interval |" for k in kinds)
        + (" truth |" if res.truth is not None else ""),
        "| --- | ---: | ---: |"
        + " --- |" * len(kinds)
        + (" ---: |" if res.truth is not None else ""),
    ]
    for i, n in enumerate(names):
        if never[i]:
            continue  # never visited: nothing to say, not listed
        if not well[i]:
            row = f"| {n} | {int(res.visits[i])} | not enough data |" + " - |" * len(kinds)
        else:
            row = f"| {n} | {int(res.visits[i])} | {res.theta[i]:+.3f} |"
            for k in kinds:
                lo, hi = getattr(res, f"{k}_lower")[i], getattr(res, f"{k}_upper")[i]
                cell = f"[{lo:+.3f}, {hi:+.3f}]" if np.isfinite(lo) else "-"
                if k == "profile" and res.profile_open[i]:
                    cell += " (open)"
                row += f" {cell} |"
        if res.truth is not None:
            row += f" {res.truth[i]:+.3f} |"
        lines.append(row)
    lines += ["", *_metrics_block(res)]
    lines += [
        "Notes: titles and URLs were used only to categorise events; no output contains them.",
        METHOD_NOTES[res.config.method],
        "",
    ]
    return "\n".join(lines)


def _opening(res: AnalysisResult, *intro: str) -> list[str]:
    """The report's title, ``intro``, the summary and the figures."""
    lines = ["# Activity IRL report", "", *intro, "", "## Summary", "", res.summary, ""]
    lines += ["## Figures", ""]
    return lines + [
        line for name, _ in figures(res) for line in (f"![{name[:-4]}](figures/{name})", "")
    ]


def _metrics_block(res: AnalysisResult) -> list[str]:
    """The report's ``## Metrics`` section: the metrics but the per-state ones, as JSON."""
    return ["## Metrics", "", "```json", to_json(_short_metrics(res.metrics)).strip(), "```", ""]


def _short_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in metrics.items() if not k.startswith(("reward_", "visits_"))}


def write_run(
    res: AnalysisResult,
    out: str | os.PathLike[str],
    *,
    inputs: list[str],
    overwrite: bool = False,
) -> Path:
    """Write the run folder ``out`` (built under a temporary name, then renamed)."""
    from irlkit import __version__

    out = Path(out)
    with atomic_dir(out, overwrite=overwrite) as tmp:
        cfg = {
            "command": "activity",
            "inputs": inputs,
            "version": __version__,
            **config_dict(res.config),
        }
        if cfg["timezone"] is None and cfg["utc_offset_hours"] is None:
            cfg["timezone"] = res.timeline.timezone  # the zone used: the machine's, by name
        write_json(tmp / "config.json", cfg)
        write_json(tmp / "metrics.json", res.metrics)
        figs = tmp / "figures"
        figs.mkdir()
        for name, make in figures(res):
            make(res).savefig(figs / name, dpi=110)
        atomic_write_text(tmp / "report.md", report_markdown(res))
        write_manifest(tmp)  # what irlkit wrote: --overwrite replaces nothing else
    return out
