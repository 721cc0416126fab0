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

__all__ = [
    "OVERWRITE_HELP",
    "config_command",
    "field_docs",
    "first_sentence",
    "option_help",
    "split_list",
]

#: The help of every command's ``--overwrite`` that writes a run folder.
OVERWRITE_HELP = "Replace an existing --out run folder written by irlkit (never a file)."


def _entries(cls: type) -> list[tuple[list[str], str]]:
    """``(names, text)`` of each entry of the ``Attributes:`` section of ``cls``'s docstring."""
    doc = inspect.cleandoc(cls.__doc__ or "")
    lines = doc.split("\n")
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Attributes:")
    except StopIteration:
        return []
    out: list[tuple[list[str], str]] = []
    entry = re.compile(r"^    ([a-z_][a-z0-9_]*(?:, [a-z_][a-z0-9_]*)*): (.*)$")
    for line in lines[start + 1 :]:
        if line and not line.startswith(" "):
            break
        match = entry.match(line)
        if match:
            out.append((match.group(1).split(", "), match.group(2).strip()))
        elif line.strip() and out and not line.strip().startswith("(the rest as in"):
            out[-1] = (out[-1][0], out[-1][1] + " " + line.strip())
    return [(names, re.sub(r"``([^`]*)``", r"\1", text)) for names, text in out]


def field_docs(cls: type) -> dict[str, str]:
    """``{field: text}`` from the ``Attributes:`` section of ``cls``'s docstring.

    An entry ``a, b: text`` documents both fields; continuation lines are joined. A field the
    section leaves out takes its entry from the class that a line ``(the rest as in
    :class:`Other`)`` names (in ``cls``'s module).
    """
    out = {name: text for names, text in _entries(cls) for name in names}
    rest = re.search(r"\(the rest as in :class:`~?([A-Za-z_.]+)`\)", cls.__doc__ or "")
    if rest is not None:
        import sys

        other = getattr(sys.modules.get(cls.__module__), rest.group(1).rsplit(".", 1)[-1], None)
        if isinstance(other, type) and other is not cls:
            out = {**field_docs(other), **out}
    return out


def _group(cls: type, name: str) -> list[str]:
    """The fields documented together with ``name`` (``a, b: text``), ``[name]`` alone."""
    for names, _ in _entries(cls):
        if name in names:
            return names
    return [name]


def first_sentence(text: str) -> str:
    """``text`` up to its first full stop that ends a sentence: one followed by a capital
    letter, outside parentheses (so ``(eq. 14; ...)`` and ``e.g. x`` stay whole)."""
    depth = 0
    for i, char in enumerate(text):
        if char == "(":
            depth += 1
        elif char == ")":
            depth = max(depth - 1, 0)
        elif char == "." and depth == 0 and re.match(r"\. +[A-Z]", text[i:]):
            if i >= _SHORT:
                return text[:i]
            rest = first_sentence(text[i + 1 :].lstrip())  # too short alone: one more
            return f"{text[: i + 1]} {rest}"
    return text.rstrip().rstrip(".")


#: A first sentence shorter than this takes the next one along ("their width. NR00 ...").
_SHORT = 12
#: One spelling per field across every command (``--states`` as ``--heldout``, ``--eval``).
CANONICAL_FLAGS = {
    "n_states": "--states",
    "n_heldout": "--heldout",
    "held_out": "--heldout",
    "n_eval": "--eval",
    "n_improved": "--improved",
    "n_control": "--controls",
}
#: The old spellings, still accepted (hidden from the help) so that old commands work.
HIDDEN_ALIASES = {
    "--heldout": ("--held-out",),
    "--eval": ("--n-eval",),
    "--improved": ("--n-improved",),
    "--controls": ("--n-control",),
}


def _show(value: Any) -> str:
    if isinstance(value, tuple | list):
        return ",".join(str(v) for v in value)
    return "none" if value is None else str(value)


