"""The choice between compiled (numba) kernels and their numpy reference implementations.

Hot loops whose numpy form is dominated by per-call overhead (small batches, many short array
operations) have a numba kernel beside them; the numpy code they replace stays as the reference,
and the tests check that both give identical results. Which one runs is decided per call:

- an explicit ``backend="numba"`` or ``backend="numpy"`` argument wins;
- otherwise the environment variable ``IRLKIT_KERNELS`` (``numba`` or ``numpy``) decides;
- otherwise the compiled kernels run (``numba``).

Kernels are compiled on first use and cached on disk (``cache=True``), so a fresh checkout pays
the compilation (a few seconds) once.
"""

from __future__ import annotations

import os
from typing import Literal

Backend = Literal["numba", "numpy"]

#: Environment variable that selects the kernels when a call does not.
ENV_VAR = "IRLKIT_KERNELS"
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
