"""Command-line options made from an experiment's config dataclass: one source of defaults.

:func:`config_command` registers a Typer command whose options are the config's fields, in their
order: the help text is the field's entry in the class docstring's ``Attributes:`` section, and
the default shown is the field's own default (and its ``quick()`` variant's where that differs).
Every option defaults to "not given", so the config, not the command line, decides the value.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

__all__ = ["OVERWRITE_HELP", "config_command", "field_docs", "option_help"]

#: The help of every command's ``--overwrite`` that writes a run folder.
OVERWRITE_HELP = "Replace an existing --out run folder written by irlkit (never a file)."


def field_docs(cls: type) -> dict[str, str]:
    """``{field: text}`` from the ``Attributes:`` section of ``cls``'s docstring.

    An entry ``a, b: text`` documents both fields; continuation lines are joined.
    """
    doc = inspect.cleandoc(cls.__doc__ or "")
    lines = doc.split("\n")
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Attributes:")
    except StopIteration:
        return {}
    out: dict[str, str] = {}
    names: list[str] = []
    entry = re.compile(r"^    ([a-z_][a-z0-9_]*(?:, [a-z_][a-z0-9_]*)*): (.*)$")
    for line in lines[start + 1 :]:
        if line and not line.startswith(" "):
            break
        match = entry.match(line)
        if match:
            names = match.group(1).split(", ")
            for name in names:
                out[name] = match.group(2).strip()
        elif line.strip() and names:
            for name in names:
                out[name] += " " + line.strip()
    return {k: re.sub(r"``([^`]*)``", r"\1", v) for k, v in out.items()}


def _show(value: Any) -> str:
    if isinstance(value, tuple | list):
        return ",".join(str(v) for v in value)
    return "none" if value is None else str(value)


def option_help(cls: type, name: str) -> str:
    """The help of field ``name``: its docstring entry and its default(s), from ``cls`` itself."""
    text = field_docs(cls).get(name, "")
    text = re.sub(r":[a-z]+:`~?([^`]*)`", r"\1", text)
    text = re.split(r"(?<=[a-z0-9)])(?<!e\.g)(?<!i\.e)\. ", text, maxsplit=1)[0].rstrip(
        "."
    )  # the first sentence
    default = getattr(cls(), name)
    quick = getattr(cls.quick(), name) if hasattr(cls, "quick") else default
    shown = f"default {_show(default)}"
    if quick != default:
        shown += f"; --quick: {_show(quick)}"
    return f"{text} ({shown})" if text else f"({shown})"


def _kind(annotation: str) -> str:
    """ "bool", "int", "float", "tuple-int", "tuple-str" or "str" for a field annotation."""
    text = annotation.replace(" ", "")
    if text.startswith("tuple[int"):
        return "tuple-int"
    if text.startswith("tuple[str"):
        return "tuple-str"
    for kind in ("bool", "int", "float"):
        if text in (kind, f"{kind}|None"):
            return kind
    return "str"


_TYPES: dict[str, Any] = {
    "bool": bool | None,
    "int": int | None,
    "float": float | None,
    "str": str | None,
    "tuple-int": str | None,
    "tuple-str": list[str] | None,
}


def _convert(kind: str, value: Any, flag: str) -> Any:
    if value is None:
        return None
    if kind == "tuple-int":
        try:
            return tuple(int(v) for v in str(value).split(",") if v.strip())
        except ValueError:
            raise typer.BadParameter(
                f"{value!r} is not a comma-separated list of integers", param_hint=flag
            ) from None
    if kind == "tuple-str":
        return tuple(value) if value else None
    return value


def config_command(
    app: typer.Typer,
    name: str,
    cls: type,
    execute: Callable[[Any, Path | None, bool], None],
    *,
    doc: str,
    flags: dict[str, str] | None = None,
    argument: str | None = None,
    adjust: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
    skip: tuple[str, ...] = (),
    extras: dict[str, tuple[Any, Any]] | None = None,
    intercept: Callable[[dict[str, Any], dict[str, Any], bool, Path | None, bool], bool]
    | None = None,
    precheck: Callable[[dict[str, Any]], None] | None = None,
) -> None:
    """Register ``name`` on ``app`` with one option per field of ``cls`` (plus --quick, --out,
    --overwrite).

    Args:
        execute: ``(config, out, overwrite) -> None`` runs the experiment and prints its
            summary; ``overwrite`` (``--overwrite``) lets it replace an existing ``out`` that is
            a run folder irlkit wrote (:func:`irlkit._io.replacing_dir`). It is not a config
            field, so it never enters ``config.json``.
        doc: the command's help.
        flags: option spellings by field (e.g. ``{"n_states": "--states"}``; a bool field may
            give ``"--on/--off"``); default ``--field-name``.
        argument: a field taken as the positional argument instead of an option.
        adjust: rewrites the given values (``None`` = not given) before the config is built.
        skip: fields not offered on the command line.
        extras: options that are not fields of ``cls``, by parameter name: ``(annotation,
            typer.Option(...))``.
        intercept: ``(extras, given, quick, out, overwrite) -> handled``, called before the
            config is built with the extras' values and the given fields; when it returns True
            the command has been handled and ``execute`` is not called.
        precheck: ``(given) -> None`` checks the given values (``None`` = not given) before the
            config is built, so that its errors name the flags rather than the fields.
    """
    spellings = flags or {}
    fields = [f for f in dataclasses.fields(cls) if f.name not in skip]
    kinds = {f.name: _kind(str(f.type)) for f in fields}
    params: list[inspect.Parameter] = []
    for f in fields:
        kind = kinds[f.name]
        help_text = option_help(cls, f.name)
        if f.name == argument:
            text = option_help(cls, f.name).rsplit(" (default", 1)[0]
            info: Any = typer.Argument(help=text, show_default=False)
            annotation: Any = str
        else:
            flag = spellings.get(f.name, "--" + f.name.replace("_", "-"))
            if kind == "bool" and "/" not in flag:
                flag = f"{flag}/--no-{flag[2:]}"
            info = typer.Option(None, flag, help=help_text, show_default=False)
            annotation = _TYPES[kind]
        params.append(
            inspect.Parameter(
                f.name, inspect.Parameter.KEYWORD_ONLY, default=info, annotation=annotation
            )
        )
    extra = extras or {}
    for pname, (annotation, info) in extra.items():
        params.append(
            inspect.Parameter(
                pname, inspect.Parameter.KEYWORD_ONLY, default=info, annotation=annotation
            )
        )
    has_quick = hasattr(cls, "quick")
    if has_quick:
        params.append(
            inspect.Parameter(
                "quick",
                inspect.Parameter.KEYWORD_ONLY,
                default=typer.Option(False, help="A small, fast variant (for CI)."),
                annotation=bool,
            )
        )
    params.append(
        inspect.Parameter(
            "out",
            inspect.Parameter.KEYWORD_ONLY,
            default=typer.Option(None, help=f"Run folder (default runs/{name}-TIME)."),
            annotation=Path | None,
        )
    )
    params.append(
        inspect.Parameter(
            "overwrite",
            inspect.Parameter.KEYWORD_ONLY,
            default=typer.Option(False, help=OVERWRITE_HELP),
            annotation=bool,
        )
    )

    def command(**kwargs: Any) -> None:
        quick = bool(kwargs.pop("quick", False))
        out = kwargs.pop("out", None)
        overwrite = bool(kwargs.pop("overwrite", False))
        extra_values = {k: kwargs.pop(k) for k in extra}
        given = {
            k: _convert(kinds[k], v, spellings.get(k, "--" + k.replace("_", "-")))
            for k, v in kwargs.items()
        }
        if intercept is not None and intercept(extra_values, given, quick, out, overwrite):
            return
        if adjust is not None:
            given = adjust(given)
        if precheck is not None:
            precheck(given)
        chosen = {k: v for k, v in given.items() if v is not None}
        try:
            config = cls.quick(**chosen) if quick else cls(**chosen)  # type: ignore[attr-defined]
        except (TypeError, ValueError) as err:
            raise typer.BadParameter(str(err)) from None
        execute(config, out, overwrite)

    command.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    command.__doc__ = doc
    command.__name__ = name.replace("-", "_")
    app.command(name)(command)
