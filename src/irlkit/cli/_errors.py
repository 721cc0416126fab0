"""The command line's one error path and its shared argument checks.

Every command runs inside :class:`ErrorPathGroup`, the root group: an error from the library
(``ValueError`` including ``DatasetError``, ``OSError`` including ``FileNotFoundError`` and
``FileExistsError``, ``ImportError`` with its install hint, ``RuntimeError``) is printed as one
line ``error: MESSAGE`` on standard error and the command exits with status 2; anything else is
a bug in irlkit and exits with status 1 after ``error: internal error ...``. The traceback is
shown only with ``irlkit --debug ...``. Click's and Typer's own usage errors (an unknown option,
a value that is not a number, a missing argument) are printed the same way by the group's
``main``: one line, exit 2, no usage block and no box. A config field a message names
(``n_states``) is written as the flag of the command that raised it (``--states``), read from
the command's own options, so that every command (whatever module defines it) names the flag as
typed; the checks below name the flag themselves.
"""

from __future__ import annotations

import math
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import typer
from typer import _click as click  # Typer's own copy of Click: its exceptions and contexts
from typer._click import exceptions as _exc
from typer.core import TyperGroup

__all__ = [
    "LIBRARY_ERRORS",
    "ErrorPathGroup",
    "check_at_least",
    "check_discount",
    "check_out",
    "check_positive",
]

#: Exceptions that are the user's input, not irlkit's bug: printed as one line, exit status 2.
LIBRARY_ERRORS: tuple[type[BaseException], ...] = (
    ValueError,
    OSError,
    ImportError,
    RuntimeError,
    MemoryError,
)
#: Click's own control flow (Exit and Abort are RuntimeErrors): passed through untouched.
_CONTROL: tuple[type[BaseException], ...] = (typer.Exit, typer.Abort)


def _debug(ctx: Any) -> bool:
    root = ctx.find_root() if ctx is not None else None
    return bool(root is not None and root.params.get("debug"))


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    if isinstance(exc, MemoryError):
        text = f"not enough memory: {text}; choose smaller sizes"
    if isinstance(exc, OSError) and exc.filename is not None and str(exc.filename) not in text:
        text = f"{exc.filename}: {text}"
    return " ".join(text.split())  # one line


def option_flags(command: click.Command | None) -> dict[str, str]:
    """``{parameter name: flag as typed}`` of ``command``'s options (``n_states: --states``)."""
    if command is None:
        return {}
    out: dict[str, str] = {}
    for param in command.params:
        if param.param_type_name == "option" and param.name and param.opts:
            out[param.name] = next((o for o in param.opts if o.startswith("--")), param.opts[0])
        elif param.param_type_name == "argument" and param.name:
            out[param.name] = param.name.upper()
    return out


def name_flags(text: str, flags: dict[str, str]) -> str:
    """``text`` with the config fields it names replaced by their flags.

    A field with an underscore (``n_states``, ``grid_shape``) is replaced wherever it stands as
    a word; any other field only where it opens the message (``gamma must be ...``), since a
    plain word (``seed``) may be prose.
    """
    for name, flag in sorted(flags.items(), key=lambda kv: -len(kv[0])):
        if flag == name.upper():  # an argument: Click quotes its name ("for 'task'")
            text = text.replace(f"'{name}'", flag)
        if "_" in name:
            # a word, not part of a path or a file name (my_run/n_states.json)
            text = re.sub(rf"(?<![\w\-/.]){re.escape(name)}(?![\w\-/]|\.\w)", flag, text)
        else:
            text = re.sub(rf"^(['\"]?){re.escape(name)}\1(?![\w-])", flag, text, count=1)
    return text


def _leaf_command(tb: TracebackType | None) -> click.Command | None:
    """The innermost command being invoked when the error was raised (from its traceback)."""
    found: click.Command | None = None
    while tb is not None:
        ctx = tb.tb_frame.f_locals.get("ctx")
        if isinstance(ctx, click.Context):
            found = ctx.command
        tb = tb.tb_next
    return found


