"""A demonstration run's folder: ``config.json`` and ``metrics.json`` through the run-folder
writer (so that ``irlkit run --config`` repeats it), each method's ``metrics.json``,
``report.md``, and ``figures/`` (the recovered rewards beside the task's, and the behaviour table).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from irlkit._io import atomic_write_text, write_json
from irlkit._run_folder import run_folder
from irlkit.experiments.demos.intervals import HALF_SAMPLING
from irlkit.experiments.demos.judge import consistency_warnings
from irlkit.experiments.report import markdown_table

__all__ = [
    "HEADER",
    "behaviour_figure",
    "report_table",
    "reward_figure",
    "run_metrics",
    "write_run",
]


def _row(method: str, m: dict[str, Any]) -> list[str]:
    from irlkit.experiments.report import fmt

    lo, hi = m["reoptimized_success_interval"]
    rand = m.get("control_random_reoptimized_success_rate_each", [])
    return [
        method,
        f"{m['reoptimized_success_rate']:.3f} ({lo:.3f} to {hi:.3f})",
        f"{m['reoptimized_mean_length']:.1f}",
        f"{m['control_negated_reoptimized_success_rate']:.3f}",
        f"{fmt(m.get('control_random_reoptimized_success_rate'))} "
        f"({', '.join(f'{v:.2f}' for v in rand)})",
        fmt(m.get("epic_true")),
        fmt(m.get("heldout_satisfaction")),
        against_constant(m),
        alpha_moved(m),
        f"{m['seconds']:.0f}",
    ]


def against_constant(m: dict[str, Any]) -> str:
    """The table's cell of the reward's episodes against the constant reward's: the mean
    per-start difference of return and its 95% interval, or that they are the same."""
    if m.get("same_episodes_as_constant") is True:
        return "same episodes"
    d, iv = m.get("constant_return_difference"), m.get("constant_return_difference_interval")
    if d is None or not iv:
        return "n/a"
    return f"{d:+.2f} ({iv[0]:+.2f} to {iv[1]:+.2f})"


def alpha_moved(m: dict[str, Any]) -> str:
    """The table's cell of the intervals on alpha: the cells whose varying part is nonzero
    within its interval (half-sampling), or whether a constant reward fits every interval."""
    kind = m.get("alpha_interval_kind")
    if m.get("reward_is_constant") is True:
        return "constant"
    if kind is None:
        return "n/a"
    cells = m.get("alpha_cells_moved")
    if cells is None:
        zero = m.get("alpha_varying_zero_within_interval")
        return f"{'a constant fits' if zero else 'no constant fits'} ({kind})"
    return f"{cells} of {len(m.get('alpha', []))} ({kind})"


HEADER = [
    "method",
    "re-optimised success (95% interval)",
    "mean length",
    "negated",
    "centred random: mean (each)",
    "EPIC",
    "held-out satisfaction",
    "against the constant: return (95% interval)",
    "alpha: cells moved (interval)",
    "seconds",
]


def report_table(metrics: dict[str, dict[str, Any]]) -> str:
    """The markdown table of every method's metrics."""
    return "\n".join(markdown_table(HEADER, [_row(k, m) for k, m in metrics.items()]))


def run_metrics(metrics: dict[str, dict[str, Any]], shared: dict[str, Any]) -> dict[str, Any]:
    """The run's ``metrics.json``: every method's metrics without their wall-clock keys (any key
    naming seconds), which go to ``timings.json`` (``seconds``: the run's, ``stage_seconds``: the
    rest, by method)."""
    untimed = {m: {k: v for k, v in d.items() if "seconds" not in k} for m, d in metrics.items()}
    stages = {m: {k: v for k, v in d.items() if "seconds" in k} for m, d in metrics.items()}
    return {
        "methods": untimed,
        "seconds": shared["run_seconds"],
        "stage_seconds": {"run_cpu_seconds": shared["run_cpu_seconds"], **stages},
    }


