"""The command line's one error path and its shared argument checks.

Every command runs inside :class:`ErrorPathGroup`, the root group: an error from the library
(``ValueError`` including ``DatasetError``, ``OSError`` including ``FileNotFoundError`` and
``FileExistsError``, ``ImportError`` with its install hint, ``RuntimeError``) is printed as one
line ``error: MESSAGE`` on standard error and the command exits with status 2; anything else is
a bug in irlkit and exits with status 1 after ``error: internal error ...``. The traceback is
shown only with ``irlkit --debug ...``. Library messages name the file (or field); the checks
below name the flag.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import typer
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
LIBRARY_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError, ImportError, RuntimeError)
#: Click's own control flow (Exit and Abort are RuntimeErrors): passed through untouched.
_CONTROL: tuple[type[BaseException], ...] = (typer.Exit, typer.Abort)


def _debug(ctx: Any) -> bool:
    root = ctx.find_root() if ctx is not None else None
    return bool(root is not None and root.params.get("debug"))


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None and str(exc.filename) not in text:
        text = f"{exc.filename}: {text}"
    return text


class ErrorPathGroup(TyperGroup):
    """The root group: library errors become ``error: ...`` and exit 2 (see the module doc)."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except _CONTROL:
            raise
        except LIBRARY_ERRORS as exc:
            if _debug(ctx) or _is_click(exc):
                raise
            typer.echo(f"error: {_one_line(exc)}", err=True)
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
    never a plain file) and a folder that cannot be written, naming the user's path."""
    from irlkit._io import check_free

    check_free(Path(path), overwrite=overwrite, flag=flag)
