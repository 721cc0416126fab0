"""Large batches of a compiled step, split into contiguous slices of rows run in threads.

The compiled steps (:func:`irlkit.envs.mountaincar.mountaincar_step_kernel`,
:func:`irlkit.envs.acrobot.acrobot_step_kernel`) release the GIL and treat every row on its
own, so a batch can be cut into contiguous slices that run at the same time and write disjoint
parts of the same output arrays; every row's result is the same bits whatever the split. Each
thread takes the next slice not yet taken, inside the compiled code (an atomic counter:
:func:`run_counted_slices`), so that it takes the GIL once per step rather than once per slice.
Slices shrink along the batch (guided scheduling,
:func:`slice_bounds`): large ones first, few and cheap to hand out, then smaller and smaller
ones, so that the threads finish close together even when one of them runs slower or starts
late. On a two-vCPU KVM guest, a pool thread ran the same rows about 35% slower than the caller
at times and started 40 us to 3 ms late; with six equal slices of 100,000 MountainCar rows the
caller then waited about 0.5 ms, a whole slice, for the pool's last one, in a step of 1.7 ms.

Threads come from one persistent pool per process (created on first use, grown when more
threads are asked for, recreated after a ``fork``); the calling thread takes slices too, so
``n`` threads wake ``n - 1`` pool threads. The pool's threads run only
slices of a kernel, which never wait on other work, so callers that are themselves threads
(:func:`irlkit.planning.plan_many`, threaded rollouts) share it without deadlock: their slices
queue. Plain Python threads are used rather than numba's ``parallel=True``, whose default
threading layer aborts the process when parallel regions are launched from several threads at
once.

The outputs of a large step are fresh arrays of a few MB. glibc's ``malloc`` may give that
memory back to the system when they are freed (it trims the top of its heap once more than
twice the largest block it has seen freed lies there) and take it again at the next step,
where every page of it is faulted in anew: at 100,000 MountainCar rows with two threads that
was about 200-280 page faults and 0.6-0.9 ms of system time per step on a KVM guest, a third of
the step's own time, while the same loop on one thread reused its memory. Which pattern a
process falls into depends on the order of its other allocations. :func:`keep_freed_memory`,
called by the compiled steps, sets the thresholds once to the values glibc's own rule reaches
after the largest block it adapts to (blocks below 32 MiB from the heap, up to 64 MiB of free
heap kept), so that the memory of one step is reused by the next; ``IRLKIT_MALLOC_TUNING=0``
leaves ``malloc`` alone, as do glibc's own settings of either threshold in the environment.
"""

from __future__ import annotations

import ctypes
import os
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from numbers import Integral
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from irlkit._compiled import thread_count

__all__ = [
    "finish_slice",
    "keep_freed_memory",
    "run_counted_slices",
    "slice_bounds",
    "take_slice",
]

#: Environment variable: ``0`` keeps :func:`keep_freed_memory` from changing ``malloc``.
MALLOC_VAR = "IRLKIT_MALLOC_TUNING"
#: glibc's ``mallopt`` parameters (``malloc.h``) and the values set: DEFAULT_MMAP_THRESHOLD_MAX
#: on 64-bit systems, the largest threshold glibc's dynamic rule sets, and twice it for the
#: trim threshold, as that rule sets it.
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 * 1024 * 1024
TRIM_THRESHOLD = 2 * MMAP_THRESHOLD

#: Guided scheduling (see :func:`slice_bounds`): each slice takes
#: ``1 / (GUIDED_DIVISOR * threads)`` of the rows not yet handed out, and at least
#: ``min_rows // TAIL_DIVISOR`` rows.
GUIDED_DIVISOR = 2
TAIL_DIVISOR = 4

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_workers = 0
_pool_pid = 0


_malloc_state: list[bool] = []  # empty until keep_freed_memory has run

#: glibc's environment settings of the same thresholds; a process started with any of them
#: keeps its own choice.
_GLIBC_VARS = ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_")
_GLIBC_TUNABLES = ("glibc.malloc.trim_threshold", "glibc.malloc.mmap_threshold")


