"""The compiled planner policy and rollout-expert race against their numpy references."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs import Acrobot, MountainCar
from irlkit.improve import RolloutExpert
from irlkit.planning import Grid, GridModel, GridPolicy, plan


@pytest.fixture(scope="module")
def mountaincar_planner() -> GridPolicy:
    model = GridModel.build(MountainCar(backend="numpy"), (40, 40))
    return plan(model, "task", gamma=0.99).policy


@pytest.fixture(scope="module")
def acrobot_planner() -> GridPolicy:
    model = GridModel.build(
        Acrobot(backend="numpy"),
        (7, 7, 7, 7),
        low=(-np.pi, -np.pi, -8, -16),
        high=(np.pi, np.pi, 8, 16),
    )
    return plan(model, "task", gamma=0.99).policy


def _twins(policy: GridPolicy) -> tuple[GridPolicy, GridPolicy]:
    return (
        GridPolicy(policy.grid, policy.q, backend="numba"),
        GridPolicy(policy.grid, policy.q, backend="numpy"),
    )


def test_grid_policy_kernel_equals_numpy(
    mountaincar_planner: GridPolicy, acrobot_planner: GridPolicy
) -> None:
    rng = np.random.default_rng(0)
    for policy in (mountaincar_planner, acrobot_planner):
        fast, ref = _twins(policy)
        n = len(policy.grid.shape)
        # the box, 1.5 times the box (clipped and wrapped dimensions) and the grid's own nodes
        lo, hi = policy.grid.low, policy.grid.high
        mid, half = (lo + hi) / 2, (hi - lo) / 2
        x = np.concatenate(
            [
                rng.uniform(lo, hi, (20_000, n)),
                mid + 1.5 * rng.uniform(-half, half, (5_000, n)),
                policy.grid.nodes()[:5_000],
            ]
        )
        assert np.array_equal(fast.q_values(x), ref.q_values(x))
        assert np.array_equal(fast(x), ref(x))
        assert fast(x).dtype == np.int64
        # the numpy reference sums the corners left to right; einsum's interpolation agrees
        assert np.allclose(ref.q_values(x), policy.grid.interpolate(policy.q, x), rtol=0, atol=1e-9)


def test_grid_policy_ties_go_to_the_lowest_action() -> None:
    grid = Grid(np.array([0.0]), np.array([1.0]), (3,), np.array([False]))
    q = np.array([[0.0, 1.0, 1.0], [0.0, 1.0, 2.0], [0.0, 0.5, 2.0]])
    fast, ref = _twins(GridPolicy(grid, q))
    x = np.array([[0.0], [0.5], [0.75], [1.0]])
    assert fast(x).tolist() == ref(x).tolist() == [0, 0, 1, 1]


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_race_kernel_equals_numpy(
    name: str, mountaincar_planner: GridPolicy, acrobot_planner: GridPolicy
) -> None:
    policy = mountaincar_planner if name == "mountaincar" else acrobot_planner
    env_type = MountainCar if name == "mountaincar" else Acrobot
    fast, ref = _twins(policy)
    rng = np.random.default_rng(1)
    env = env_type(backend="numpy")
    states = np.concatenate(
        [env.reset(rng, 40), rng.uniform(env.state_low, env.state_high, (60, env.state_dim))]
    )
    for horizon in (1, 5, 500):
        ours = RolloutExpert(env_type(backend="numba"), fast, horizon=horizon)
        theirs = RolloutExpert(env, ref, horizon=horizon)
        finish = ours.finish_times(states)
        assert np.array_equal(finish, theirs.finish_times(states))
        assert np.array_equal(ours(states), theirs(states))
    assert np.any(finish < 500) and np.any(finish == 500)
    assert np.any(finish.min(axis=1) == 0) or name == "acrobot"


def test_race_falls_back_to_numpy_for_other_pairs(acrobot_planner: GridPolicy) -> None:
    """A base that is not a GridPolicy, or the numpy backend, runs the reference loop."""
    from irlkit._improve_kernels import race_finish_times

    fast, ref = _twins(acrobot_planner)
    states = Acrobot().reset(np.random.default_rng(2), 5)
    assert (
        race_finish_times(Acrobot(), lambda s: np.zeros(len(s), dtype=np.int64), states, 9) is None
    )
    assert race_finish_times(Acrobot(backend="numpy"), fast, states, 9) is None
    assert race_finish_times(Acrobot(), ref, states, 9) is None
    assert race_finish_times(Acrobot(), fast, states, 9) is not None


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_memoized_rollout_expert_equals_numpy_along_rollouts(
    name: str, mountaincar_planner: GridPolicy, acrobot_planner: GridPolicy
) -> None:
    """Values under the rollout expert (its races memoized across calls) equal the reference's."""
    from irlkit.features import GaussianGrid
    from irlkit.values import successor_values

    policy = mountaincar_planner if name == "mountaincar" else acrobot_planner
    env_type = MountainCar if name == "mountaincar" else Acrobot
    fast, ref = _twins(policy)
    ours = RolloutExpert(env_type(backend="numba"), fast, horizon=80)
    theirs = RolloutExpert(env_type(backend="numpy"), ref, horizon=80)
    rng = np.random.default_rng(3)
    env = env_type(backend="numpy")
    starts = env.reset(rng, 6)
    states = np.concatenate([starts, starts[:3], starts[:1]])  # duplicates in one batch
    features = GaussianGrid.from_bounds(env.state_low[0], env.state_high[0], 5)
    for _ in range(2):  # the second time, every state is known to the memo
        a = successor_values(
            env_type(backend="numba"), ours, features, states, gamma=0.99, horizon=100
        )
        b = successor_values(env, theirs, features, states, gamma=0.99, horizon=100)
        assert np.array_equal(a, b)
        assert np.array_equal(ours(states), theirs(states))
        step = env.step(states, ours(states))
        states = np.where(step.terminated[:, None], states, step.next_states)
    memo = ours._memo
    assert memo.hits > 0 and memo.misses > 0
    before = memo.hits
    ours(states)  # asked again: every state is answered by the memo
    assert memo.hits == before + len(states)


