"""The choice between compiled (numba) kernels and their numpy reference implementations.

Hot loops whose numpy form is dominated by per-call overhead (small batches, many short array
operations) have a numba kernel beside them; the numpy code they replace stays as the reference,
and the tests check that both give identical results. Which one runs is decided per call:

- an explicit ``backend="numba"`` or ``backend="numpy"`` argument wins;
- otherwise the environment variable ``IRLKIT_KERNELS`` (``numba`` or ``numpy``) decides;
- otherwise the compiled kernels run (``numba``).

Kernels are compiled on first use and cached on disk (``cache=True``), so a fresh checkout pays
the compilation (a few seconds) once.

Kernels that release the GIL run large batches in several threads: as many as the CPUs this
process may use (at most 8), or ``$IRLKIT_THREADS`` (:func:`thread_count`). Rows are independent,
so results do not depend on the number of threads.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Literal

Backend = Literal["numba", "numpy"]

#: Environment variable that selects the kernels when a call does not.
ENV_VAR = "IRLKIT_KERNELS"
#: Environment variable that sets the number of threads of the threaded kernels.
THREADS_VAR = "IRLKIT_THREADS"
BACKENDS: tuple[Backend, ...] = ("numba", "numpy")


def resolve_backend(backend: str | None = None) -> Backend:
    """``backend`` if given, else ``$IRLKIT_KERNELS``, else ``"numba"``; a clear error otherwise."""
    if backend is None:
        value = os.environ.get(ENV_VAR, "").strip().lower()
        if not value:
            return "numba"
        if value not in BACKENDS:
            raise ValueError(
                f"{ENV_VAR}={os.environ[ENV_VAR]!r} is not one of {', '.join(BACKENDS)}"
            )
        return "numba" if value == "numba" else "numpy"
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    return "numba" if backend == "numba" else "numpy"


def thread_count() -> int:
    """Threads for kernels that release the GIL: ``$IRLKIT_THREADS`` if set (a positive
    integer), else the CPUs this process may use, at most 8."""
    value = os.environ.get(THREADS_VAR, "").strip()
    if value:
        try:
            n = int(value)
        except ValueError:
            n = 0
        if n < 1:
            raise ValueError(f"{THREADS_VAR}={os.environ[THREADS_VAR]!r} is not a positive integer")
        return n
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 8))


@contextmanager
def threads_set(n: int) -> Iterator[None]:
    """``$IRLKIT_THREADS = n`` for the block (:func:`thread_count` reads it), then as before
    (benchmarks time one thread against several this way)."""
    old = os.environ.get(THREADS_VAR)
    os.environ[THREADS_VAR] = str(n)
    try:
        yield
    finally:
        if old is None:
            del os.environ[THREADS_VAR]
        else:
            os.environ[THREADS_VAR] = old