def _user_set_thresholds() -> bool:
    """Whether the process's environment sets glibc's trim or mmap threshold itself."""
    tunables = os.environ.get("GLIBC_TUNABLES", "")
    return any(v in os.environ for v in _GLIBC_VARS) or any(t in tunables for t in _GLIBC_TUNABLES)


def keep_freed_memory() -> bool:
    """Once per process, on glibc: ``mallopt`` the mmap threshold to ``MMAP_THRESHOLD`` and the
    trim threshold to ``TRIM_THRESHOLD`` (see the module's description), unless
    ``$IRLKIT_MALLOC_TUNING`` is ``0`` or the environment sets either threshold for glibc
    (``GLIBC_TUNABLES``, ``MALLOC_TRIM_THRESHOLD_``, ``MALLOC_MMAP_THRESHOLD_``). Returns whether
    the thresholds are set (False on other C libraries, when disabled or left to the user's
    settings, or when ``mallopt`` refuses)."""
    if not _malloc_state:
        with _lock:
            if not _malloc_state:
                _malloc_state.append(_set_malloc_thresholds())
    return _malloc_state[0]


def _set_malloc_thresholds() -> bool:
    if os.environ.get(MALLOC_VAR, "").strip() == "0" or _user_set_thresholds():
        return False
    try:
        if not os.confstr("CS_GNU_LIBC_VERSION"):  # pragma: no cover - not glibc
            return False
        mallopt = ctypes.CDLL(None).mallopt
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not glibc
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    # mallopt returns 1 on success
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    )


def _get_pool(workers: int) -> ThreadPoolExecutor:
    """The process's pool, with at least ``workers`` threads."""
    global _pool, _pool_workers, _pool_pid
    with _lock:
        pid = os.getpid()
        if _pool is None or _pool_pid != pid or _pool_workers < workers:
            # A pool being replaced is not shut down: another thread may be submitting to it.
            # Once unreferenced, its idle threads exit (ThreadPoolExecutor wakes them then).
            _pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="irlkit-step")
            _pool_workers, _pool_pid = workers, pid
        return _pool


