"""The verdict of a recovered reward against the constant reward: the line every ``irlkit run
ENV --demos`` run ends with (console and ``report.md``), and the words of ``irlkit bench``'s
verdict column.

**Judged by a task's true reward** (``--task NAME``, and every bench cell): from the share of the
gap closed between the constant reward and the truth, ``X`` with its 95% interval ``[a, b]``
(:mod:`irlkit.bench.judge`), in this order:

1. ``X`` undefined (the optimum and the constant tie): the task does not separate rewards;
2. ``X = a = b = 0``: the re-planned policy earns the constant reward's true return from every
   start (the judge plans a constant reward as the null itself), so *the demonstrations did not
   move the reward from the constant (the prior's default)*;
3. ``a > 0``: it *beats the constant reward by X of the gap*; ``b < 0``: it *falls short of the
   constant reward by -X of the gap*; otherwise it *does not differ significantly from the
   constant reward* (an exact interval, a finite task's, is its estimate: 0 only in 2).

Over several seeds (a bench row) the verdict counts the seeds of each branch, with the mean gap.

**Judged by the env's own reward** (``--demos`` alone: MountainCar's and Acrobot's -1 per step,
so the constant *is* the truth and no gap can be closed): the constant reward is a null run from
the same starts, and the verdict reads, in this order:

1. the recovered reward's weights are equal to rounding (``reward_is_constant``): *the
   demonstrations did not move the reward from the constant (the prior's default)*;
2. its re-planned policy runs the constant reward's episode from every start
   (``same_episodes_as_constant``): *the demonstrations did not move the behaviour from the
   constant*;
3. the varying part of alpha is zero within its interval
   (``alpha_varying_zero_within_interval``, :mod:`~irlkit.experiments.demos.intervals`): *the
   demonstrations did not move the reward significantly from the constant (the prior's
   default)*;
4. otherwise the recovered reward moved; the line says which cells' weights differ (and
   metrics without these keys, from before they were recorded, say that nothing says).

Every branch then says how the reward's episodes compare with the constant's on the env's own
reward: the mean per-start difference of return with its paired 95% interval (*beats* when it
lies above 0, *falls short* below, *does not differ significantly* otherwise), and, after it,
the re-optimised success rate against the negated and random controls: a success rate is
never the whole verdict.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "MOVED",
    "SHORT",
    "constant_verdict",
    "demos_verdict",
    "gap_kind",
    "gap_verdict",
    "seeds_verdict",
]

#: The words of each kind of gap verdict (:func:`gap_kind`).
UNMOVED = "the demonstrations did not move the reward from the constant (the prior's default)"
#: The kinds of verdict in which the reward moved from the constant.
MOVED = ("beats", "falls-short", "no-difference")


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _number(x: Any) -> float | None:
    return float(x) if _finite(x) else None


def gap_kind(estimate: float, lower: float, upper: float) -> str:
    """``separates-not``, ``unmoved``, ``beats``, ``falls-short`` or ``no-difference``
    (module docstring, the true reward's rule)."""
    if not (_finite(estimate) and _finite(lower) and _finite(upper)):
        return "separates-not"
    if estimate == lower == upper == 0.0:
        return "unmoved"
    if lower > 0.0:
        return "beats"
    if upper < 0.0:
        return "falls-short"
    return "no-difference"


def _interval(lower: float, upper: float, level: float = 0.95) -> str:
    return f"{level:.0%} interval [{lower:.2f}, {upper:.2f}]"


def gap_verdict(estimate: float, lower: float, upper: float, level: float = 0.95) -> str:
    """The verdict of one recovered reward from its gap closed (module docstring)."""
    kind = gap_kind(estimate, lower, upper)
    iv = _interval(lower, upper, level)
    if kind == "separates-not":
        return "the task does not separate rewards: its optimum and the constant reward tie"
    if kind == "unmoved":
        return (
            f"{UNMOVED}: its re-planned policy earns the constant reward's return from every start"
        )
    if kind == "beats":
        return f"the recovered reward beats the constant reward by {estimate:.2f} of the gap ({iv})"
    if kind == "falls-short":
        return (
            f"the recovered reward falls short of the constant reward by {-estimate:.2f} of the "
            f"gap ({iv})"
        )
    return (
        f"the recovered reward does not differ significantly from the constant reward: "
        f"{estimate:.2f} of the gap ({iv})"
    )


#: The verdict of each kind in a few words, where the gap closed and its interval stand beside
#: it (the bench's console table).
SHORT = {
    "beats": "the recovered reward beats the constant reward",
    "falls-short": "the recovered reward falls short of the constant reward",
    "no-difference": "the recovered reward does not differ significantly from the constant reward",
    "unmoved": UNMOVED,
    "separates-not": "the task does not separate rewards",
}


def seeds_verdict(
    gaps: list[tuple[float, float, float]], n_seeds: int, *, short: bool = False
) -> str:
    """The verdict of a bench row: one seed's :func:`gap_verdict` (``short``: its words alone,
    :data:`SHORT`), or how many of the ``n_seeds`` seeds fall in each branch and the mean gap
    closed (``short``: without the mean)."""
    if len(gaps) == 1 and n_seeds == 1:
        return SHORT[gap_kind(*gaps[0])] if short else gap_verdict(*gaps[0])
    kinds = [gap_kind(*g) for g in gaps]
    if kinds and all(k == "separates-not" for k in kinds):
        return gap_verdict(*gaps[0])
    words = [
        ("beats", "the recovered reward beats the constant reward", "beats it"),
        ("falls-short", "the recovered reward falls short of the constant reward", "falls short"),
        ("no-difference", "the recovered reward does not differ significantly from the "
         "constant reward", "does not differ significantly"),
        ("unmoved", UNMOVED, "the demonstrations did not move it"),
        ("separates-not", "the task does not separate rewards", "does not separate them"),
    ]  # fmt: skip
    parts: list[str] = []
    for kind, first, then in words:
        k = kinds.count(kind)
        if k:
            parts.append(f"{first if not parts else then} on {k} of {n_seeds} seeds")
    est = [g[0] for g in gaps if _finite(g[0])]
    mean = f" (mean {sum(est) / len(est):.2f} of the gap)" if est and not short else ""
    return "; ".join(parts) + mean


def _difference(m: dict[str, Any]) -> str | None:
    """How the reward's episodes compare with the constant reward's on the env's own reward."""
    d = _number(m.get("constant_return_difference"))
    iv = m.get("constant_return_difference_interval")
    if d is None or not iv:
        return None
    lo, hi = iv
    text = _interval(lo, hi, m.get("constant_return_difference_level", 0.95))
    where = "per episode on the env's own reward (where the constant is the truth)"
    if lo > 0.0:
        return f"its policy beats the constant reward's by {d:.2f} {where} ({text})"
    if hi < 0.0:
        return f"its policy falls short of the constant reward's by {-d:.2f} {where} ({text})"
    return (
        f"its policy does not differ significantly from the constant reward's: {d:+.2f} "
        f"{where} ({text})"
    )


def _moved(m: dict[str, Any]) -> str:
    """Branch 4: which weights moved, as far as the intervals say."""
    kind = m.get("alpha_interval_kind")
    if m.get("reward_is_constant") is not False:  # metrics of a run that did not look
        return "nothing says whether the recovered reward moved from the constant"
    if kind is None:
        return "the recovered reward moved from the constant (no interval on alpha)"
    cells = m.get("alpha_cells_moved")
    level = m.get("alpha_interval_level", 0.95)
    if cells is None:
        return (
            "the recovered reward moved from the constant: no constant reward lies inside "
            f"every weight's {level:.0%} {kind} interval"
        )
    n = len(m.get("alpha", [])) or "?"
    return (
        f"the recovered reward moved from the constant: the varying part of alpha is nonzero "
        f"within its {level:.0%} {kind} interval in {cells} of {n} cells"
    )


def constant_verdict(m: dict[str, Any]) -> str:
    """The headline of a ``--demos`` run's method judged by the env's own reward (module
    docstring), with the comparison of its episodes."""
    if m.get("reward_is_constant") is True:
        level = m.get("reward_level")
        head = UNMOVED + (
            f": its weights are equal in every cell ({level:+.3g} per step)"
            if _finite(level)
            else ""
        )
    elif m.get("same_episodes_as_constant") is True:
        n = m.get("reoptimized_episodes", "every")
        head = (
            "the demonstrations did not move the behaviour from the constant: the re-planned "
            f"policy runs the constant reward's episode from each of the {n} starts"
        )
    elif m.get("alpha_varying_zero_within_interval") is True:
        level = m.get("alpha_interval_level", 0.95)
        head = (
            "the demonstrations did not move the reward significantly from the constant (the "
            f"prior's default): the varying part of alpha is zero within its {level:.0%} "
            f"{m.get('alpha_interval_kind')} interval"
        )
    else:
        head = _moved(m)
    diff = None if m.get("same_episodes_as_constant") is True else _difference(m)
    return head if diff is None else f"{head}; {diff}"


def _controls(m: dict[str, Any]) -> str | None:
    mine = _number(m.get("reoptimized_success_rate"))
    if mine is None:
        return None
    texts, beat = [], True
    for control in ("negated", "random"):
        theirs = _number(m.get(f"control_{control}_reoptimized_success_rate"))
        if theirs is not None:
            texts.append(f"{theirs:.2f} ({control})")
            beat = beat and mine > theirs
    if not texts:
        return None
    word = "beats" if beat else "does NOT beat"
    return f"re-optimised success rate {mine:.2f} {word} its controls' {' and '.join(texts)}"


def demos_verdict(m: dict[str, Any]) -> str:
    """The whole verdict line of one method of a ``--demos`` run: :func:`constant_verdict`,
    then the controls (and a zero reward or LP margin flagged)."""
    parts = [constant_verdict(m)]
    controls = _controls(m)
    if controls is not None:
        parts.append(controls)
    if m.get("degenerate") is True or m.get("lp_trivial") is True:
        parts.append("the recovered reward is zero (every policy is optimal under it)")
    objective = _number(m.get("lp_objective"))
    if objective is not None and abs(objective) <= 1e-9:
        parts.append(f"LP objective {objective:.1g}: the LP found no margin")
    return "; ".join(parts)
