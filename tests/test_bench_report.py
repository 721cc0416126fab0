"""The bench's table (irlkit.bench.report): the default method's rows marked, the verdict in the
words of a --demos run's, one seed's gap closed with its interval on the console, and report.md's
verdict section."""

from __future__ import annotations

from typing import Any

from irlkit.bench.methods import default_method, methods_for
from irlkit.bench.report import (
    console_rows,
    default_methods,
    report_lines,
    summary_rows,
    table_rows,
)
from irlkit.experiments.demos.verdict import UNMOVED, gap_verdict
from irlkit.tasks import get_task

TASK = "mountaincar-pothole"


def _cell(method: str, seed: int, gap: tuple[float, float, float], **extra: Any) -> dict:
    return {
        "task": TASK, "demonstrator": "planner", "n_episodes": 20, "seed": seed,
        "method": method, "status": "ok", "gap": gap, "epic": 0.1, "clone": None,
        "transfer": None, "transfer_clone": None, **extra,
    }  # fmt: skip


def _methods() -> tuple[str, str]:
    """The task's default method and another one (whatever the default is today)."""
    task = get_task(TASK)
    default = default_method(task)
    other = next(m for m in methods_for(task) if m != default)
    return default, other


def test_the_default_method_s_rows_are_marked() -> None:
    default, other = _methods()
    assert default_methods([TASK, "no-such-task"]) == {TASK: default, "no-such-task": None}
    rows = summary_rows([_cell(default, 0, (0.9, 0.8, 1.0)), _cell(other, 0, (0.9, 0.8, 1.0))])
    assert [r["default"] for r in rows] == [True, False]
    table, console = table_rows(rows), console_rows(rows)
    assert table[0][3] == f"{default} (default)" and table[1][3] == other
    assert console[0][3] == f"{default} (default)" and console[1][3] == other


def test_the_verdict_column_speaks_the_run_s_words() -> None:
    default, other = _methods()
    cells = [_cell(default, 0, (0.9, 0.8, 1.0)), _cell(other, 0, (0.0, 0.0, 0.0))]
    rows = summary_rows(cells)
    assert rows[0]["verdict"] == gap_verdict(0.9, 0.8, 1.0)
    assert rows[1]["verdict"].startswith(UNMOVED)
    many = summary_rows(
        [_cell(other, s, g) for s, g in enumerate([(0.9, 0.8, 1.0), (-0.2, -0.3, -0.1)])]
        + [_cell(other, 2, None, status="failed")]
    )
    (row,) = many
    assert row["verdict"] == (
        "the recovered reward beats the constant reward on 1 of 3 seeds; falls short on 1 of 3 "
        "seeds (mean 0.35 of the gap); the fit failed on 1 of 3 seeds"
    )
    assert row["verdict_short"] == row["verdict"].replace(" (mean 0.35 of the gap)", "")


def test_one_seed_shows_its_interval_on_the_console_and_report_md_ends_with_verdicts() -> None:
    default, other = _methods()
    rows = summary_rows([_cell(default, 0, (0.9, 0.8, 1.0))])
    (console,) = console_rows(rows)
    assert console[4] == "0.90 (95% interval [0.80, 1.00])"
    assert console[-1] == "the recovered reward beats the constant reward"  # numbers beside it
    unmoved = console_rows(summary_rows([_cell(other, 0, (0.0, 0.0, 0.0))]))[0][-1]
    assert unmoved == UNMOVED
    two = summary_rows([_cell(other, s, (0.1 * s, 0.0, 0.3)) for s in range(2)])
    assert console_rows(two)[0][4] == "0.05 [0.00, 0.10]"  # several seeds: their range
    lines = report_lines("t", {}, rows + two, "irlkit bench")
    verdicts = lines[lines.index("## Verdict") + 2 :]
    assert verdicts[0] == f"- {TASK}, planner, 20 episodes, {default} (default): " + (
        gap_verdict(0.9, 0.8, 1.0) + "."
    )
    assert verdicts[1].startswith(f"- {TASK}, planner, 20 episodes, {other}: ")
