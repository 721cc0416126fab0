"""The one-line verdict every run ends with, computed from its metrics: did the recovered
reward beat its controls (the negated reward and the random rewards) on the true task?

The measure is the re-optimised policy's (else the improved policy's) success rate on a task
whose termination is reaching a goal (MountainCar, Acrobot), and its mean return on a goal-less
task (CartPole, where termination is failure; Pendulum, where it never comes). A recovered
reward that does not beat every control is flagged, and so is an LP whose objective is zero
(no margin: the constraints hold for any reward) or a reward that is zero.

A demonstrations run (``irlkit run ENV --demos``) is judged against the constant reward first
(:mod:`irlkit.experiments.demos.verdict` has the rule: did the demonstrations move the reward
from the constant, and does its policy beat the constant's), by the gap closed with its interval
when a task's true reward judges it (``--task``), and never by a success rate alone.
"""

from __future__ import annotations

import math
from typing import Any

from irlkit.envs.gymnasium_presets import has_goal

__all__ = [
    "GOAL_EXPERIMENTS",
    "LP_ZERO",
    "demos_verdicts",
    "goal_less_env",
    "gridworld_verdict",
    "is_goal_task",
    "run_verdict",
    "task_metrics",
    "task_verdicts",
]

#: The experiments whose task has a goal (success = reaching it).
GOAL_EXPERIMENTS = frozenset({"mountaincar", "mountaincar-nr00", "acrobot"})
#: |LP objective| at or below which the LP found no margin.
LP_ZERO = 1e-9


def is_goal_task(metrics: dict[str, Any]) -> bool:
    """Whether the run's task has a goal: its experiment, or its Gymnasium id's preset."""
    if metrics.get("experiment") in GOAL_EXPERIMENTS:
        return True
    return has_goal(metrics.get("env_id"))


def goal_less_env(gym_id: str | None) -> bool:
    """Whether the Gymnasium id is a known goal-less task (CartPole, Pendulum: a preset that
    says so), where a "success" rate would count terminations, not goals reached."""
    from irlkit.envs.gymnasium_presets import PRESETS

    preset = PRESETS.get(gym_id or "")
    return preset is not None and not preset.goal


def task_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` as a summary shows them: on a goal-less task without the success rates
    (there "success" would be termination: CartPole's failure, Pendulum's never)."""
    if is_goal_task(metrics):
        return metrics
    return {k: v for k, v in metrics.items() if "success" not in k}


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _show(value: float, measure: str) -> str:
    return f"{value:.2f}" if measure == "success" else f"{value:.4g}"


def _compare(metrics: dict[str, Any], measure: str) -> tuple[str, list[str], bool] | None:
    """(the recovered reward's line, the controls' texts, whether it beat them all)."""
    suffix = "success_rate" if measure == "success" else "mean_return"
    for kind in ("reoptimized", "improved"):
        mine = _number(metrics.get(f"{kind}_{suffix}"))
        if mine is None:
            continue
        label = "re-optimised" if kind == "reoptimized" else "improved"
        texts: list[str] = []
        beat = True
        for control in ("negated", "random"):
            theirs = _number(metrics.get(f"control_{control}_{kind}_{suffix}"))
            if theirs is None:
                continue
            texts.append(f"{_show(theirs, measure)} ({control})")
            beat = beat and mine > theirs
        if texts:
            word = "success rate" if measure == "success" else "mean return"
            return f"{label} {word} {_show(mine, measure)}", texts, beat
    return None


def _flags(metrics: dict[str, Any]) -> list[str]:
    flags = []
    if metrics.get("degenerate") is True or metrics.get("lp_trivial") is True:
        flags.append("the recovered reward is zero (every policy is optimal under it)")
    objective = _number(metrics.get("lp_objective"))
    if objective is not None and abs(objective) <= LP_ZERO:
        flags.append(f"LP objective {objective:.1g}: the LP found no margin")
    return flags


def run_verdict(metrics: dict[str, Any]) -> str:
    """The verdict line of a run's ``metrics`` (``irlkit run ENV``, ``run gym``)."""
    measure = "success" if is_goal_task(metrics) else "return"
    found = _compare(metrics, measure)
    flags = _flags(metrics)
    if found is None:
        return "verdict: no controls were run, so nothing says whether the reward works" + (
            f" ({'; '.join(flags)})" if flags else ""
        )
    mine, controls, beat = found
    against = f"{mine} against {' and '.join(controls)}"
    if beat and not flags:
        return f"verdict: the recovered reward beats its controls on the true task: {against}"
    why = [] if beat else ["NO better than its controls"]
    return f"verdict: the recovered reward does not work: {'; '.join(why + flags)}: {against}"


def demos_verdicts(metrics: dict[str, dict[str, Any]]) -> list[str]:
    """One verdict line per method of an ``irlkit run ENV --demos`` run: against the constant
    reward first, then the controls (:func:`irlkit.experiments.demos.verdict.demos_verdict`)."""
    from irlkit.experiments.demos.verdict import demos_verdict

    return [f"{method}: {demos_verdict(m)}" for method, m in metrics.items()]


def task_verdicts(rows: list[dict[str, Any]]) -> list[str]:
    """One verdict line per method of an ``irlkit run ENV --demos D --task NAME`` run, from the
    bench's rows (one seed each: the gap closed with its interval, :mod:`irlkit.bench.report`),
    the default method marked."""
    return [
        f"{r['method']}{' (default)' if r.get('default') else ''}: {r['verdict']}" for r in rows
    ]


def gridworld_verdict(metrics: dict[str, Any]) -> str:
    """The grid world's verdict: per lambda, whether the reward's optimal policy is the
    expert's (EVD 0) and the reward not degenerate."""
    parts = []
    good = True
    for r in metrics.get("results", []):
        evd = _number(r.get("evd"))
        ok = not r.get("degenerate") and evd is not None and evd <= 1e-9
        good = good and ok
        state = "DEGENERATE" if r.get("degenerate") else f"EVD {fmt_evd(evd)}"
        parts.append(f"lambda {r.get('label')}: {state}")
    head = (
        "the recovered rewards make the expert's policy optimal"
        if good
        else "NOT every recovered reward makes the expert's policy optimal"
    )
    return f"verdict: {head} ({', '.join(parts)})"


def fmt_evd(value: float | None) -> str:
    """An expected value difference as text."""
    return "undefined" if value is None else f"{value:.3g}"
