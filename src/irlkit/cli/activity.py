"""`irlkit activity`: the reward behind computer activity (ActivityWatch exports), and personas."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table
from typer.core import TyperGroup

from irlkit._run_folder import check_replaceable
from irlkit.cli._errors import check_discount

__all__ = [
    "analyze_cmd",
    "app",
    "is_simulated_export",
    "personas_cmd",
    "simulate_cmd",
    "uncategorised_cmd",
]


class _DefaultAnalyze(TyperGroup):
    """A group whose unknown first word is an EXPORT: ``activity X`` is ``activity analyze X``;
    its ``--help`` shows the analysis' options after the subcommands."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and args[0] not in ("--help", "-h"):
            args = ["analyze", *args]
        return super().parse_args(ctx, args)

    def format_help(self, ctx: Any, formatter: Any) -> None:
        super().format_help(ctx, formatter)
        cmd = self.get_command(ctx, "analyze")
        if cmd is not None:
            sub = type(ctx)(cmd, info_name="analyze", parent=ctx)
            formatter.write_paragraph()
            cmd.format_help(sub, formatter)


app = typer.Typer(
    cls=_DefaultAnalyze,
    no_args_is_help=True,
    help="Recover the reward behind your computer activity: `irlkit activity EXPORT [OPTIONS]`, "
    "or `simulate` / `personas`.",
)


def _parse_step(text: str) -> float:
    """'1m', '90s', '2' (minutes) -> minutes."""
    t = text.strip().lower()
    try:
        if t.endswith("m"):
            minutes = float(t[:-1])
        elif t.endswith("s"):
            minutes = float(t[:-1]) / 60.0
        else:
            minutes = float(t)
    except ValueError:
        raise ValueError(f"--step {text!r} is not a step like 1m or 30s") from None
    if not math.isfinite(minutes) or minutes <= 0:
        raise ValueError(f"--step {text!r} must be a positive time like 1m or 30s")
    return minutes


def _parse_edges(text: str | None) -> tuple[float, ...] | None:
    """'0,5,15' (minutes) -> (0.0, 5.0, 15.0); None or '' -> None."""
    if text is None or not text.strip():
        return None
    out = []
    for i, tok in enumerate(text.split(",")):
        try:
            out.append(float(tok))
        except ValueError:
            raise ValueError(
                f"--break-edges {text!r}: item {i} ({tok.strip()!r}) is not a number of "
                "minutes; expected e.g. 0,5,15"
            ) from None
    return tuple(out)


#: The analysis' arguments as the flags that set them.
_FLAGS = {
    "method": "--method",
    "break_edges": "--break-edges",
    "break_span": "--break-span",
    "intervals": "--intervals",
    "bootstrap": "--bootstrap",
    "min_visits": "--min-visits",
    "min_days": "--min-days",
    "min_bootstrap_days": "--min-bootstrap-days",
    "hour_blocks": "--hour-blocks",
    "gamma": "--gamma",
    "timezone": "--timezone",
    "day_start": "--day-start",
    "utc_offset_hours": "--utc-offset",
    "step_minutes": "--step",
    "groups": "--groups",
}
_ARGUMENT = re.compile(r"\b(" + "|".join(_FLAGS) + r")=(\([^)]*\)|None|'[^']*'|[^\s;,]+)")
#: A field named as the subject of a check ("step_minutes must be positive", "bootstrap and
#: min_visits must be"): a name with an underscore anywhere, a plain word only before "must".
_SUBJECT = re.compile(
    r"\b(" + "|".join(k for k in _FLAGS if "_" in k) + r")\b"
    r"|\b(" + "|".join(k for k in _FLAGS if "_" not in k) + r")\b(?= must| and [a-z_]+ must)"
)


def _as_flags(message: str, flags: dict[str, str] | None = None) -> str:
    """A library message with ``name=value`` arguments, and the fields its checks name, spelled
    as the flags that set them (``flags``: name -> flag; default the analysis' own)."""
    table = _FLAGS if flags is None else flags
    argument, subject = (_ARGUMENT, _SUBJECT) if flags is None else _patterns(table)

    def flag(m: re.Match[str]) -> str:
        name, value = table[m[1]], m[2]
        if value == "None":
            return f"no {name}"
        return f"{name} {value.strip('()').replace(', ', ',').strip(chr(39))}"

    message = argument.sub(flag, message)
    return subject.sub(lambda m: table[m[1] or m[2]], message)


def _patterns(table: dict[str, str]) -> tuple[re.Pattern[str], re.Pattern[str]]:
    """The ``name=value`` and ``name must`` patterns of the names of ``table``."""
    names = "|".join(table)
    return (
        re.compile(r"\b(" + names + r")=(\([^)]*\)|None|'[^']*'|[^\s;,]+)"),
        re.compile(r"\b(" + names + r")\b()(?= must)"),
    )