def test_race_memo_generations_stay_bounded(acrobot_planner: GridPolicy) -> None:
    from irlkit._improve_kernels import RaceMemo

    fast, ref = _twins(acrobot_planner)
    expert = RolloutExpert(Acrobot(), fast, horizon=60)
    expert._memo = RaceMemo(limit=50)
    states = Acrobot().reset(np.random.default_rng(4), 300)
    reference = RolloutExpert(Acrobot(backend="numpy"), ref, horizon=60)
    assert np.array_equal(expert(states), reference(states))
    assert all(len(t) <= 50 for t in expert._memo._actions)
    assert np.array_equal(expert(states[::-1]), reference(states[::-1]))


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_compiled_expert_rollouts_equal_numpy(
    name: str, mountaincar_planner: GridPolicy, acrobot_planner: GridPolicy
) -> None:
    """The rollout expert's compiled rollouts to termination (step grids, projected rewards,
    terminal and live rows, the time limit cutting some) equal the reference loop's bit for bit."""
    from irlkit.features import StepGrid
    from irlkit.rewards import ProjectedRewards
    from irlkit.values import discounted_feature_sums, rollout_values, successor_values

    policy = mountaincar_planner if name == "mountaincar" else acrobot_planner
    env_type = MountainCar if name == "mountaincar" else Acrobot
    fast, ref = _twins(policy)
    env = env_type(backend="numba")
    ours = RolloutExpert(env, fast, horizon=60)
    theirs = RolloutExpert(env_type(backend="numpy"), ref, horizon=60)
    rng = np.random.default_rng(5)
    if name == "mountaincar":
        grid = StepGrid.from_width(-1.2, 0.6, 0.2)
        states = rng.uniform(env.state_low, env.state_high, (40, 2))
    else:
        grid = StepGrid.from_bounds((-np.pi, -np.pi), (np.pi, np.pi), 5, dims=(0, 1))
        states = np.concatenate(
            [env.reset(rng, 12), rng.uniform(env.state_low, env.state_high, (12, 4))]
        )
    projected = ProjectedRewards(grid, rng.normal(size=(3, grid.n_features)))
    live = rng.random(len(states)) < 0.8
    for features in (grid, projected):
        for horizon in (1, 60):
            a = discounted_feature_sums(
                env, ours, features, states, gamma=0.99, horizon=horizon, live=live
            )
            b = discounted_feature_sums(
                env_type(backend="numpy"), theirs, features, states, gamma=0.99, horizon=horizon,
                live=live,
            )  # fmt: skip
            assert np.array_equal(a, b)
        assert ours.compiled_feature_sums(env, features, states, gamma=0.99, horizon=9) is not None
    from irlkit._improve_kernels import RaceMemo

    ours._memo = RaceMemo(threads=2)  # 72 or 120 successor rows: two threads, tables of their own
    a = successor_values(env, ours, projected, states, gamma=0.97, horizon=70)
    assert len(ours._memo._workers) == 1
    b = successor_values(
        env_type(backend="numpy"), theirs, projected, states, gamma=0.97, horizon=70
    )
    assert np.array_equal(a, b)
    a = rollout_values(env, ours, grid, states, gamma=0.97, horizon=70)
    assert np.array_equal(a, rollout_values(env, theirs, grid, states, gamma=0.97, horizon=70))
    # where the kernel does not apply, the reference loop runs
    assert ours.compiled_feature_sums(env_type(), grid, states, gamma=0.99, horizon=9) is None
    assert theirs.compiled_feature_sums(theirs.env, grid, states, gamma=0.99, horizon=9) is None
    from irlkit.features import GaussianGrid

    rbf = GaussianGrid.from_bounds(env.state_low[0], env.state_high[0], 3)
    assert ours.compiled_feature_sums(env, rbf, states, gamma=0.99, horizon=9) is None


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_compiled_value_iteration_equals_numpy(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """plan's compiled sweeps and plan_many's threads give the numpy sweeps' values, q,
    residuals and sweep counts bit for bit."""
    from irlkit.features import StepGrid
    from irlkit.planning import plan_many

    if name == "mountaincar":
        env, model = MountainCar(), GridModel.build(MountainCar(), (30, 30))
    else:
        box = {"low": (-np.pi, -np.pi, -8, -16), "high": (np.pi, np.pi, 8, 16)}
        env, model = Acrobot(), GridModel.build(Acrobot(), (6, 6, 6, 6), **box)
    grid = StepGrid.from_bounds(env.state_low[:2], env.state_high[:2], 3, dims=(0, 1))
    alphas = np.random.default_rng(8).normal(size=(3, grid.n_features))

    def linear(alpha: np.ndarray):
        return lambda s: grid(s) @ alpha

    rewards = ["task", *[linear(a) for a in alphas], linear(-alphas[0])]
    monkeypatch.setenv("IRLKIT_KERNELS", "numba")
    fast = [plan(model, r, gamma=0.99) for r in rewards]
    threaded = plan_many(model, rewards, gamma=0.99)
    monkeypatch.setenv("IRLKIT_KERNELS", "numpy")
    ref = [plan(model, r, gamma=0.99) for r in rewards]
    assert len({r.iterations for r in ref}) > 1  # the rewards stop at different sweeps
    for got in (fast, threaded):
        for g, w in zip(got, ref, strict=True):
            assert g.iterations == w.iterations
            assert np.array_equal(g.values, w.values) and np.array_equal(g.q, w.q)
            assert g.bellman_residual == w.bellman_residual
