"""Memory bounds checked before allocating: a run's estimate against what the machine has.

:func:`check_memory` refuses an estimate above the memory available (``MemAvailable`` of
``/proc/meminfo``, else the physical pages ``os.sysconf`` reports), with both numbers in the
message, so that a size typed by mistake fails at once with a one-line error instead of a
``MemoryError`` (or the kernel's OOM killer) minutes into a run. The environment variable
:data:`ENV_VAR` (bytes, or with a unit: ``512M``, ``2G``) overrides the available memory, for
tests and for a user who knows better.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

__all__ = ["ENV_VAR", "available_memory", "check_memory", "format_bytes"]

#: Overrides the available memory (bytes, or ``NK``/``NM``/``NG``/``NT``).
ENV_VAR = "IRLKIT_AVAILABLE_MEMORY"

_UNITS = {"": 1, "B": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def _parse_size(text: str) -> int:
    match = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([KMGT]?)(?:i?B)?\s*", text, flags=re.IGNORECASE)
    if match is None:
        raise ValueError(f"{ENV_VAR}={text!r} is not a size in bytes (e.g. 2000000000, 512M or 2G)")
    return int(float(match.group(1)) * _UNITS[match.group(2).upper()])


def _meminfo_available(path: Path = Path("/proc/meminfo")) -> int | None:
    try:
        text = path.read_text(encoding="ascii", errors="replace")
    except OSError:
        return None
    match = re.search(r"^MemAvailable:\s+(\d+)\s*kB", text, flags=re.MULTILINE)
    return int(match.group(1)) * 1024 if match else None


def available_memory() -> int:
    """Bytes of memory a new allocation can have: :data:`ENV_VAR` if set, else the kernel's
    ``MemAvailable``, else the physical memory (``os.sysconf``)."""
    override = os.environ.get(ENV_VAR)
    if override:
        return _parse_size(override)
    found = _meminfo_available()
    if found is not None:
        return found
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # no sysconf: nothing to bound against
        return 1 << 62


def format_bytes(n: float) -> str:
    """``n`` bytes as ``'29.8 GiB'``."""
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(value) < 1024 or unit == "TiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    raise AssertionError("unreachable")


def check_memory(estimate_bytes: int, what: str) -> None:
    """Refuse (``ValueError``) a run whose estimated memory exceeds what is available.

    Args:
        estimate_bytes: the bytes the run would allocate at its peak (an estimate from its
            sizes, e.g. states x successors x bases x 8).
        what: what is being sized, as the user typed it (``"--states 1000000000"``): the
            message starts with it.
    """
    estimate = int(estimate_bytes)
    if estimate < 0:
        raise ValueError(f"{what}: negative memory estimate {estimate}")
    available = available_memory()
    if estimate > available:
        raise ValueError(
            f"{what} needs about {format_bytes(estimate)} of memory, more than the "
            f"{format_bytes(available)} available; choose a smaller size"
        )