def _read_input(export: list[Path] | None, server: str | None) -> list[Any]:
    """The buckets of the export files or of the server (errors are ValueErrors)."""
    if server is not None:
        from irlkit.activity.server import read_server

        return read_server(server)
    from irlkit.activity.files import load_export

    return load_export([str(p) for p in export or []])


@app.command("analyze")
def analyze_cmd(
    export: list[Path] = typer.Argument(None, help="ActivityWatch export(s): JSON or CSV."),
    server: str | None = typer.Option(
        None, help="Read a running ActivityWatch instead, e.g. http://localhost:5600."
    ),
    rules: Path | None = typer.Option(None, help="Category rules (ActivityWatch JSON)."),
    groups: list[str] = typer.Option(
        [],
        "--groups",
        help="NAME=CATEGORY[,CATEGORY...]; repeat per group (default Work, Entertainment).",
    ),
    step: str = typer.Option("1m", help="Time step, e.g. 1m or 30s."),
    method: str = typer.Option("mce", help="maxent, mce or lp."),
    gamma: float = typer.Option(0.95, help="Discount per step."),
    hour_blocks: int = typer.Option(1, help="Blocks of the day in the state (1 = none)."),
    intervals: str = typer.Option(
        "auto",
        help="Intervals shown: profile (likelihood ratio), bootstrap, or auto (profile for "
        "maxent and mce, bootstrap for lp).",
    ),
    bootstrap: int = typer.Option(50, help="Bootstrap resamples over days."),
    min_visits: int = typer.Option(
        20, help='States seen fewer times are shown as "not enough data", never estimated.'
    ),
    min_days: int = typer.Option(2, help="Fewer days: a verdict instead of a fit (exit 0)."),
    min_bootstrap_days: int = typer.Option(
        10, help="Fewer days: no bootstrap over days (the report says why)."
    ),
    seed: int = typer.Option(0, help="Seed of the bootstrap."),
    utc_offset: float | None = typer.Option(
        None, help="Local time = UTC + this many hours, all year (instead of --timezone)."
    ),
    timezone: str | None = typer.Option(
        None,
        "--timezone",
        help="Your time zone, an IANA name such as Europe/Berlin (daylight saving included); "
        "default: this machine's zone.",
    ),
    day_start: str = typer.Option(
        "04:00", help="Local time your days begin at (ActivityWatch's setting; default 04:00)."
    ),
    persona: str | None = typer.Option(None, help="Compare with this persona's true reward."),
    break_edges: str | None = typer.Option(
        None,
        help="Minutes, e.g. 0,5,15: the state also carries the length of the previous stretch "
        "(for Work, the break before it) in these buckets, so the summary can say how long a "
        "break must be. Off by default.",
    ),
    break_span: int = typer.Option(
        1, help="How many first stretch buckets the previous stretch's length enters."
    ),
    out: Path | None = typer.Option(None, help="Run folder (default runs/activity-TIMESTAMP)."),
    overwrite: bool = typer.Option(
        False, help="Replace an existing --out run folder written by irlkit (never a file)."
    ),
    progress: bool = typer.Option(True, help="Show progress."),
) -> None:
    """Analyse an export and write a run folder (config, metrics, figures, report)."""
    from irlkit.activity.analysis import analyze_buckets
    from irlkit.activity.fit import AnalysisConfig
    from irlkit.activity.report import write_run

    check_discount(gamma)
    config = AnalysisConfig(
        break_edges=_parse_edges(break_edges),
        break_span=break_span,
        method=method,
        rules=None if rules is None else str(rules),
        groups=tuple(groups),
        step_minutes=_parse_step(step),
        hour_blocks=hour_blocks,
        gamma=gamma,
        intervals=intervals,
        bootstrap=bootstrap,
        min_visits=min_visits,
        min_days=min_days,
        min_bootstrap_days=min_bootstrap_days,
        seed=seed,
        utc_offset_hours=utc_offset,
        timezone=timezone,
        day_start=day_start,
        persona=persona,
    )
    try:
        config.validate()  # bad options fail before the export is read
    except ValueError as e:
        raise ValueError(_as_flags(str(e))) from None
    target = out if out is not None else Path("runs") / time.strftime("activity-%Y%m%d-%H%M%S")
    # before the analysis; never an export, a file, or a folder holding files irlkit did not write
    check_replaceable(target, overwrite=overwrite)
    _one_input(export, server)
    inputs = [server] if server is not None else [str(p) for p in export]
    try:
        res = analyze_buckets(_read_input(export, server), config, progress=progress)
    except ValueError as e:
        raise ValueError(_as_flags(str(e))) from None
    write_run(res, target, inputs=inputs, overwrite=overwrite)
    typer.echo(res.summary)
    typer.echo(f"run folder: {target}")


