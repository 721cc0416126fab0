"""``report.md`` for the continuous experiments: what was run, the figures, the metrics."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from irlkit._io import atomic_write_text

__all__ = [
    "SUMMARY_FLAGS",
    "SUMMARY_KEYS",
    "fmt",
    "markdown_table",
    "metrics_table",
    "write_report",
]

#: The metrics shown in summaries, in order, with a plain-words label.
SUMMARY_KEYS: tuple[tuple[str, str], ...] = (
    ("expert_success_rate", "expert: success rate"),
    ("expert_mean_length", "expert: mean episode length"),
    ("expert_mean_return", "expert: mean return"),
    ("reoptimized_mean_return", "re-optimised: mean return"),
    ("control_negated_reoptimized_mean_return", "control, negated, re-optimised: mean return"),
    ("control_random_reoptimized_mean_return", "control, random, re-optimised: mean return"),
    ("reoptimized_success_rate", "re-optimised: success rate"),
    ("reoptimized_mean_length", "re-optimised: mean length"),
    ("improved_success_rate", "improved: success rate"),
    ("improved_mean_length", "improved: mean length"),
    ("improved_success_interval", "improved: success, 95% interval"),
    ("control_negated_reoptimized_success_rate", "control, negated, re-optimised: success"),
    ("control_negated_improved_success_rate", "control, negated, improved: success"),
    ("control_negated_improved_success_interval", "control, negated, improved: 95% interval"),
    ("control_negated_improved_episodes", "control, negated, improved: episodes"),
    ("control_random_reoptimized_success_rate", "control, random, re-optimised: success"),
    ("control_random_improved_success_rate", "control, random, improved: success"),
    ("heldout_constraint_satisfaction", "held-out constraint satisfaction"),
    ("heldout_strict_satisfaction", "held-out: expert strictly best"),
    ("lp_trivial", "LP returned alpha = 0"),
    ("policy_agreement", "policy agreement (held-out)"),
    ("epic_true", "EPIC distance to the true reward"),
    ("pearson_true", "Pearson with the true landscape"),
    ("spearman_true", "Spearman with the true landscape"),
    ("lp_objective", "LP objective"),
    ("lp_max_violation", "LP certificate (max violation)"),
    ("n_states", "states in S0 that gave constraints"),
    ("n_states_dropped", "states dropped (all-zero rows)"),
    ("seconds", "seconds"),
)


def fmt(value: Any) -> str:
    """A metric as text; undefined values say so."""
    if value is None:
        return "undefined"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value != value:  # NaN
            return "undefined"
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)) and len(value) == 2:  # an interval
        return f"{fmt(value[0])} to {fmt(value[1])}"
    return str(value)


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """The lines of a markdown table: the header, the rule, one line per row."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


#: Flags shown first in summaries, and only when true: what makes the other numbers vacuous.
SUMMARY_FLAGS: tuple[tuple[str, str], ...] = (
    ("degenerate", "DEGENERATE: the reward is zero, every policy is optimal under it"),
)


def metrics_table(metrics: dict[str, Any]) -> list[tuple[str, str]]:
    """``(label, value)`` rows of the summary metrics present in ``metrics`` (the
    :data:`SUMMARY_FLAGS` first, where true)."""
    flags = [(label, "True") for key, label in SUMMARY_FLAGS if metrics.get(key) is True]
    return flags + [(label, fmt(metrics[key])) for key, label in SUMMARY_KEYS if key in metrics]


def write_report(
    path: Path,
    *,
    title: str,
    intro: str,
    metrics: dict[str, Any],
    figures: Sequence[tuple[str, str]],
) -> Path:
    """Write ``report.md`` with the intro, the metrics table and the figures."""
    lines = [f"# {title}", "", intro, ""]
    lines += markdown_table(("metric", "value"), metrics_table(metrics))
    lines += [
        "",
        "The re-optimised policy is the planner's optimum under the recovered reward; the "
        "improved policy is one step of policy improvement over the expert under it (ties go to "
        "the lowest action index, not to the expert's action). Both run on "
        "the true task. The controls (the negated reward, random rewards from the same basis) "
        "must do clearly worse for the recovered reward to count as working.",
        "",
    ]
    for name, caption in figures:
        lines += [f"![{caption}](figures/{name})", ""]
    return atomic_write_text(path, "\n".join(lines))
