"""Value iteration's threaded sweep (the one-thread kernel's and the numpy sweep's bits) and its
warm starts (``plan(..., initial_values=...)``: the same fixed point in fewer sweeps)."""

from __future__ import annotations

import numpy as np
import pytest

import irlkit._planning_kernels as kernels
from irlkit._planning_kernels import ValueSweep, value_sweep_kernel
from irlkit.envs import Acrobot, MountainCar
from irlkit.features import StepGrid
from irlkit.planning import GridModel, bellman_backup, plan
from irlkit.planning.value_iteration import _node_reward, _plan_rewards, _start_values

ACROBOT_BOX = {"low": (-np.pi, -np.pi, -8, -16), "high": (np.pi, np.pi, 8, 16)}


@pytest.fixture(scope="module")
def models() -> dict[str, GridModel]:
    return {
        "mountaincar": GridModel.build(MountainCar(), (60, 60)),
        "acrobot": GridModel.build(Acrobot(), (9, 9, 9, 9), **ACROBOT_BOX),
    }


def _linear(model: GridModel, alpha: np.ndarray):
    env = model.env
    grid = StepGrid.from_bounds(env.state_low[:2], env.state_high[:2], 4, dims=(0, 1))
    assert grid.n_features == alpha.shape[0]
    return lambda s: grid(s) @ alpha


def _one_thread(model: GridModel, R: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, float]:
    """The one-thread kernel called directly."""
    ref = ValueSweep(model.transitions, R, 0.99, model.n_actions, threads=1)
    assert len(ref.bounds) == 1
    out, TV = np.empty(model.n_nodes), np.empty(model.n_actions * model.n_nodes)
    args = (ref.indptr, ref.indices, ref.data, ref.reward)
    return out, float(value_sweep_kernel(*args, 0.99, V, TV, out))


def _numpy(model: GridModel, R: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, float]:
    """The numpy sweep of ``plan`` (the reference)."""
    out = bellman_backup(model.transitions, R, V, 0.99, model.n_actions).max(axis=0)
    with np.errstate(invalid="ignore"):  # inf - inf
        return out, float(np.max(np.abs(out - V)))


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _values(model: GridModel, rng: np.random.Generator) -> list[np.ndarray]:
    N = model.n_nodes
    return [np.zeros(N), rng.normal(0, 30, N), -np.abs(rng.normal(0, 100, N))]