#: The same command under the docs' spelling (hidden from --help).
app.command("analyse", hidden=True)(analyze_cmd)


def _one_input(export: list[Path] | None, server: str | None) -> None:
    """Refuse both or neither of EXPORT and --server."""
    if bool(export) == (server is not None):
        raise ValueError("give EXPORT file(s) or --server URL (one of them)")


@app.command("simulate")
def simulate_cmd(
    persona: str = typer.Option(..., help="Persona name (see `irlkit activity personas`)."),
    days: int = typer.Option(30, help="Days to simulate."),
    seed: int = typer.Option(0, help="Random seed."),
    out: Path = typer.Option(..., help="Output export file (.json)."),
    rust: bool = typer.Option(False, help="Write the Rust server's form (events keep ids)."),
    overwrite: bool = typer.Option(
        False, help="Replace an existing --out that irlkit's simulator wrote (never another file)."
    ),
    replace_export: bool = typer.Option(
        False,
        "--replace-export",
        help="Replace an existing --out file even when irlkit's simulator did not write it (a "
        "real ActivityWatch export there is lost).",
    ),
) -> None:
    """Write an ActivityWatch export generated by a persona with a known reward."""
    from irlkit._io import check_free, write_json
    from irlkit.activity.personas import check_simulation, get_persona, simulate_export

    p = get_persona(persona)
    try:
        check_simulation(p, days)  # before any work: the days, and the memory they need
    except ValueError as e:
        raise ValueError(_as_flags(str(e), {"days": "--days"})) from None
    check_free(
        out,
        overwrite=overwrite or replace_export,
        replaceable=_is_file if replace_export else is_simulated_export,
        what="an ActivityWatch export irlkit's simulator wrote (pass --replace-export to "
        "replace any file)",
    )
    export: dict[str, Any] = simulate_export(p, days, seed, rust=rust)
    write_json(out, export)
    n = sum(len(b["events"]) for b in export["buckets"].values())
    typer.echo(f"wrote {out}: {n} events, {days} days of persona {persona!r}")


def _is_file(path: Path) -> bool:
    """Whether ``path`` is a regular file (not a folder, nor a link)."""
    return path.is_file() and not path.is_symlink()


def is_simulated_export(path: Path) -> bool:
    """Whether ``path`` is a regular file that irlkit's simulator wrote (its marker first)."""
    from irlkit.activity.personas import has_simulation_marker

    if not _is_file(path):
        return False
    try:
        with path.open("rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    return has_simulation_marker(head)


@app.command("personas")
def personas_cmd() -> None:
    """List the shipped personas."""
    from irlkit.activity.personas import persona_table

    table = Table("name", "description")
    for name, desc in persona_table():
        table.add_row(name, desc)
    Console().print(table)


@app.command("uncategorised")
def uncategorised_cmd(
    export: list[Path] = typer.Argument(None, help="ActivityWatch export(s): JSON or CSV."),
    server: str | None = typer.Option(None, help="Read a running ActivityWatch instead."),
    rules: Path | None = typer.Option(None, help="Category rules (ActivityWatch JSON)."),
    top: int = typer.Option(20, min=1, help="How many apps and domains to list."),
) -> None:
    """List the apps and web domains taking the most time that no rule matches (terminal only;
    titles and full URLs are never shown)."""
    from irlkit.activity.categories import load_rules
    from irlkit.activity.uncategorised import uncategorised_time

    _one_input(export, server)
    rule_list = None if rules is None else load_rules(rules)
    res = uncategorised_time(_read_input(export, server), rules=rule_list)
    share = res.uncategorised_minutes / max(res.active_minutes, 1e-9)
    typer.echo(
        f"{res.active_minutes:.0f} active minutes; {res.uncategorised_minutes:.0f} "
        f"({100 * share:.0f}%) match no rule and count as Other; "
        f"{res.other_rule_minutes:.0f} are Other by a rule."
    )
    # the entries add up to the uncategorised minutes: each share is of that total
    table = Table("kind", "name", "app", "minutes", "share")
    total = max(res.uncategorised_minutes, 1e-9)
    for row in res.entries[:top]:
        table.add_row(
            row.kind, row.name, row.label, f"{row.minutes:.1f}", f"{100 * row.minutes / total:.0f}%"
        )
    Console().print(table)
    if len(res.entries) > top:
        rest = sum(r.minutes for r in res.entries[top:])
        typer.echo(f"{len(res.entries) - top} more (--top) hold {rest:.1f} minutes.")