def slice_bounds(n_rows: int, min_rows: int, threads: int | None = None) -> list[tuple[int, int]]:
    """Contiguous ``(lo, hi)`` slices covering ``range(n_rows)`` in order, for at most
    ``threads`` threads (default :func:`irlkit._compiled.thread_count`). A batch below
    ``2 * min_rows`` rows, or one thread, is one slice (no thread). Otherwise the slices shrink
    (guided scheduling): each takes ``ceil(rest / (GUIDED_DIVISOR * threads))`` of the ``rest``
    rows not yet handed out, at least ``tail = max(1, min_rows // TAIL_DIVISOR)``, and the last
    takes whatever is left once less than two tails remain. The first slices are large (few
    hand-outs), the last ones small, so a thread that runs slower or starts late keeps the
    others waiting at most about one small slice: 100,000 rows on two threads with a tail of
    4096 (MountainCar's) make 10 slices, from 25,000 rows down to the tail."""
    if threads is not None and (
        isinstance(threads, bool) or not isinstance(threads, Integral) or threads < 1
    ):
        raise ValueError(f"threads must be a positive integer or None; got {threads!r}")
    if n_rows < 2 * min_rows:
        return [(0, n_rows)]
    n_threads = thread_count() if threads is None else int(threads)
    if n_threads == 1:
        return [(0, n_rows)]
    tail = max(1, min_rows // TAIL_DIVISOR)
    share = GUIDED_DIVISOR * n_threads
    bounds = []
    lo = 0
    while lo < n_rows:
        rest = n_rows - lo
        size = max(-(-rest // share), tail)
        if rest - size < tail:
            size = rest
        bounds.append((lo, lo + size))
        lo += size
    return bounds


# Slices taken inside the compiled code (run_counted_slices). A compiled ``kernel(table,
# counter, results)`` loops: ``k = take_slice(counter)`` (an atomic fetch-and-add of
# ``counter[0]``), stops once ``k >= len(table)``, steps the rows ``table[k, 0]:table[k, 1]``
# into its outputs, stores the slice's result in ``results[k]`` and then calls
# ``finish_slice(counter)`` (an atomic increment of ``counter[1]``). Every thread calls it once,
# so a thread takes the GIL twice per step, not twice per slice: with the GIL taken and handed
# back between slices, two threads waited for each other at most slice ends (on a KVM guest each
# hand-over of a contended GIL wakes a halted vCPU).


def _fetch_add_typing(typingctx: Any, counter: Any, index: Any, value: Any) -> Any:
    """``old = counter[index]; counter[index] += value; return old``, atomically (seq_cst)."""
    if not (
        isinstance(counter, types.Array)
        and counter.dtype == types.int64
        and isinstance(index, types.Integer)
        and isinstance(value, types.Integer)
    ):
        return None
    sig = types.int64(counter, index, value)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        array, i, v = args
        ary = context.make_array(counter)(context, builder, array)
        i = context.cast(builder, i, signature.args[1], types.intp)
        v = context.cast(builder, v, signature.args[2], types.int64)
        ptr = builder.gep(ary.data, [i])
        return builder.atomic_rmw("add", ptr, v, "seq_cst")

    return sig, codegen


#: The compiled fetch-and-add, ``_fetch_add(counter, index, value)`` in compiled code.
_fetch_add: Any = intrinsic(_fetch_add_typing)


@njit(cache=True, nogil=True, inline="always")
def take_slice(counter: np.ndarray) -> int:
    """The index of the next slice not yet taken (atomically; past the table: none left)."""
    return _fetch_add(counter, 0, 1)


@njit(cache=True, nogil=True, inline="always")
def finish_slice(counter: np.ndarray) -> None:
    """Count one more slice as finished (atomically), once its outputs are written."""
    _fetch_add(counter, 1, 1)


@njit(cache=True, nogil=True)
def _close(counter: np.ndarray, n: int) -> int:
    """Take every slice left at once; returns how many slices had been taken before."""
    return _fetch_add(counter, 0, n)


def run_counted_slices(
    kernel: Callable[[np.ndarray, np.ndarray, np.ndarray], object],
    bounds: list[tuple[int, int]],
    threads: int | None = None,
) -> int:
    """Run a compiled slice loop (see the comment above) in ``threads`` threads (default
    :func:`irlkit._compiled.thread_count`: this one and the rest from the pool), each calling
    ``kernel(table, counter, results)`` once, and return once every slice taken has finished.

    ``table`` is ``bounds`` as an ``(n, 2)`` int64 array; ``results[k]`` (-1 before) is -1 or
    the index within slice ``k`` of the first row it refused. Returns -1, or the batch index of
    the first refused row. The kernel must not raise once it has taken a slice (compiled loops
    without a ``raise`` do not); an exception before that (e.g. from the dispatcher) is raised
    here after every slice taken by then has finished, and no slice is taken afterwards, so no
    thread writes to the outputs once this returns. The wait is for the slices, not for the
    pool's threads: one that the system wakes late finds no slice left and does nothing.
    """
    n = len(bounds)
    table = np.asarray(bounds, dtype=np.int64).reshape(n, 2)
    counter = np.zeros(2, dtype=np.int64)  # [slices taken, slices finished]
    results = np.full(n, -1, dtype=np.int64)
    errors: list[BaseException] = []
    changed = threading.Condition()

    def work() -> None:
        try:
            kernel(table, counter, results)
        except BaseException as e:  # raised by the caller, once the slices taken are done
            errors.append(e)
        with changed:
            changed.notify_all()

    helpers = min(thread_count() if threads is None else threads, n) - 1
    futures: list[Future[None]] = []
    if helpers > 0:
        pool = _get_pool(helpers)
        futures = [pool.submit(work) for _ in range(helpers)]
    try:
        kernel(table, counter, results)
    except BaseException as e:
        errors.append(e)
    taken = min(int(_close(counter, n)), n)  # no slice can be taken from here on
    with changed:
        changed.wait_for(lambda: int(counter[1]) >= taken)
    for f in futures:
        f.cancel()  # still queued (behind other callers' slices): nothing left for it
    if errors:
        raise errors[0]
    for (lo, _), bad in zip(bounds, results.tolist(), strict=True):
        if bad >= 0:
            return lo + bad
    return -1
