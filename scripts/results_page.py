"""Render ``docs/results.md`` and the README's results table from ``benchmarks/results/*.json``.

Each record is one run or benchmark written by ``python benchmarks/record.py NAME -- COMMAND``
(its result, command, date, commit, machine and load). This script types no number: every value
on the page is read from a record, so none can drift from what was measured.

    python scripts/results_page.py            # write docs/results.md and the README's block
    python scripts/results_page.py --check    # exit 1 if either differs from what it would write
"""

from __future__ import annotations

import argparse
import json
import string
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
PAGE = ROOT / "docs" / "results.md"
README = ROOT / "README.md"
START = "<!-- results:start -->"
END = "<!-- results:end -->"

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_specs import SPECS, Table  # noqa: E402  (beside this script, not a package)

#: The functions a field may apply to a path's values (a list, from ``[*]``): ``sum(rows[*].x)``;
#: the smallest and largest of none are None, shown as ``n/a``.
FUNCTIONS: dict[str, Any] = {
    "sum": sum,
    "len": len,
    "min": lambda v: min(v, default=None),
    "max": lambda v: max(v, default=None),
}


class _PathFormatter(string.Formatter):
    """A formatter whose fields are paths into a record's result (see :class:`Spec`), or one of
    :data:`FUNCTIONS` of a path; a value that is None is shown as ``n/a``."""

    def get_field(self, field_name: str, args: Sequence[Any], kwargs: Mapping[str, Any]) -> Any:
        name, paren, inner = field_name.partition("(")
        if paren and name in FUNCTIONS and inner.endswith(")"):
            return FUNCTIONS[name](lookup(kwargs, inner[:-1])), field_name
        return lookup(kwargs, field_name), field_name

    def format_field(self, value: Any, format_spec: str) -> Any:
        return "n/a" if value is None else super().format_field(value, format_spec)


def lookup(obj: Any, path: str) -> Any:
    """The value at ``path`` (``a.b``, ``a[2]``, ``a[label=auto]``) in ``obj``; KeyError if none.

    ``a[*].b`` is the list of every item's ``b`` (each ``[*]`` after the first joins the lists).
    """
    parts = [p for p in path.replace("[", ".[").split(".") if p]
    for i, part in enumerate(parts):
        if part == "[*]":
            if not isinstance(obj, list):
                raise KeyError(f"{path}: [*] of something that is not a list")
            rest = ".".join(parts[i + 1 :]).replace(".[", "[")
            if not rest:
                return list(obj)
            values = [lookup(item, rest) for item in obj]
            if "[*]" in rest:
                return [v for vs in values for v in vs]
            return values
        if part.startswith("["):
            inner = part[1:-1]
            if "=" in inner:
                key, value = inner.split("=", 1)
                matches = [o for o in obj if isinstance(o, dict) and str(o.get(key)) == value]
                if not matches:
                    raise KeyError(f"{path}: no item with {key} = {value}")
                obj = matches[0]
            else:
                obj = obj[int(inner)]
        else:
            if not isinstance(obj, dict) or part not in obj:
                raise KeyError(f"{path}: no key {part!r}")
            obj = obj[part]
    return obj


def fill(template: str, result: Mapping[str, Any], name: str) -> str:
    """``template`` with its paths read from ``result``; a missing path names the record."""
    try:
        return _PathFormatter().vformat(template, (), result)
    except KeyError as exc:
        raise KeyError(f"benchmarks/results/{name}.json: {exc.args[0]}") from None