def option_help(cls: type, name: str, flags: dict[str, str] | None = None) -> str:
    """The help of field ``name``: its docstring entry's first sentence and its default(s), from
    ``cls`` itself; an entry shared by several fields (``n_states, n_heldout: ...``) says which
    of them this option is, by ``flags`` (field: flag; default ``--field-name``)."""
    text = field_docs(cls).get(name, "")
    text = re.sub(r":[a-z]+:`~?([^`]*)`", r"\1", text)
    text = first_sentence(text)
    group = _group(cls, name)
    if text and len(group) > 1:
        spelled = [(flags or {}).get(n, "--" + n.replace("_", "-")) for n in group]
        ordinal = ("first", "second", "third", "fourth")[min(group.index(name), 3)]
        text += f"; this option is the {ordinal} of {', '.join(spelled)}"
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
        return split_list(value) or None
    return value


def split_list(values: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """The entries of a repeated list option, each value also split at its commas
    (``--method mce,mlirl`` as ``--method mce --method mlirl``), empty entries dropped; a value
    starting ``file:`` is a path and is kept whole (a path may hold a comma)."""
    out: list[str] = []
    for value in values or ():
        text = str(value)
        parts = [text] if text.strip().startswith("file:") else text.split(",")
        out += [p.strip() for p in parts if p.strip()]
    return tuple(out)


def _keyword(name: str, info: Any, annotation: Any) -> inspect.Parameter:
    return inspect.Parameter(
        name, inspect.Parameter.KEYWORD_ONLY, default=info, annotation=annotation
    )


def _field_params(
    cls: type,
    fields: list[Any],
    kinds: dict[str, str],
    spellings: dict[str, str],
    argument: str | None,
) -> tuple[list[inspect.Parameter], dict[str, str]]:
    """The command's parameters of ``cls``'s fields (an old spelling of a flag as a hidden
    parameter before it), and ``{hidden parameter: the field it stands for}``."""
    params: list[inspect.Parameter] = []
    aliases: dict[str, str] = {}
    for f in fields:
        kind = kinds[f.name]
        help_text = option_help(cls, f.name, spellings)
        if f.name == argument:
            text = help_text.rsplit(" (default", 1)[0]
            params.append(_keyword(f.name, typer.Argument(help=text, show_default=False), str))
            continue
        flag = spellings.get(f.name, "--" + f.name.replace("_", "-"))
        if kind == "bool" and "/" not in flag:
            flag = f"{flag}/--no-{flag[2:]}"
        for i, old in enumerate(HIDDEN_ALIASES.get(flag, ())):
            aliases[f"alias_{i}_{f.name}"] = f.name
            hidden = typer.Option(None, old, hidden=True, show_default=False)
            params.append(_keyword(f"alias_{i}_{f.name}", hidden, _TYPES[kind]))
        info = typer.Option(None, flag, help=help_text, show_default=False)
        params.append(_keyword(f.name, info, _TYPES[kind]))
    return params, aliases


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
    spellings = {**CANONICAL_FLAGS, **(flags or {})}
    fields = [f for f in dataclasses.fields(cls) if f.name not in skip]
    kinds = {f.name: _kind(str(f.type)) for f in fields}
    params, aliases = _field_params(cls, fields, kinds, spellings, argument)
    extra = extras or {}
    for pname, (annotation, info) in extra.items():
        params.append(_keyword(pname, info, annotation))
    if hasattr(cls, "quick"):
        quick_info = typer.Option(False, help="A small, fast variant (for CI).")
        params.append(_keyword("quick", quick_info, bool))
    out_info = typer.Option(None, help=f"Run folder (default runs/{name}-TIME).")
    params.append(_keyword("out", out_info, Path | None))
    params.append(_keyword("overwrite", typer.Option(False, help=OVERWRITE_HELP), bool))

    def command(**kwargs: Any) -> None:
        quick = bool(kwargs.pop("quick", False))
        out = kwargs.pop("out", None)
        overwrite = bool(kwargs.pop("overwrite", False))
        extra_values = {k: kwargs.pop(k) for k in extra}
        for pname, field_name in aliases.items():  # an old spelling stands for the field
            value = kwargs.pop(pname)
            if value is not None:
                if kwargs.get(field_name) is not None:
                    flag = spellings[field_name]
                    raise typer.BadParameter(f"{flag} is given twice (also by its old name)")
                kwargs[field_name] = value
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