def _check_sweeps(model: GridModel, R: np.ndarray, V: np.ndarray) -> None:
    """The threaded sweep, in several splits, against the one-thread kernel and numpy."""
    want, d_want = _one_thread(model, R, V)
    ref, d_ref = _numpy(model, R, V)
    assert np.array_equal(want, ref, equal_nan=True)
    assert np.array_equal(np.signbit(want), np.signbit(ref))  # -0.0 and 0.0 alike
    assert d_want == d_ref or (np.isnan(d_want) and np.isnan(d_ref))
    for threads, min_nodes in ((2, 64), (3, 500), (2, model.n_nodes // 2)):
        sweep = ValueSweep(model.transitions, R, 0.99, model.n_actions, threads, min_nodes)
        assert len(sweep.bounds) > 1  # threaded, in slices
        got, d_got = sweep(V)
        assert _same_bits(got, want)
        assert d_got == d_want or (np.isnan(d_got) and np.isnan(d_want))
        out = np.full_like(V, 3.0)  # into a given buffer: the same bits
        into, d_into = sweep(V, out=out)
        assert (
            into is out
            and _same_bits(out, want)
            and _same_bits(np.float64(d_into), np.float64(d_got))
        )


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_threaded_sweep_equals_kernel_and_numpy(name: str, models: dict[str, GridModel]) -> None:
    model = models[name]
    rng = np.random.default_rng(11)
    alpha = rng.normal(size=16)
    for reward in ("task", _linear(model, alpha)):
        R = _node_reward(model, reward)
        for V in _values(model, rng):
            _check_sweeps(model, R, V)


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_threaded_sweep_nan_and_inf(name: str, models: dict[str, GridModel]) -> None:
    """NaN and infinite rewards or values: the max over the actions and the change as the
    kernel documents them (NaN wins), in every slice, and across slices."""
    model = models[name]
    N, A = model.n_nodes, model.n_actions
    rng = np.random.default_rng(5)
    R = rng.normal(size=(A, N))
    R[0, rng.choice(N, 7, replace=False)] = np.nan  # NaN in the first action: wins the max
    R[A - 1, rng.choice(N, 7, replace=False)] = np.nan  # ... and in the last
    R[1, rng.choice(N, 7, replace=False)] = np.inf
    R[:, rng.choice(N, 7, replace=False)] = -np.inf
    V = rng.normal(size=N)
    _check_sweeps(model, R, V)
    # a NaN change in the last slice only, and an infinite one in the first: NaN wins
    R = rng.normal(size=(A, N))
    R[:, N - 1] = np.nan
    R[:, 0] = np.inf
    _check_sweeps(model, R, V)
    sweep = ValueSweep(model.transitions, R, 0.99, A, 2, 64)
    assert np.isnan(sweep(V)[1])
    # NaN and infinite values being swept
    V2 = V.copy()
    V2[rng.choice(N, 5, replace=False)] = np.nan
    V2[rng.choice(N, 5, replace=False)] = np.inf
    _check_sweeps(model, rng.normal(size=(A, N)), V2)


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_threaded_plan_equals_numpy_plan(
    name: str, models: dict[str, GridModel], monkeypatch: pytest.MonkeyPatch
) -> None:
    """plan in threads (its sweeps in slices) gives the numpy plan's values, q and sweep
    counts bit for bit, cold and warm-started."""
    model = models[name]
    rng = np.random.default_rng(2)
    reward = _linear(model, rng.normal(size=16))
    start = rng.normal(0, 10, model.n_nodes)
    monkeypatch.setattr(kernels, "SWEEP_MIN_NODES", 256)
    monkeypatch.setenv("IRLKIT_THREADS", "2")
    assert len(ValueSweep(model.transitions, np.zeros(model.n_nodes), 0.99, 3).bounds) > 1
    monkeypatch.setenv("IRLKIT_KERNELS", "numba")
    fast = [plan(model, reward), plan(model, reward, initial_values=start)]
    monkeypatch.setenv("IRLKIT_KERNELS", "numpy")
    ref = [plan(model, reward), plan(model, reward, initial_values=start)]
    assert fast[0].iterations != fast[1].iterations  # the start matters
    for g, w in zip(fast, ref, strict=True):
        assert g.iterations == w.iterations
        assert _same_bits(g.values, w.values) and _same_bits(g.q, w.q)
        assert g.bellman_residual == w.bellman_residual


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_warm_start_same_plan_in_fewer_sweeps(name: str, models: dict[str, GridModel]) -> None:
    model = models[name]
    gamma, tol = 0.99, 1e-9
    rng = np.random.default_rng(3)
    alpha = rng.normal(size=16) - 1.0
    near = alpha + 1e-3 * rng.normal(size=16)
    reward = _linear(model, alpha)
    cold = plan(model, reward, gamma=gamma, tol=tol)
    before = plan(model, _linear(model, near), gamma=gamma, tol=tol)
    warm = plan(model, reward, gamma=gamma, tol=tol, initial_values=before.values)
    # both stop within gamma tol / (1 - gamma) of the fixed point
    bound = 2 * gamma * tol / (1 - gamma)
    assert np.max(np.abs(warm.values - cold.values)) <= bound
    assert np.max(np.abs(warm.q - cold.q)) <= gamma * bound
    assert warm.iterations < 0.8 * cold.iterations
    # the same greedy action wherever the cold plan's actions are further apart than the two
    # plans' q can be: on nearly every node that is not terminal
    q = np.sort(cold.q, axis=0)
    separated = (q[-1] - q[-2] > 2 * gamma * bound) & ~model.terminal_nodes
    assert separated.sum() >= 0.8 * (~model.terminal_nodes).sum()
    assert np.array_equal(warm.q.argmax(0)[separated], cold.q.argmax(0)[separated])
    # at the terminal nodes values and q are exactly 0, as from zero
    assert np.all(warm.values[model.terminal_nodes] == 0) and np.all(
        warm.q[:, model.terminal_nodes] == 0
    )
    # from the plan itself: one sweep
    again = plan(model, reward, gamma=gamma, tol=tol, initial_values=cold.values)
    assert again.iterations == 1
    assert np.max(np.abs(again.values - cold.values)) <= gamma * tol


def test_start_values_zeroed_at_terminal_nodes(models: dict[str, GridModel]) -> None:
    model = models["mountaincar"]
    assert model.terminal_nodes is not None and model.terminal_nodes.any()
    given = np.full(model.n_nodes, 5.0)
    V = _start_values(model, given)
    assert np.all(V[model.terminal_nodes] == 0.0) and np.all(V[~model.terminal_nodes] == 5.0)
    assert np.all(given == 5.0)  # the caller's array is left alone
    assert np.array_equal(_start_values(model, None), np.zeros(model.n_nodes))
    # a start that differs only at the terminal nodes gives the same plan, bit for bit
    a = plan(model, "task", initial_values=given)
    b = plan(model, "task", initial_values=np.where(model.terminal_nodes, -7.0, 5.0))
    assert a.iterations == b.iterations and _same_bits(a.values, b.values)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda N: np.zeros(N - 1), r"shape \(3599,\).*\(3600,\)"),
        (lambda N: np.zeros((1, N)), r"shape \(1, 3600\)"),
        (lambda N: np.zeros(()), r"shape \(\)"),
        (lambda N: np.where(np.arange(N) == 17, np.nan, 0.0), "finite.*1 entries.*node 17: nan"),
        (lambda N: np.where(np.arange(N) >= N - 2, -np.inf, 0.0), "2 entries.*node 3598: -inf"),
    ],
)
def test_bad_initial_values(make, match: str, models: dict[str, GridModel]) -> None:
    model = models["mountaincar"]
    with pytest.raises(ValueError, match="initial_values") as err:
        plan(model, "task", initial_values=make(model.n_nodes))
    assert err.match(match)


