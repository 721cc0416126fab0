"""The compiled (numba) steps against their numpy references, and the choice between them."""

from __future__ import annotations

import itertools
import os
from typing import Any

import numpy as np
import pytest

from irlkit._compiled import ENV_VAR, resolve_backend
from irlkit.envs import Acrobot, MountainCar
from irlkit.envs.acrobot import MAX_VEL_1, MAX_VEL_2, acrobot_step
from irlkit.envs.mountaincar import mountaincar_step


def _mountaincar_states(rng: np.random.Generator, n: int) -> np.ndarray:
    """The box, the left wall, the speed limits and the goal edge, ``n`` states of each."""
    box = np.column_stack([rng.uniform(-1.2, 0.6, n), rng.uniform(-0.07, 0.07, n)])
    wall = np.column_stack([rng.uniform(-1.2, -1.15, n), rng.uniform(-0.07, 0.0, n)])
    wall[: n // 10, 0] = -1.2
    fast = np.column_stack([rng.uniform(-1.2, 0.6, n), rng.choice([-0.07, 0.07], n)])
    goal = np.column_stack([rng.uniform(0.45, 0.6, n), rng.uniform(-0.01, 0.01, n)])
    goal[: n // 10, 0] = 0.5
    return np.concatenate([box, wall, fast, goal])


def _acrobot_states(rng: np.random.Generator, n: int) -> np.ndarray:
    """The box, twice its speeds (angles that need several wraps) and slow states near the top."""
    box = np.column_stack(
        [
            rng.uniform(-np.pi, np.pi, (n, 2)),
            rng.uniform(-MAX_VEL_1, MAX_VEL_1, n),
            rng.uniform(-MAX_VEL_2, MAX_VEL_2, n),
        ]
    )
    fast = box * np.array([1.0, 1.0, 2.0, 2.0])
    top = np.column_stack(
        [
            rng.uniform(2.5, np.pi, n) * rng.choice([-1, 1], n),
            rng.uniform(-0.6, 0.6, n),
            rng.uniform(-1, 1, (n, 2)),
        ]
    )
    return np.concatenate([box, fast, top])


def test_mountaincar_kernel_equals_numpy_on_many_states() -> None:
    rng = np.random.default_rng(0)
    states = _mountaincar_states(rng, 50_000)
    actions = rng.integers(0, 3, len(states))
    ours = mountaincar_step(states, actions, backend="numba")
    ref = mountaincar_step(states, actions, backend="numpy")
    for a, b in zip(ours, ref, strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert 1000 < ref[1].sum() < len(states) - 1000  # both sides of the goal
    # rolled forward: 200 steps of every state, compared after each step
    cur_n, cur_c = states[:5000].copy(), states[:5000].copy()
    for t in range(200):
        acts = rng.integers(0, 3, 5000)
        cur_n = mountaincar_step(cur_n, acts, backend="numpy")[0]
        cur_c = mountaincar_step(cur_c, acts, backend="numba")[0]
        assert np.array_equal(cur_n, cur_c), t


def test_acrobot_kernel_equals_numpy_on_many_states() -> None:
    rng = np.random.default_rng(1)
    states = _acrobot_states(rng, 40_000)
    actions = rng.integers(0, 3, len(states))
    ours = acrobot_step(states, actions, backend="numba")
    ref = acrobot_step(states, actions, backend="numpy")
    for a, b in zip(ours, ref, strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert 500 < ref[1].sum() < len(states) - 500
    cur_n, cur_c = states[:2000].copy(), states[:2000].copy()
    for t in range(100):
        acts = rng.integers(0, 3, 2000)
        cur_n = acrobot_step(cur_n, acts, backend="numpy")[0]
        cur_c = acrobot_step(cur_c, acts, backend="numba")[0]
        assert np.array_equal(cur_n, cur_c), t


def test_kernels_accept_any_layout_and_integer_dtype() -> None:
    rng = np.random.default_rng(2)
    states = _acrobot_states(rng, 300)
    actions = rng.integers(0, 3, len(states))
    ref = Acrobot(backend="numpy").step(states, actions).next_states
    env = Acrobot(backend="numba")
    assert np.array_equal(env.step(np.asfortranarray(states), actions).next_states, ref)
    wide = np.zeros((len(states), 8))
    wide[:, ::2] = states
    assert np.array_equal(env.step(wide[:, ::2], actions.astype(np.uint8)).next_states, ref)
    assert np.array_equal(env.step(states.tolist(), actions.astype(np.int32)).next_states, ref)
    empty = env.step(np.zeros((0, 4)), np.zeros(0, dtype=np.int64))
    assert empty.next_states.shape == (0, 4) and empty.terminated.shape == (0,)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_both_backends_raise_the_same_errors(backend: str) -> None:
    mc, ac = MountainCar(backend=backend), Acrobot(backend=backend)
    with pytest.raises(ValueError, match=r"states\[2\] is not finite"):
        mc.step(np.array([[0.0, 0.0], [0.1, 0.0], [np.inf, 0.0]]), np.array([1, 1, 1]))
    with pytest.raises(ValueError, match=r"actions\[1\] = 3 is not in range\(3\)"):
        mc.step(np.zeros((2, 2)), np.array([0, 3]))
    with pytest.raises(ValueError, match=r"actions\[0\] = -1"):
        ac.step(np.zeros((2, 4)), np.array([-1, 0]))
    with pytest.raises(ValueError, match="integers"):
        ac.step(np.zeros((2, 4)), np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        ac.step(np.zeros((2, 4)), np.array([0, 1, 2]))
    with pytest.raises(ValueError, match=r"states\[1\] is not finite"):
        ac.step(np.array([[0.0] * 4, [0.0, np.nan, 0.0, 0.0]]), np.array([1, 1]))
    with pytest.raises(ValueError, match="too far out to wrap"):
        ac.step(np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1e6, 1e6]]), np.array([1, 1]))


def test_backend_choice(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert resolve_backend() == "numba"
    monkeypatch.setenv(ENV_VAR, "numpy")
    assert resolve_backend() == "numpy"
    assert resolve_backend("numba") == "numba"  # an argument wins over the variable
    monkeypatch.setenv(ENV_VAR, " NUMBA ")
    assert resolve_backend() == "numba"
    monkeypatch.setenv(ENV_VAR, "cuda")
    with pytest.raises(ValueError, match=f"{ENV_VAR}='cuda' is not one of numba, numpy"):
        resolve_backend()
    with pytest.raises(ValueError, match="backend must be one of numba, numpy; got 'fast'"):
        Acrobot(backend="fast").step(np.zeros((1, 4)), np.array([1]))


def test_the_variable_selects_the_numpy_reference(monkeypatch: pytest.MonkeyPatch) -> None:
    """With ``IRLKIT_KERNELS=numpy`` the numba kernels are never called."""
    import irlkit.envs.acrobot as acrobot
    import irlkit.envs.mountaincar as mountaincar

    def refuse(*args: object) -> None:
        raise AssertionError("the compiled kernel ran")

    monkeypatch.setattr(acrobot, "_compiled_step", refuse)
    monkeypatch.setattr(mountaincar, "_compiled_step", refuse)
    monkeypatch.setenv(ENV_VAR, "numpy")
    rng = np.random.default_rng(3)
    states = _acrobot_states(rng, 10)
    Acrobot().step(states, rng.integers(0, 3, len(states)))
    MountainCar().step(states[:, :2] * 0.01, rng.integers(0, 3, len(states)))
    monkeypatch.setenv(ENV_VAR, "numba")
    with pytest.raises(AssertionError, match="compiled kernel ran"):
        Acrobot().step(states, rng.integers(0, 3, len(states)))


def test_thread_count_reads_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    from irlkit._compiled import THREADS_VAR, thread_count

    monkeypatch.setenv(THREADS_VAR, "3")
    assert thread_count() == 3
    for bad in ("0", "-2", "two"):
        monkeypatch.setenv(THREADS_VAR, bad)
        with pytest.raises(ValueError, match=THREADS_VAR):
            thread_count()
    monkeypatch.delenv(THREADS_VAR)
    assert 1 <= thread_count() <= 8


# The compiled steps over threads: contiguous slices of rows, the same bits whatever the split.

_ENVS = {"mountaincar": (MountainCar, 2), "acrobot": (Acrobot, 4)}


def _batch(name: str, rng: np.random.Generator, n: int) -> np.ndarray:
    states = _mountaincar_states(rng, n) if name == "mountaincar" else _acrobot_states(rng, n)
    return states[rng.permutation(len(states))]


@pytest.mark.parametrize("name", sorted(_ENVS))
def test_threaded_steps_equal_one_thread_whatever_the_split(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import irlkit.envs.acrobot as acrobot
    import irlkit.envs.mountaincar as mountaincar
    from irlkit._compiled import THREADS_VAR

    module = mountaincar if name == "mountaincar" else acrobot
    cls, _ = _ENVS[name]
    rng = np.random.default_rng(4)
    states = _batch(name, rng, 2 * module.THREAD_MIN_ROWS + 777)  # 3 or 4 times as many rows
    actions = rng.integers(0, 3, len(states))
    one = cls(backend="numba", threads=1).step(states, actions)
    ref = cls(backend="numpy").step(states, actions)
    for field in ("next_states", "terminated", "reward"):
        assert np.array_equal(getattr(one, field), getattr(ref, field)), field
    results = [cls(backend="numba", threads=t).step(states, actions) for t in (2, 3, 8)]
    for threads in ("1", "2", "5"):  # the default: $IRLKIT_THREADS
        monkeypatch.setenv(THREADS_VAR, threads)
        results.append(cls(backend="numba").step(states, actions))
    # uneven slices, a last one of a single row
    B = len(states)
    monkeypatch.setattr(
        module, "slice_bounds", lambda *a: [(0, 10), (10, B // 2), (B // 2, B - 1), (B - 1, B)]
    )
    results.append(cls(backend="numba").step(states, actions))
    for result in results:
        for field in ("next_states", "terminated", "reward"):
            assert np.array_equal(getattr(result, field), getattr(one, field)), field


@pytest.mark.parametrize("name", sorted(_ENVS))
def test_large_batches_run_in_several_threads_and_small_ones_in_the_caller(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import threading
    import time

    import irlkit.envs.acrobot as acrobot
    import irlkit.envs.mountaincar as mountaincar

    module = mountaincar if name == "mountaincar" else acrobot
    cls, _ = _ENVS[name]
    rng = np.random.default_rng(5)
    n = 3 * module.THREAD_MIN_ROWS + 5
    states = _batch(name, rng, n)[:n]
    actions = rng.integers(0, 3, n)
    expected = cls(backend="numba", threads=1).step(states, actions)
    calls: list[tuple[str, int]] = []
    for kernel_name in (f"{name}_step_kernel", f"{name}_step_slices"):
        kernel = getattr(module, kernel_name)

        def recording(
            *args: object, kernel: object = kernel, kernel_name: str = kernel_name
        ) -> object:
            calls.append((kernel_name, threading.get_ident()))
            if threading.current_thread() is threading.main_thread():
                time.sleep(0.2)  # the pool's thread starts and takes slices meanwhile
            return kernel(*args)  # type: ignore[operator]

        monkeypatch.setattr(module, kernel_name, recording)
    got = cls(backend="numba", threads=2).step(states, actions)
    for field in ("next_states", "terminated", "reward"):
        assert np.array_equal(getattr(got, field), getattr(expected, field)), field
    # each of the two threads runs the slice loop once (the slices are taken inside it)
    assert sorted(k for k, _ in calls) == [f"{name}_step_slices"] * 2
    assert len({ident for _, ident in calls}) == 2
    assert threading.get_ident() in {ident for _, ident in calls}
    calls.clear()
    small = 2 * module.THREAD_MIN_ROWS - 1  # below the threshold: one call, in this thread
    cls(backend="numba", threads=8).step(states[:small], actions[:small])
    assert calls == [(f"{name}_step_kernel", threading.get_ident())]
    with pytest.raises(ValueError, match="threads must be a positive integer or None; got 0"):
        cls(backend="numba", threads=0).step(states, actions)


def _spin_loop_factory():  # type: ignore[no-untyped-def]
    import math

    from numba import njit

    from irlkit.envs._threads import finish_slice, take_slice

    @njit(nogil=True)
    def loop(table, counter, results, owner, tid, spins, sink):  # type: ignore[no-untyped-def]
        while True:
            k = take_slice(counter)
            if k >= table.shape[0]:
                return
            x = 0.0
            for j in range(spins):
                x += math.sqrt(j + x * 1e-300)
            sink[tid] += x
            owner[k] = tid
            results[k] = 2 if k == 5 else -1  # slice 5 refuses its third row
            finish_slice(counter)

    return loop


def test_counted_slices_run_in_the_caller_and_the_pool_and_name_the_first_refusal() -> None:
    import threading

    from irlkit.envs._threads import run_counted_slices

    loop = _spin_loop_factory()
    bounds = [(10 * k, 10 * k + 10) for k in range(8)]
    owner = np.zeros(8, dtype=np.int64)
    sink = np.zeros(3)

    def kernel(table: np.ndarray, counter: np.ndarray, results: np.ndarray) -> None:
        tid = 1 if threading.current_thread() is threading.main_thread() else 2
        loop(table, counter, results, owner, tid, 3_000_000, sink)  # about 10 ms a slice

    assert run_counted_slices(kernel, bounds, 2) == 52
    assert set(owner.tolist()) == {1, 2}  # both threads took slices, every slice was taken
    assert run_counted_slices(kernel, bounds[:5], 2) == -1

    def failing(table: np.ndarray, counter: np.ndarray, results: np.ndarray) -> None:
        raise RuntimeError("before any slice")

    with pytest.raises(RuntimeError, match="before any slice"):
        run_counted_slices(failing, bounds, 2)


def test_a_counted_call_waits_for_its_slices_not_for_late_pool_threads(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A pool thread that never runs does not hold the call back: the caller takes every slice."""
    import threading
    from concurrent.futures import Future

    from irlkit.envs import _threads

    class NeverScheduled:
        def submit(self, fn: object) -> Future[None]:
            future: Future[None] = Future()
            future.set_running_or_notify_cancel()  # running, and never finishing
            return future

    monkeypatch.setattr(_threads, "_get_pool", lambda workers: NeverScheduled())
    loop = _spin_loop_factory()
    owner = np.zeros(4, dtype=np.int64)
    sink = np.zeros(3)
    bounds = [(0, 10), (10, 20), (20, 30), (30, 40)]
    out: list[int] = []

    def kernel(table: np.ndarray, counter: np.ndarray, results: np.ndarray) -> None:
        loop(table, counter, results, owner, 1, 0, sink)

    caller = threading.Thread(
        target=lambda: out.append(_threads.run_counted_slices(kernel, bounds, 3)), daemon=True
    )
    caller.start()
    caller.join(timeout=60)
    assert not caller.is_alive() and out == [-1]
    assert owner.tolist() == [1, 1, 1, 1]


@pytest.mark.parametrize("name", sorted(_ENVS))
def test_threaded_errors_name_the_same_row_as_one_thread(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import irlkit.envs.acrobot as acrobot
    import irlkit.envs.mountaincar as mountaincar

    module = mountaincar if name == "mountaincar" else acrobot
    cls, _ = _ENVS[name]
    rng = np.random.default_rng(6)
    n = 4 * module.THREAD_MIN_ROWS
    states = _batch(name, rng, n)[:n]
    actions = rng.integers(0, 3, n)
    cases = []
    bad_states = states.copy()
    bad_states[[n - 5, n // 2 + 3]] = np.nan  # in the last two slices: the first one is named
    cases.append((bad_states, actions, rf"states\[{n // 2 + 3}\] is not finite"))
    bad_actions = actions.copy()
    bad_actions[[n - 1, 3 * n // 4 + 1]] = 7
    cases.append((states, bad_actions, rf"actions\[{3 * n // 4 + 1}\] = 7"))
    if name == "acrobot":
        far = states.copy()
        far[[n - 2, n // 4 + 9], 2:] = 1e6
        cases.append((far, actions, rf"row {n // 4 + 9}, .*too far out to wrap"))
    for s, a, message in cases:
        before = s.copy()
        for threads in (1, 2, 4):
            with pytest.raises(ValueError, match=message):
                cls(backend="numba", threads=threads).step(s, a)
        assert np.array_equal(s, before, equal_nan=True)  # the input is not written


def _step_in_child(name: str) -> np.ndarray:
    cls, _ = _ENVS[name]
    rng = np.random.default_rng(7)
    n = 40_000
    states = _batch(name, rng, n)[:n]
    return np.asarray(cls(backend="numba", threads=2).step(states, rng.integers(0, 3, n)).reward)


def test_threaded_steps_from_many_threads_and_after_a_fork() -> None:
    """Callers that are threads themselves share the pool (their slices queue), and a forked
    child makes a pool of its own."""
    import multiprocessing
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(8)
    jobs = []
    for name in ("mountaincar", "acrobot", "mountaincar", "acrobot", "acrobot"):
        cls, _ = _ENVS[name]
        n = 40_000 if name == "mountaincar" else 8_000
        states = _batch(name, rng, n)[:n]
        jobs.append((cls, states, rng.integers(0, 3, n)))
    expected = [cls(backend="numba", threads=1).step(s, a) for cls, s, a in jobs]
    with ThreadPoolExecutor(max_workers=4) as callers:
        got = list(
            callers.map(lambda job: job[0](backend="numba", threads=3).step(job[1], job[2]), jobs)
        )
    for g, e in zip(got, expected, strict=True):
        assert np.array_equal(g.next_states, e.next_states)
        assert np.array_equal(g.terminated, e.terminated)
    with multiprocessing.get_context("fork").Pool(1) as pool:
        for name in sorted(_ENVS):
            child = pool.apply_async(_step_in_child, (name,)).get(timeout=120)  # not a hang
            assert np.array_equal(child, _step_in_child(name))


def test_slice_bounds_cover_the_batch_in_order_in_shrinking_slices(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from irlkit._compiled import THREADS_VAR
    from irlkit.envs._threads import GUIDED_DIVISOR, TAIL_DIVISOR, slice_bounds

    cases = [(100_000, 16_384, 2), (100_000, 2048, 2), (32_768, 16_384, 2), (10**6, 2048, 8)]
    for n_rows, min_rows, threads in [*cases, (9, 2, 8), (40, 20, 3)]:
        bounds = slice_bounds(n_rows, min_rows, threads)
        sizes = [hi - lo for lo, hi in bounds]
        tail = max(1, min_rows // TAIL_DIVISOR)
        assert bounds[0][0] == 0 and bounds[-1][1] == n_rows
        assert all(a[1] == b[0] for a, b in itertools.pairwise(bounds))
        assert min(sizes) >= tail and sizes[-1] <= 2 * tail + 1
        # guided: each slice a share of the rows left (at least the tail), the last the rest
        lo = 0
        for size in sizes[:-1]:
            rest = n_rows - lo
            assert size == max(-(-rest // (GUIDED_DIVISOR * threads)), tail)
            lo += size
        assert sizes[0] >= sizes[len(sizes) // 2] >= sizes[-2]  # large first, small last
    sizes = [hi - lo for lo, hi in slice_bounds(100_000, 16_384, 2)]
    assert sizes[0] == 25_000 and len(sizes) == 10 and max(sizes[-3:]) < 2 * 4096
    assert slice_bounds(100_000, 2048, 1) == [(0, 100_000)]
    assert slice_bounds(4095, 2048, 8) == [(0, 4095)]
    monkeypatch.setenv(THREADS_VAR, "1")
    assert slice_bounds(100_000, 2048) == [(0, 100_000)]
    monkeypatch.setenv(THREADS_VAR, "3")
    assert slice_bounds(100_000, 2048) == slice_bounds(100_000, 2048, 3)
    assert slice_bounds(100_000, 2048, 3)[0] == (0, 16_667)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="threads must be a positive integer"):
            slice_bounds(100_000, 2048, bad)  # type: ignore[arg-type]


def test_keep_freed_memory_sets_the_malloc_thresholds_once_unless_disabled(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """On glibc the compiled steps set malloc's thresholds (once per process) so that the next
    step reuses the memory of the last one's outputs; ``IRLKIT_MALLOC_TUNING=0`` or glibc's own
    settings of the thresholds turn it off."""
    import os
    import subprocess
    import sys

    from irlkit.envs import _threads

    if not os.confstr("CS_GNU_LIBC_VERSION"):  # pragma: no cover - not glibc
        pytest.skip("mallopt thresholds are glibc's")
    names = ("IRLKIT_MALLOC_TUNING", "GLIBC_TUNABLES", "MALLOC_TRIM_THRESHOLD_")
    for name in (*names, "MALLOC_MMAP_THRESHOLD_"):
        monkeypatch.delenv(name, raising=False)
    cases = [
        ({}, True),
        ({"IRLKIT_MALLOC_TUNING": "0"}, False),
        ({"IRLKIT_MALLOC_TUNING": "1"}, True),
        # the user's own glibc settings win
        ({"MALLOC_TRIM_THRESHOLD_": "1048576"}, False),
        ({"GLIBC_TUNABLES": "glibc.malloc.mmap_threshold=1048576"}, False),
        ({"GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"}, True),
    ]
    for extra, expected in cases:
        with monkeypatch.context() as m:
            for name, value in extra.items():
                m.setenv(name, value)
            assert _threads._set_malloc_thresholds() is expected, extra
    # a fresh process: nothing set before its first compiled step, then set once
    code = (
        "import numpy as np\n"
        "from irlkit.envs import _threads\n"
        "from irlkit.envs.mountaincar import mountaincar_step\n"
        "assert not _threads._malloc_state\n"
        "mountaincar_step(np.zeros((3, 2)), np.ones(3, dtype=int), backend='numba')\n"
        "print(_threads._malloc_state, _threads.keep_freed_memory())\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        env=dict(os.environ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[True] True"


def test_acrobot_terminal_skips_cosines_only_where_the_answer_is_false() -> None:
    """The compiled terminal test equals Gymnasium's ``-cos(t1) - cos(t2 + t1) > 1.0`` on a
    dense grid of wrapped angles and at the edges of the regions where it skips the cosines."""
    import math

    from numba import njit

    from irlkit.envs._acrobot_kernel import (
        _K_COS_POSITIVE,
        _K_COS_POSITIVE_BEYOND,
        acrobot_terminal,
    )

    @njit
    def terminal_all(t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
        out = np.empty(t1.shape[0], dtype=np.bool_)
        for i in range(t1.shape[0]):
            out[i] = acrobot_terminal(t1[i], t2[i])
        return out

    grid = np.linspace(-np.pi, np.pi, 1201)
    edges = []
    for e in (_K_COS_POSITIVE, _K_COS_POSITIVE_BEYOND, np.pi / 2, 3 * np.pi / 2, np.pi):
        for sign in (-1.0, 1.0):
            v = sign * e
            edges += [np.nextafter(v, -np.inf), v, np.nextafter(v, np.inf)]
    t1, t2 = (a.ravel() for a in np.meshgrid(grid, grid))
    # sums at the edges: t1 on the grid, t2 = edge - t1 where that stays in [-pi, pi]
    e1 = np.repeat(grid, len(edges))
    e2 = np.tile(np.asarray(edges), len(grid)) - e1
    keep = np.abs(e2) <= np.pi
    edge_t1 = np.asarray([e for e in edges if abs(e) <= np.pi])
    t1 = np.concatenate([t1, e1[keep], np.repeat(edge_t1, len(grid))])
    t2 = np.concatenate([t2, e2[keep], np.tile(grid, len(edge_t1))])
    pairs = zip(t1.tolist(), t2.tolist(), strict=True)
    expected = np.array([-math.cos(a) - math.cos(b + a) > 1.0 for a, b in pairs])
    got = terminal_all(t1, t2)
    assert np.array_equal(got, expected)
    assert 0.05 < expected.mean() < 0.5  # both answers are covered


def test_the_merged_sincos_gives_the_bits_of_sin_and_cos() -> None:
    """LLVM merges the compiled Acrobot step's ``cos(theta2)`` and ``sin(theta2)`` into one call
    of the C library's ``sincos``; Gymnasium calls ``cos`` and ``sin``. Both must give the same
    bits (on this machine 300 million arguments agreed; here a few million)."""
    import math

    from numba import njit

    @njit
    def merged(x: np.ndarray, c: np.ndarray, s: np.ndarray) -> None:
        for i in range(x.shape[0]):
            v = x[i]
            a = math.cos(v)
            b = math.sin(v)
            c[i] = a
            s[i] = b

    @njit
    def separate(x: np.ndarray, zero: float, c: np.ndarray, s: np.ndarray) -> None:
        for i in range(x.shape[0]):
            v = x[i]
            a = math.cos(v)
            b = math.sin(v + zero)  # a different operand: no merge
            c[i] = a
            s[i] = b

    rng = np.random.default_rng(9)
    n = 1_000_000
    x = np.concatenate(
        [
            rng.uniform(-3 * np.pi, 3 * np.pi, n),
            rng.uniform(-1, 1, n) * 10.0 ** rng.uniform(-8, 6, n),
        ]
    )
    c1, s1, c2, s2 = (np.empty_like(x) for _ in range(4))
    merged(x, c1, s1)
    separate(x, 0.0, c2, s2)

    def calls(f: Any, name: str) -> int:  # call targets in the x86-64 asm: "$sincos,"
        return "".join(f.inspect_asm().values()).count(f"${name},")

    if calls(merged, "sincos") == 0:  # pragma: no cover - another compiler or C library
        pytest.skip("cos and sin are not merged here")
    assert calls(separate, "sincos") == 0 and calls(separate, "sin") > 0
    assert np.array_equal(c1.view(np.int64), c2.view(np.int64))
    assert np.array_equal(s1.view(np.int64), s2.view(np.int64))


def test_threads_set_holds_the_count_for_the_block_and_restores_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from irlkit._compiled import THREADS_VAR, thread_count, threads_set

    monkeypatch.delenv(THREADS_VAR, raising=False)
    with threads_set(1):
        assert thread_count() == 1
    assert THREADS_VAR not in os.environ
    monkeypatch.setenv(THREADS_VAR, "3")
    with pytest.raises(RuntimeError), threads_set(2):
        assert thread_count() == 2
        raise RuntimeError("inside")
    assert os.environ[THREADS_VAR] == "3"
