"""The bench's summary: one row per task, demonstrator, size and method over the seeds (the
table of the console and of report.md), and the figure of the gap closed with its intervals.

The default method's rows (:func:`irlkit.bench.methods.default_method` of the task: the method
irlkit uses when none is named) are marked ``(default)`` in both tables and ``default`` in
``metrics.json``. The verdict column speaks the words of ``irlkit run ENV --demos``'s verdict
(:func:`irlkit.experiments.demos.verdict.seeds_verdict`): beats, falls short of, or does not
differ significantly from the constant reward by the gap closed with its interval, or the
demonstrations did not move the reward from the constant (in full in report.md, which ends
with every row's verdict; in few words on the console, beside the gap closed and its interval:
``verdict_short``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

__all__ = [
    "CONSOLE_HEADER",
    "HEADER",
    "cell_summary",
    "console_rows",
    "gap_figure",
    "report_lines",
    "summary_rows",
    "table_rows",
]

HEADER = [
    "task",
    "demonstrator",
    "episodes",
    "method",
    "gap closed: mean (each seed [95% interval])",
    "beats the null",
    "below the null",
    "EPIC",
    "clone",
    "transfer: method / clone",
    "verdict",
]


def _gap(score: dict[str, Any] | None) -> tuple[float, float, float] | None:
    if score is None:
        return None
    g = score["gap"]
    return (g["estimate"], g["lower"], g["upper"])


def cell_summary(m: dict[str, Any]) -> dict[str, Any]:
    """The few numbers of one cell the table and the figure use."""
    out: dict[str, Any] = {k: m[k] for k in ("task", "demonstrator", "n_episodes", "seed")}
    out.update(method=m["method"], status=m["status"], error=m.get("error"))
    out["peer"] = _peer_summary(m)
    j = m.get("judgement")
    if j is None:
        return out
    s, t = j["scores"], j["transfer"]
    out.update(
        gap=_gap(s["method"]),
        epic=j["epic"],
        evd=j["evd"],
        clone=_gap(s.get("clone")),
        negated=_gap(s["negated"]),
        random_mean=j["random_gap_mean"],
        transfer=_gap(t.get("method")),
        transfer_clone=_gap(t.get("clone")),
        mean_return=s["method"]["mean_return"],
        success_rate=s["method"].get("success_rate"),  # the re-optimised policy's, at the goal
        interval=j["interval"],
    )
    return out


def _peer_summary(m: dict[str, Any]) -> dict[str, Any] | None:
    """A peer cell's budget, fit time and (where its file holds one) its own policy's gap
    closed (:mod:`irlkit.bench.peers`); ``None`` for irlkit's cells."""
    meta = m.get("peer")
    if meta is None:
        return None
    pj = m.get("policy_judgement")
    policy = _gap(pj["scores"]["method"]) if pj else None
    return {"budget": meta["budget"], "fit_seconds": meta["fit_seconds"], "policy_gap": policy}


def _peer_row(cells: list[dict[str, Any]]) -> dict[str, Any] | None:
    peers = [c["peer"] for c in cells if c.get("peer")]
    if not peers:
        return None
    return {
        "budget": peers[0]["budget"],
        "fit_seconds_mean": _mean([p["fit_seconds"] for p in peers]),
        "policy_gap_mean": _mean([p["policy_gap"][0] for p in peers if p["policy_gap"]]),
    }


def _method_text(r: dict[str, Any]) -> str:
    """The method's cell of a row: a peer's marked with its budget and mean fit time."""
    p = r.get("peer")
    if not p:
        return method_cell(r)
    text = f"{r['method']} (peer; {p['budget']}; fit {_f(p['fit_seconds_mean'], 0)} s"
    if p["policy_gap_mean"] is not None:
        text += f"; its policy {_f(p['policy_gap_mean'])}"
    return text + ")"


def _mean(values: Sequence[float | None]) -> float | None:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else None


#: The least share of the optimum by which the constant null must fall short for a task (or its
#: changed dynamics) to separate rewards (the issue's target); below it the table says so.
SEPARATION = 0.10


def _separates(share: float | None) -> bool:
    return share is not None and share >= SEPARATION


def default_methods(names: Sequence[str]) -> dict[str, str | None]:
    """The default method of each task by name (None for a name no task answers to, as in a
    table built by hand: nothing is marked)."""
    from irlkit.bench.cells import load_task
    from irlkit.bench.methods import default_method

    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = default_method(load_task(name))
        except ValueError:
            out[name] = None
    return out


def _verdict(
    cs: list[dict[str, Any]], gaps: list[tuple[float, float, float]], short: bool = False
) -> str:
    from irlkit.experiments.demos.verdict import seeds_verdict

    if all(c["status"] == "no-demonstrations" for c in cs):
        return "no demonstrations: the demonstrator does not apply to the task"
    if not gaps:
        return "every fit failed"
    text = seeds_verdict(gaps, len(cs), short=short)
    failed = sum(1 for c in cs if c["status"] == "failed")
    return text + (f"; the fit failed on {failed} of {len(cs)} seeds" if failed else "")