def _report(cfg: Any, metrics: dict[str, dict[str, Any]], sh: dict[str, Any]) -> str:
    """``report.md``: the table, the warnings, the consistency line, the seconds, the figures."""
    lines = [
        f"# {cfg.env}: IRL from demonstrations",
        "",
        f"{sh['n_episodes']} demonstrated episodes from `{cfg.demos}` "
        f"({sh['n_fit_episodes']} fitted, {sh['n_heldout_episodes']} held out); the "
        f"demonstrator reaches the goal in {sh['demonstrator_success_rate']:.0%} of them, "
        f"in {sh['demonstrator_mean_length']:.1f} steps on average. Step bases: "
        f"{sh['n_features']}. Every reward is re-optimised by the {cfg.planner_grid}-node "
        f"per dimension planner and run from {cfg.n_eval} starts; the random controls are "
        "centred (no constant left) and shared by all methods.",
        "",
    ]
    for w in sh["warnings"]:
        lines += [f"**Warning:** {w}.", ""]
    lines += [report_table(metrics), ""]
    for w in consistency_warnings(metrics):
        lines += [f"**Warning:** {w}.", ""]
    lines += [
        "Consistency with the demonstrations (the env's own termination, not the task's "
        "reward): each method's re-optimised policy run from the starts of the "
        f"{sh['n_episodes']} demonstrated episodes reaches the goal from "
        + ", ".join(
            f"{m['planned_success_rate_from_demonstrated_starts']:.0%} ({method})"
            for method, m in metrics.items()
        )
        + f" of them, the demonstrations in {sh['demonstrator_success_rate']:.0%}.",
        "",
    ]
    lines += alpha_lines(metrics)
    lines += [
        "Seconds: each method's fit and judging, wall clock"
        + (
            "; the methods that need no clone were fitted in threads beside the others, "
            "so their seconds overlap"
            if len(metrics) > 1
            else ""
        )
        + f". The whole run: {sh['run_seconds']:.0f} s, {sh['run_cpu_seconds']:.0f} CPU s; "
        f"{sh['plans_run']} rewards planned, {sh['plans_reused']} plans reused.",
        "",
    ]
    lines += [
        "![The recovered rewards beside the task's](figures/rewards.png)",
        "",
        "![Re-optimised success of each reward and of its controls](figures/behaviour.png)",
        "",
        "## Verdict",
        "",
    ]
    lines += [f"- {method}: {m['verdict']}." for method, m in metrics.items() if "verdict" in m]
    return "\n".join([*lines, ""])


#: Weights listed one by one in report.md up to this many (Acrobot's 144 are in metrics.json).
LISTED_WEIGHTS = 12


def alpha_lines(metrics: dict[str, dict[str, Any]]) -> list[str]:
    """report.md's paragraph on the intervals on alpha, and each method's weights with their
    intervals when there are at most :data:`LISTED_WEIGHTS`."""
    lines = [
        "Against the constant: each reward's per-start return on the env's own reward minus "
        "the constant reward's (-1 per step, planned and run from the same starts), its mean "
        "and paired bootstrap 95% interval over the starts. Alpha: the cells whose varying "
        "part (alpha minus its mean) is nonzero within its 95% interval from half-sampling "
        "over episodes (the method refitted on random halves of the episodes), or, where the "
        "method has a profile likelihood, whether one constant lies inside every weight's "
        "profile interval (at the method's own level).",
        "",
    ]
    for method, m in metrics.items():
        lo, hi = m.get("alpha_interval_lower"), m.get("alpha_interval_upper")
        alpha = m.get("alpha", [])
        if lo is None or hi is None or not 0 < len(alpha) <= LISTED_WEIGHTS:
            continue
        kind = m.get("alpha_interval_kind", "profile")
        extra = ""
        if kind == HALF_SAMPLING:
            extra = f", {m['alpha_resamples']} refits ({m['alpha_resamples_failed']} failed)"
        each = "; ".join(
            f"{a:.3g} ({lo_k:.3g} to {hi_k:.3g})"
            for a, lo_k, hi_k in zip(alpha, lo, hi, strict=True)
        )
        level = m.get("alpha_interval_level", 0.95)
        lines += [f"{method}'s weights with their {level:.0%} {kind} intervals{extra}: {each}.", ""]
    return lines


