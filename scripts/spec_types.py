"""The types of ``scripts/results_specs.py`` (:class:`Spec`, :class:`Table`) and the bench's
table, shared by the spec modules beside it."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BENCH_ROWS", "JUDGED_COLUMNS", "Spec", "Table"]


@dataclass(frozen=True)
class Table:
    """A list of objects in a record's result shown as a table: ``rows`` is the list's path, and
    each column a ``(header, template)`` whose fields are paths into one item."""

    rows: str
    columns: tuple[tuple[str, str], ...]
    caption: str = ""


@dataclass(frozen=True)
class Spec:
    """How one record is shown: its title, what it measures, its headline, its key values and
    (optionally) a table of one of its lists.

    ``headline`` and the second item of each ``keys`` pair are format strings whose fields are
    paths into the record's result: ``a.b`` for nested keys, ``a[2]`` for a list's item,
    ``a[label=auto]`` for the item of a list of objects whose ``label`` is ``auto`` and
    ``a[*].b`` for the list of every item's ``b``, which ``sum(...)``, ``len(...)``, ``min(...)``
    and ``max(...)`` reduce (``scripts/results_page.py``); a value that is None shows as n/a.
    """

    title: str
    what: str
    headline: str
    keys: tuple[tuple[str, str], ...]
    table: Table | None = None


#: The judgement's columns of a bench row (``irlkit.bench.report.summary_rows``): the gap
#: closed and its interval, the seeds above the null, EPIC, the clone's gap and the transfer.
JUDGED_COLUMNS: tuple[tuple[str, str], ...] = (
    ("gap closed: mean", "{gap_mean:.2f}"),
    (
        "95% interval (lowest lower, highest upper end over the seeds)",
        "[{min(gap_each[*][1]):.2f}, {max(gap_each[*][2]):.2f}]",
    ),
    ("beats the null (seeds)", "{seeds_above_null}/{len(seeds)}"),
    ("EPIC", "{epic_mean:.3f}"),
    ("clone: gap closed", "{clone_gap_mean:.2f}"),
    ("transfer: method / clone", "{transfer_gap_mean:.2f} / {transfer_clone_gap_mean:.2f}"),
)

#: The columns of the bench's rows (``irlkit.bench.report.summary_rows``).
BENCH_ROWS = Table(
    "rows",
    (
        ("task", "{task}"),
        ("demonstrator", "{demonstrator}"),
        ("n", "{n_episodes}"),
        ("method", "{method}"),
        *JUDGED_COLUMNS,
        ("changed dynamics: separation", "{transfer_separation:.2f}"),
        ("verdict", "{verdict}"),
    ),
    "One row per task, demonstrator, number of demonstrated episodes and method (the run "
    "folder's `report.md` has every seed's interval); n/a: no value (a failed fit, or EPIC "
    "on a finite task). Transfer is a test only where the changed dynamics separate rewards "
    "(their separation, the share of the optimum the constant null loses, is at least "
    "`irlkit.bench.report.SEPARATION`).",
)