def test_plan_rewards_threads(
    models: dict[str, GridModel], monkeypatch: pytest.MonkeyPatch
) -> None:
    """_plan_rewards' threads: one slice with 1, several with more, the same plan."""
    model = models["acrobot"]
    splits: list[int] = []

    class Spy(ValueSweep):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            splits.append(len(self.bounds))

    monkeypatch.setattr(kernels, "ValueSweep", Spy)
    monkeypatch.setattr(kernels, "SWEEP_MIN_NODES", 256)
    monkeypatch.setenv("IRLKIT_KERNELS", "numba")
    R = _node_reward(model, "task")
    one = _plan_rewards(model, R, 0.99, 1e-6, 10_000, False, threads=1)
    many = _plan_rewards(model, R, 0.99, 1e-6, 10_000, False, threads=3)
    assert splits[0] == 1 and splits[1] > 1
    assert one.iterations == many.iterations
    assert _same_bits(one.values, many.values) and _same_bits(one.q, many.q)


def test_sweep_out_checked(models: dict[str, GridModel]) -> None:
    model = models["mountaincar"]
    sweep = ValueSweep(model.transitions, _node_reward(model, "task"), 0.99, model.n_actions)
    V = np.zeros(model.n_nodes)
    for bad in (V, np.zeros(model.n_nodes - 1), np.zeros(model.n_nodes, np.float32)):
        with pytest.raises(ValueError, match="out must be"):
            sweep(V, out=bad)
    with pytest.raises(ValueError, match="out must be"):
        sweep(V, out=np.zeros(2 * model.n_nodes)[::2])