def summary_rows(
    cells: list[dict[str, Any]], tasks: dict[str, dict[str, Any]] | None = None
) -> list[dict[str, Any]]:
    """One row per ``(task, demonstrator, n_episodes, method)``, the seeds in order;
    ``tasks`` (:func:`irlkit.bench.cells.task_facts` by name) flags the tasks, and the changed
    dynamics, that do not separate rewards (:data:`SEPARATION`); ``default`` marks the task's
    default method (:func:`default_methods`)."""
    tasks = tasks or {}
    defaults = default_methods(list(dict.fromkeys(c["task"] for c in cells)))
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for c in cells:
        key = (c["task"], c["demonstrator"], c["n_episodes"], c["method"])
        groups.setdefault(key, []).append(c)
    rows = []
    for (task, dem, n, method), cs in groups.items():
        ok = [c for c in cs if c["status"] == "ok"]
        gaps = [c["gap"] for c in ok]
        above = sum(1 for g in gaps if g[1] > 0)
        below = sum(1 for g in gaps if g[2] < 0)
        mean = _mean([g[0] for g in gaps])
        verdict, short = _verdict(cs, gaps), _verdict(cs, gaps, short=True)
        facts = tasks.get(task, {})
        sep = facts.get("separation")
        if ok and "separation" in facts and not _separates(sep):
            note = f" (the task separates by {_f(sep)}, under {SEPARATION:.0%})"
            verdict, short = verdict + note, short + note
        rows.append(
            {
                "task": task,
                "demonstrator": dem,
                "n_episodes": n,
                "method": method,
                "default": defaults.get(task) == method,
                "seeds": [c["seed"] for c in cs],
                "failed": [c["seed"] for c in cs if c["status"] == "failed"],
                "gap_each": gaps,
                "gap_mean": mean,
                "seeds_above_null": above,
                "seeds_below_null": below,
                "epic_mean": _mean([c["epic"] for c in ok]),
                "clone_gap_mean": _mean([c["clone"][0] for c in ok if c["clone"]]),
                "transfer_gap_mean": _mean([c["transfer"][0] for c in ok if c["transfer"]]),
                "transfer_clone_gap_mean": _mean(
                    [c["transfer_clone"][0] for c in ok if c["transfer_clone"]]
                ),
                "verdict": verdict,
                "verdict_short": short,
                "transfer_separation": facts.get("transfer_separation"),
                "peer": _peer_row(cs),
            }
        )
    return rows


def _f(x: float | None, digits: int = 2) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def table_rows(rows: list[dict[str, Any]]) -> list[list[str]]:
    """The table's text cells (:data:`HEADER`)."""
    out = []
    for r in rows:
        each = "; ".join(f"{g[0]:.2f} [{g[1]:.2f}, {g[2]:.2f}]" for g in r["gap_each"])
        if r["failed"]:
            each += ("; " if each else "") + f"failed: seeds {r['failed']}"
        n = len(r["seeds"])
        transfer = "n/a"
        if r["transfer_gap_mean"] is not None:
            transfer = f"{_f(r['transfer_gap_mean'])} / {_f(r['transfer_clone_gap_mean'])}"
            share = r.get("transfer_separation")
            if share is not None and not _separates(share):
                transfer += f" (changed dynamics separate by {_f(share)}: not a test)"
        out.append(
            [
                r["task"],
                r["demonstrator"],
                str(r["n_episodes"]),
                _method_text(r),
                f"{_f(r['gap_mean'])} ({each})",
                f"{r['seeds_above_null']}/{n}",
                f"{r['seeds_below_null']}/{n}",
                _f(r["epic_mean"]),
                _f(r["clone_gap_mean"]),
                transfer,
                r["verdict"],
            ]
        )
    return out


#: The console's narrower table: report.md has every seed's interval.
CONSOLE_HEADER = ["task", "demonstrator", "n", "method", "gap closed", "beats null", "EPIC"]
CONSOLE_HEADER += ["verdict"]


def method_cell(row: dict[str, Any]) -> str:
    """The method's name, marked ``(default)`` on the default method's rows."""
    return f"{row['method']} (default)" if row.get("default") else str(row["method"])


def console_rows(rows: list[dict[str, Any]]) -> list[list[str]]:
    """The console table's cells (:data:`CONSOLE_HEADER`): the mean gap closed over the seeds
    and its range, or one seed's gap closed with its 95% interval, and the verdict in few words
    (``verdict_short``: the numbers stand beside it)."""
    out = []
    for r in rows:
        est = [g[0] for g in r["gap_each"] if np.isfinite(g[0])]
        spread = f" [{min(est):.2f}, {max(est):.2f}]" if len(est) > 1 else ""
        if len(r["gap_each"]) == 1 and len(est) == 1:
            g = r["gap_each"][0]
            spread = f" (95% interval [{g[1]:.2f}, {g[2]:.2f}])"
        out.append(
            [
                r["task"],
                r["demonstrator"],
                str(r["n_episodes"]),
                _method_text(r),
                _f(r["gap_mean"]) + spread,
                f"{r['seeds_above_null']}/{len(r['seeds'])}",
                _f(r["epic_mean"]),
                r.get("verdict_short", r["verdict"]),
            ]
        )
    return out