def usage_line(exc: _exc.ClickException) -> str:
    """A Click/Typer usage error as one line naming the flag (no usage block, no box)."""
    if isinstance(exc, _exc.BadParameter) and exc.param_hint is None and exc.param is None:
        text = exc.message
    else:
        text = exc.format_message()
    ctx = getattr(exc, "ctx", None)
    return _one_line(ValueError(name_flags(text, option_flags(ctx.command if ctx else None))))


class ErrorPathGroup(TyperGroup):
    """The root group: library errors become ``error: ...`` and exit 2 (see the module doc)."""

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        windows_expand_args: bool = True,
        **extra: Any,
    ) -> Any:
        """Click's main, with its usage errors printed as one ``error: ...`` line, exit 2."""
        run = super().main
        if not standalone_mode:
            return run(args, prog_name, complete_var, False, windows_expand_args, **extra)
        try:
            code = run(args, prog_name, complete_var, False, windows_expand_args, **extra)
        except _exc.NoArgsIsHelpError as exc:
            typer.echo(exc.ctx.get_help() if exc.ctx else exc.format_message())
            sys.exit(2)
        except _exc.ClickException as exc:
            if "--debug" in (sys.argv[1:] if args is None else list(args))[:1]:
                raise
            typer.echo(f"error: {usage_line(exc)}", err=True)
            sys.exit(2)
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            sys.exit(1)
        sys.exit(code if isinstance(code, int) else 0)

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except _CONTROL:
            raise
        except LIBRARY_ERRORS as exc:
            if _debug(ctx) or _is_click(exc):
                raise
            text = name_flags(_one_line(exc), option_flags(_leaf_command(exc.__traceback__)))
            typer.echo(f"error: {text}", err=True)
            raise typer.Exit(2) from None
        except Exception as exc:
            if _debug(ctx) or _is_click(exc):
                raise
            typer.echo(
                f"error: internal error {type(exc).__name__}: {_one_line(exc)} (a bug in irlkit; "
                "run with irlkit --debug ... for the traceback)",
                err=True,
            )
            raise typer.Exit(1) from None


def _is_click(exc: BaseException) -> bool:
    # usage errors (bad flags) keep Click's own message and exit status 2
    return type(exc).__module__.startswith(("click", "typer"))


# ------------------------------------------------------------------------ argument checks


def check_discount(value: float | None, flag: str = "--gamma", *, why: str = "") -> None:
    """``value`` (None passes) must be in ``[0, 1)``: every command's discount, the same range."""
    if value is None:
        return
    if not (math.isfinite(value) and 0.0 <= value < 1.0):
        hint = f" ({why})" if why else ""
        raise ValueError(f"{flag} must be in [0, 1); got {value}{hint}")


def check_positive(value: float | None, flag: str) -> None:
    """``value`` (None passes) must be a finite number > 0."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ValueError(f"{flag} must be a finite number > 0; got {value}")


def check_at_least(value: float | None, least: float, flag: str) -> None:
    """``value`` (None passes) must be a finite number >= ``least``."""
    if value is not None and not (math.isfinite(value) and value >= least):
        raise ValueError(f"{flag} must be a finite number >= {least:g}; got {value}")


def check_out(
    path: str | os.PathLike[str], *, overwrite: bool = False, flag: str = "--out"
) -> None:
    """Before any work: refuse an existing run folder (unless ``overwrite`` and irlkit wrote it;
    never a plain file) and a folder that cannot be written, naming the user's path.

    The stricter rule, which also refuses a run folder holding files irlkit did not write, is
    :func:`irlkit._run_folder.check_replaceable` (what the run commands and ``clone`` use)."""
    from irlkit._io import check_free

    check_free(Path(path), overwrite=overwrite, flag=flag)
