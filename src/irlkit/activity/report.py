"""The activity run folder: config.json, metrics.json, figures and report.md, written atomically."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from irlkit._io import atomic_dir, atomic_write_text, to_json, write_json
from irlkit.activity.analysis import AnalysisResult, config_dict, previous_profile

FIGURES = ("reward.png", "policy.png", "time.png")
#: Written too when the space carries the previous stretch (``break_edges``).
BREAK_FIGURE = "break.png"


#: How each kind of interval is named in figures and reports.
INTERVAL_NAMES = {"profile": "profile-likelihood", "bootstrap": "bootstrap"}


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
    """Reward by group and stretch bucket, with bootstrap intervals (and the truth if known)."""
    sp = res.space
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(sp.n_buckets)
    # States seen fewer than min_visits times are not drawn: their reward is the L2 prior's.
    # Hour blocks and previous-stretch buckets are averaged (see break.png for the latter).
    seen = res.visits >= res.config.min_visits
    masked = [np.where(seen, a, np.nan) for a in (res.theta, res.lower, res.upper)]
    th, lo, hi = (_by_group_bucket(res, a) for a in masked)
    for g, name in enumerate(sp.groups):
        off = (g - (sp.n_groups - 1) / 2) * 0.12
        # The full-data estimate can sit outside a percentile interval: clip the bars at 0.
        yerr = np.vstack([th[g] - lo[g], hi[g] - th[g]])
        yerr = np.where(np.isfinite(yerr), np.maximum(yerr, 0.0), 0.0)
        ax.errorbar(x + off, th[g], yerr=yerr, marker="o", capsize=3, label=name)
        if res.truth is not None:
            truth = _by_group_bucket(res, np.where(seen, res.truth, np.nan))
            ax.plot(x + off, truth[g], "kx", ms=6)
    ax.set_xticks(x, sp.bucket_labels())
    ax.set_xlabel("minutes in the current stretch")
    ax.set_ylabel(f"reward per step (centred; states seen >= {res.config.min_visits} times)")
    level = int(100 * res.config.level)
    kind = INTERVAL_NAMES[res.config.interval_method]
    title = f"Recovered reward ({res.config.method}), {level}% {kind} intervals"
    ax.set_title(title + (" ; x = truth" if res.truth is not None else ""), fontsize=9)
    ax.axhline(0.0, color="0.8", lw=0.8)
    ax.legend(fontsize=8)
    return fig


def policy_figure(res: AnalysisResult) -> Figure:
    """Probability of switching away from each group by minutes in the stretch: data and model."""
    sp = res.space
    g, m, _h = sp.decode()
    M = sp.n_minutes
    n_s = np.bincount(res.data.states, minlength=sp.n_states).astype(np.float64)
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    minutes = np.arange(M) * sp.step_minutes
    for gi, name in enumerate(sp.groups):
        # pooled over hour blocks and previous-stretch buckets, weighted by visits
        sel = g == gi
        w = n_s[sel]
        stay_emp, stay_mod = res.policy[sel, gi], res.model_policy[sel, gi]
        tot = np.bincount(m[sel], weights=w, minlength=M)
        members = np.bincount(m[sel], minlength=M)
        seen = tot >= max(res.config.min_visits, 1)
        emp = 1.0 - np.bincount(m[sel], weights=stay_emp * w, minlength=M) / np.maximum(tot, 1e-12)
        mod = 1.0 - np.bincount(m[sel], weights=stay_mod * (w + 1e-12), minlength=M) / np.maximum(
            tot + 1e-12 * members, 1e-12
        )
        line = ax.plot(minutes[seen], emp[seen], "o", ms=3, label=f"{name} (data)")[0]
        ax.plot(minutes, mod, "-", color=line.get_color(), lw=1, label=f"{name} (model)")
    ax.set_xlabel("minutes in the current stretch")
    ax.set_ylabel("P(switch at the next step)")
    ax.set_title(
        "Switching policy: observed and soft-optimal under the recovered reward", fontsize=9
    )
    ax.legend(fontsize=7, ncol=2)
    return fig


def break_figure(res: AnalysisResult) -> Figure:
    """The reward of each group's first stretch bucket(s) by the length of the stretch before
    (for Work: the break before it), with bootstrap intervals (and the truth if known)."""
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
        yerr = np.vstack([prof.value - prof.lower, prof.upper - prof.value])
        yerr = np.where(np.isfinite(yerr), np.maximum(yerr, 0.0), 0.0)
        ax.errorbar(
            x + off,
            prof.value,
            yerr=yerr,
            marker="o",
            capsize=3,
            lw=2.0 if gi == 0 else 1.0,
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
    title = f"First minutes of a stretch by the one before, {level}% bootstrap intervals"
    ax.set_title(title + (" ; x = truth" if res.truth is not None else ""), fontsize=9)
    ax.axhline(0.0, color="0.8", lw=0.8)
    ax.legend(fontsize=8)
    return fig


def figures(res: AnalysisResult) -> list[tuple[str, Callable[[AnalysisResult], Figure]]]:
    """``(file name, maker)`` of the run's figures."""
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
        ax.bar(np.arange(24), M[gi], bottom=bottom, label=name)
        bottom += M[gi]
    ax.set_xlabel("hour of day (local)")
    ax.set_ylabel("minutes per day")
    ax.set_xticks(range(0, 24, 2))
    ax.legend(fontsize=8)
    ax.set_title("Time spent per group and hour", fontsize=9)
    return fig