def reward_figure(env: Any, features: Any, rewards: dict[str, Any], truth: Any) -> Figure:
    """The task's reward and each recovered one over the basis's dimensions (the others at the
    middle of the env's box), each divided by its largest magnitude there (rewards are judged
    blind to positive scale; the sign stays), in rows of three panels on one scale from -1 to 1.
    The task's reward is as the MDP pays it (0 in terminal states)."""
    dims = tuple(getattr(features, "dims", (0,)))[:2]
    lo, hi = np.asarray(env.state_low, float), np.asarray(env.state_high, float)
    axes = [np.linspace(lo[d], hi[d], 200 if len(dims) == 1 else 80) for d in dims]
    mesh = np.meshgrid(*axes, indexing="xy")
    states = np.tile((lo + hi) / 2.0, (mesh[0].size, 1))
    for d, m in zip(dims, mesh, strict=True):
        states[:, d] = m.ravel()
    paid = np.where(env.is_terminal(states), 0.0, truth(states))
    panels = [("the task's", paid)] + [(k, np.asarray(r(states))) for k, r in rewards.items()]
    cols = min(3, len(panels))
    rows = -(-len(panels) // cols)
    fig = Figure(figsize=(4.2 * cols, 3.2 * rows), layout="constrained")
    grid = fig.subplots(rows, cols, squeeze=False)
    for ax in grid.ravel()[len(panels) :]:
        fig.delaxes(ax)
    for ax, (title, v) in zip(grid.ravel(), panels, strict=False):
        v = v / (float(np.max(np.abs(v))) or 1.0)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(f"state {dims[0]}")
        if len(dims) == 1:
            ax.plot(axes[0], v)
            ax.set_ylim(-1.05, 1.05)
            ax.set_ylabel("reward / max |reward|")
            ax.grid(alpha=0.3)
            continue
        im = ax.imshow(
            v.reshape(mesh[0].shape), origin="lower", aspect="auto", cmap="RdBu_r",
            extent=(axes[0][0], axes[0][-1], axes[1][0], axes[1][-1]), vmin=-1.0, vmax=1.0,
        )  # fmt: skip
        ax.set_ylabel(f"state {dims[1]}")
        fig.colorbar(im, ax=ax, shrink=0.85, label="reward / max |reward|")
    return fig


def behaviour_figure(metrics: dict[str, dict[str, Any]]) -> Figure:
    """Each method's re-optimised success (95% interval) beside its negation's and the centred
    random rewards' mean, from the same starts."""
    names = list(metrics)
    x = np.arange(len(names))
    fig = Figure(figsize=(1.6 * len(names) + 3.0, 3.6), layout="constrained")
    ax = fig.subplots()
    own = np.array([metrics[k]["reoptimized_success_rate"] for k in names])
    lo = np.array([metrics[k]["reoptimized_success_interval"][0] for k in names])
    hi = np.array([metrics[k]["reoptimized_success_interval"][1] for k in names])
    neg = [metrics[k]["control_negated_reoptimized_success_rate"] for k in names]
    rand = [metrics[k].get("control_random_reoptimized_success_rate") or 0.0 for k in names]
    ax.bar(x - 0.27, own, 0.27, yerr=[own - lo, hi - own], capsize=3, label="recovered")
    ax.bar(x, neg, 0.27, label="negated")
    ax.bar(x + 0.27, rand, 0.27, label="centred random (mean)")
    ax.set_xticks(x, names)
    ax.set_ylim(0.0, 1.05)
    ax.set_ylabel("re-optimised success")
    ax.legend(fontsize=8)
    return fig


def write_run(out: Path, cfg: Any, res: Any, env: Any, features: Any, truth: Any) -> Path:
    """Build the run folder ``out`` atomically (module docstring)."""
    from irlkit.plots import save_figure

    metrics = run_metrics(res.metrics, res.shared)
    with run_folder(out, cfg, experiment=f"{cfg.env}-demos", metrics=metrics) as tmp:
        for method, m in res.metrics.items():
            (tmp / method).mkdir()
            write_json(tmp / method / "metrics.json", m)
        save_figure(reward_figure(env, features, res.rewards, truth), tmp / "figures/rewards.png")
        save_figure(behaviour_figure(res.metrics), tmp / "figures" / "behaviour.png")
        atomic_write_text(tmp / "report.md", _report(cfg, res.metrics, res.shared))
    return out
