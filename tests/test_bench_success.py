"""A continuous cell's summary carries its re-optimised policy's success rate (the share of the
judge's starts from which it reaches the goal), as the judge scored it."""

from __future__ import annotations

from irlkit.bench.cells import CellJob, run_cell
from irlkit.bench.config import Cell
from irlkit.bench.report import cell_summary


def test_the_summary_of_a_continuous_cell_holds_its_success_rate() -> None:
    job = CellJob(Cell("seals-mountaincar", "planner", 2, 0, "mce"), 40, 0, 20, 20, 0)
    m = run_cell(job)
    assert m["status"] == "ok", m.get("error")
    s = cell_summary(m)
    judged = m["judgement"]["scores"]["method"]["success_rate"]
    assert s["success_rate"] == judged and 0.0 <= judged <= 1.0
    assert s["success_rate"] > 0.5  # the planner's own demonstrations reach the goal