def report_markdown(res: AnalysisResult) -> str:
    """``report.md``: what was run, the summary, figures, and the reward table."""
    sp = res.space
    names = sp.reward_state_names()
    kinds = [k for k in ("profile", "bootstrap") if np.isfinite(getattr(res, f"{k}_lower")).any()]
    lines = [
        "# Activity IRL report",
        "",
        f"Method: `{res.config.method}` (discount {res.config.gamma} per "
        f"{sp.step_minutes:g}-minute step), {res.config.bootstrap} bootstrap resamples over days; "
        f"the figures and summary show the {INTERVAL_NAMES[res.config.interval_method]} "
        f"intervals ({int(100 * res.config.level)}%).",
        "",
        "## Summary",
        "",
        res.summary,
        "",
        "## Figures",
        "",
        *(line for name, _ in figures(res) for line in (f"![{name[:-4]}](figures/{name})", "")),
        "## Reward by state",
        "",
        "Rewards are per step, centred on the states seen at least "
        f"{res.config.min_visits} times (a state reward is identified only up to a constant). "
        "Profile-likelihood intervals are computed for those states only; an open one reached "
        "the search box on a side the data barely constrain.",
        "",
        "| state | visits | reward |"
        + "".join(f" {INTERVAL_NAMES[k]} interval |" for k in kinds)
        + (" truth |" if res.truth is not None else ""),
        "| --- | ---: | ---: |"
        + " --- |" * len(kinds)
        + (" ---: |" if res.truth is not None else ""),
    ]
    for i, n in enumerate(names):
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
    lines += [
        "",
        "## Metrics",
        "",
        "```json",
        to_json(_short_metrics(res.metrics)).strip(),
        "```",
        "",
    ]
    lines += [
        "Notes: titles and URLs were used only to categorise events; no output contains them.",
        "The LP method uses the most likely action in each state as a deterministic expert.",
        "",
    ]
    return "\n".join(lines)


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
        write_json(tmp / "config.json", cfg)
        write_json(tmp / "metrics.json", res.metrics)
        figs = tmp / "figures"
        figs.mkdir()
        for name, make in figures(res):
            make(res).savefig(figs / name, dpi=110)
        atomic_write_text(tmp / "report.md", report_markdown(res))
    return out
