"""The compiled (numba) steps against their numpy references, and the choice between them."""

from __future__ import annotations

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