def load_records(folder: Path = RESULTS) -> list[dict[str, Any]]:
    """Every record, in the order of :data:`SPECS` and then by name."""
    records = [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]
    for rec, path in zip(records, sorted(folder.glob("*.json")), strict=True):
        for field in ("name", "command", "date", "commit", "machine", "result", "wall_seconds"):
            if field not in rec:
                raise ValueError(f"{path}: the record has no field {field!r}")
    order = {name: i for i, name in enumerate(SPECS)}
    return sorted(records, key=lambda r: (order.get(r["name"], len(order)), r["name"]))


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _value(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return json.dumps(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list) and len(v) > 10 and all(isinstance(x, int | float) for x in v):
        return f"{len(v)} values from {min(v):.4g} to {max(v):.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def flatten(obj: Any, prefix: str = "") -> list[tuple[str, Any]]:
    """``(dotted key, value)`` for every leaf of ``obj``; lists of numbers stay whole."""
    if isinstance(obj, dict):
        out: list[tuple[str, Any]] = []
        for k in sorted(obj):
            out += flatten(obj[k], f"{prefix}.{k}" if prefix else str(k))
        return out
    if isinstance(obj, list) and any(isinstance(x, dict | list) for x in obj):
        out = []
        for i, x in enumerate(obj):
            out += flatten(x, f"{prefix}[{i}]")
        return out
    return [(prefix, obj)]


def commands(rec: Mapping[str, Any]) -> list[str]:
    """The record's setup commands, then its command."""
    return [s["command"] for s in rec.get("setup", [])] + [rec["command"]]


def headline_table(records: list[dict[str, Any]]) -> str:
    """The README's table: task, command, the number that matters, seconds; then the hardware."""
    rows = ["| task | command | result | seconds (load) |", "|---|---|---|---|"]
    shown = [r for r in records if r["name"] in SPECS]
    for rec in shown:
        spec = SPECS[rec["name"]]
        cmd = "; ".join(commands(rec))
        seconds = rec["wall_seconds"] + sum(s["wall_seconds"] for s in rec.get("setup", []))
        result = _cell(fill(spec.headline, rec["result"], rec["name"]))
        load = max(rec["load_before"], rec["load_after"])
        rows.append(f"| {spec.title} | `{_cell(cmd)}` | {result} | {seconds:.0f} ({load:.1f}) |")
    machines = sorted({_machine(r["machine"]) for r in shown})
    loads = [x for r in shown for x in (r["load_before"], r["load_after"])]
    dates = sorted(r["date"][:10] for r in shown)
    note = (
        f"Seconds are wall time on {' and '.join(machines)}, a machine shared with other work; "
        "in brackets the higher of the 1-minute load averages before and after the command "
        f"({min(loads):.1f} to {max(loads):.1f} over these runs), "
        f"recorded {dates[0]}" + (f" to {dates[-1]}" if dates[-1] != dates[0] else "") + "."
    )
    return "\n".join([*rows, "", note])


def rows_table(table: Table, result: Mapping[str, Any], name: str) -> list[str]:
    """The markdown table of ``table``: a row per item of the list at ``table.rows`` in
    ``result``, a column per ``(header, template)``, each template filled from the item."""
    items = lookup(result, table.rows)
    if not isinstance(items, list):
        raise KeyError(f"benchmarks/results/{name}.json: {table.rows} is not a list")
    lines = [table.caption, ""] if table.caption else []
    lines += ["| " + " | ".join(_cell(h) for h, _ in table.columns) + " |"]
    lines += ["|" + "---|" * len(table.columns)]
    for i, item in enumerate(items):
        try:
            cells = [_cell(fill(t, item, name)) for _, t in table.columns]
        except KeyError as exc:
            raise KeyError(f"{exc.args[0]} (in {table.rows}[{i}])") from None
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _machine(m: Mapping[str, Any]) -> str:
    mem = f", {m['memory_gb']:g} GB" if m.get("memory_gb") is not None else ""
    return f"{m['cpu']} ({m['cores']} cores{mem})"


def record_section(rec: dict[str, Any]) -> list[str]:
    """One record's section of the results page."""
    spec = SPECS.get(rec["name"])
    lines = [f"## {spec.title if spec else rec['name']}", ""]
    if spec:
        lines += [spec.what, ""]
    lines += ["```", *commands(rec), "```", ""]
    env = ", ".join(f"`{k}={v}`" for k, v in sorted(rec.get("environment", {}).items()))
    cpu = f" ({rec['cpu_seconds']:.1f} CPU s)" if "cpu_seconds" in rec else ""
    lines += [
        f"Recorded {rec['date']} on commit `{rec['commit']}`"
        + (" with changes under `src/`" if rec.get("src_modified") else "")
        + f", {_machine(rec['machine'])}, load average {rec['load_before']:.2f} before and "
        f"{rec['load_after']:.2f} after; {rec['wall_seconds']:.1f} s wall{cpu}"
        + (f"; {env}" if env else "")
        + f". Source: `benchmarks/results/{rec['name']}.json`.",
        "",
    ]
    if spec:
        lines += ["| value | measured |", "|---|---|"]
        lines += [f"| {k} | {_cell(fill(t, rec['result'], rec['name']))} |" for k, t in spec.keys]
        lines.append("")
    if spec and spec.table:
        lines += [*rows_table(spec.table, rec["result"], rec["name"]), ""]
    leaves = flatten(rec["result"])
    lines += [f'??? note "All {len(leaves)} values of this record"', ""]
    lines += ["    | key | value |", "    |---|---|"]
    lines += [f"    | `{k}` | {_cell(_value(v))} |" for k, v in leaves]
    if rec.get("timings"):
        lines += ["", '??? note "Timings of its stages (seconds)"', ""]
        lines += ["    | stage | seconds |", "    |---|---|"]
        lines += [f"    | `{k}` | {_value(v)} |" for k, v in flatten(rec["timings"])]
    return [*lines, ""]


def results_page(records: list[dict[str, Any]]) -> str:
    """The whole of ``docs/results.md``."""
    lines = [
        "# Results",
        "",
        "<!-- Made by scripts/results_page.py from benchmarks/results/*.json: do not edit. -->",
        "",
        "Every number on this page is read from a record in `benchmarks/results/`, written by "
        "`python benchmarks/record.py NAME -- COMMAND`: it runs the command from the repository "
        "root and keeps its own JSON output (a run folder's `metrics.json` and `timings.json`, "
        "or a benchmark's `--json` line) with the date, the commit, the machine and the load. "
        "`python scripts/results_page.py` renders this page and the README's table from them; "
        "a test checks that both equal what it renders.",
        "",
        "The machine is shared with other work, so each record gives the 1-minute load average "
        "before and after its command: on a loaded machine a command's wall time is longer than "
        "on a quiet one, and the benchmarks' ratios (a wall-clock time against a CPU time) are "
        "lower. The results themselves (success rates, EPIC, LP certificates) do not depend on "
        "the load: the same command and seed give the same `metrics.json`.",
        "",
        headline_table(records),
        "",
    ]
    for rec in records:
        lines += record_section(rec)
    return "\n".join(lines).rstrip() + "\n"


def readme_with_block(readme: str, table: str) -> str:
    """``readme`` with the text between its results markers replaced by ``table``."""
    if readme.count(START) != 1 or readme.count(END) != 1:
        raise ValueError(f"README.md must hold {START} and {END} once each")
    head, rest = readme.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{table}\n{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 on a change")
    args = parser.parse_args(argv)
    records = load_records()
    page = results_page(records)
    readme = readme_with_block(README.read_text(), headline_table(records))
    stale = [
        p for p, text in ((PAGE, page), (README, readme)) if not p.exists() or p.read_text() != text
    ]
    if args.check:
        for p in stale:
            print(f"{p.relative_to(ROOT)} differs from what scripts/results_page.py renders")
        return 1 if stale else 0
    from irlkit._io import atomic_write_text

    for p, text in ((PAGE, page), (README, readme)):
        if p in stale:
            atomic_write_text(p, text)
            print(f"wrote {p.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