def report_lines(
    title: str, tasks: dict[str, dict[str, Any]], rows: list[dict[str, Any]], command: str
) -> list[str]:
    """report.md: the tasks' references, the table and how to read it."""
    from irlkit.experiments.report import markdown_table

    lines = [f"# {title}", "", f"Command: `{command}`", "", "## Tasks", ""]
    head = ["task", "kind", "truth in basis", "optimum", "constant null", "separation"]
    head += ["changed dynamics: optimum", "constant null", "separation"]
    body = [
        [
            name,
            t["kind"],
            "yes" if t["truth_in_basis"] else "no",
            _f(t["optimum_return"], 3),
            _f(t["constant_return"], 3),
            "n/a" if t["separation"] is None else f"{t['separation']:.1%}",
            _f(t["transfer_optimum_return"], 3),
            _f(t["transfer_constant_return"], 3),
            "n/a" if t["transfer_separation"] is None else f"{t['transfer_separation']:.1%}",
        ]
        for name, t in tasks.items()
    ]
    lines += markdown_table(head, body)
    lines += [
        "",
        "Optimum: the true return of the planner under the true reward; constant null: under "
        "the constant reward (-1 per step where the episode ends at the goal; on a fixed "
        "horizon every action ties, ties to the lowest); separation: (optimum - constant) / "
        "|optimum|; changed dynamics: the same under the task's changed dynamics (n/a: none). "
        f"Below {SEPARATION:.0%} the task (or its changed dynamics) does not tell rewards apart "
        "and the table says so. Finite tasks: exact discounted values from the start "
        "distribution.",
        "",
        "## Gap closed",
        "",
    ]
    lines += markdown_table(HEADER, table_rows(rows))
    lines += [
        "",
        "Gap closed: (method - constant) / (optimum - constant), scored by the true reward from "
        "the same starts; 0 is the constant reward, 1 the truth. Its 95% interval is a seeded "
        "paired bootstrap over the starts of the ratio of mean differences (finite tasks: exact "
        "values, the interval degenerate). Beats (below) the null: seeds whose interval lies "
        "above (below) 0. EPIC: to the true reward; with absorbing goals it depends on the "
        "ratio of the step cost to the extra cost, so read it beside the gap closed, not "
        "alone. Clone: behaviour cloning's own gap closed (the imitation baseline). Transfer: "
        "the reward re-planned under the task's changed dynamics, and the clone run there, "
        "against the truth re-planned there. (default): the method irlkit uses on the task "
        "when none is named. Verdict: beats (falls short of) the constant reward where the "
        "gap closed's interval lies above (below) 0, does not differ significantly where it "
        "holds 0; the demonstrations did not move the reward from the constant where the "
        "re-planned policy earns the constant reward's return from every start.",
        "",
        "## Verdict",
        "",
    ]
    lines += [
        f"- {r['task']}, {r['demonstrator']}, {r['n_episodes']} episodes, {method_cell(r)}: "
        f"{r['verdict']}."
        for r in rows
    ]
    return [*lines, ""]


def gap_figure(rows: list[dict[str, Any]]) -> Figure:
    """The gap closed per task (a panel each) and method, every seed with its interval, one
    colour per demonstrator and size; 0 is the constant null, 1 the truth."""
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    fig = Figure(figsize=(max(5.0, 4.2 * len(tasks)), 3.8), layout="constrained")
    axes = fig.subplots(1, max(1, len(tasks)), squeeze=False)[0]
    series = list(dict.fromkeys((r["demonstrator"], r["n_episodes"]) for r in rows))
    colours = [f"C{i % 10}" for i in range(len(series))]
    for ax, task in zip(axes, tasks, strict=False):
        mine = [r for r in rows if r["task"] == task]
        methods = list(dict.fromkeys(r["method"] for r in mine))
        width = 0.8 / max(1, len(series))
        for r in mine:
            k = series.index((r["demonstrator"], r["n_episodes"]))
            x0 = methods.index(r["method"]) - 0.4 + width * (k + 0.5)
            g = np.asarray(r["gap_each"], dtype=np.float64).reshape(-1, 3)
            if g.size == 0:
                continue
            xs = x0 + np.linspace(-0.3, 0.3, g.shape[0]) * width
            err = np.abs(np.stack([g[:, 0] - g[:, 1], g[:, 2] - g[:, 0]]))
            ax.errorbar(xs, g[:, 0], yerr=err, fmt="o", ms=3, color=colours[k], capsize=2)
        ax.axhline(0.0, color="grey", lw=0.8, ls="--")
        ax.axhline(1.0, color="black", lw=0.8, ls=":")
        ax.set_xticks(range(len(methods)), methods, rotation=30, fontsize=8)
        ax.set_xlim(-0.6, len(methods) - 0.4)
        ax.set_title(task, fontsize=10)
        ax.set_ylabel("gap closed")
    handles = [
        axes[0].plot([], [], "o", color=c, label=f"{d}, {n} episodes")[0]
        for (d, n), c in zip(series, colours, strict=True)
    ]
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=min(4, len(handles)))
    return fig
