"""The compiled rollouts of a planner's policy (``irlkit._rollout_kernels``) against numpy."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit._rollout_kernels import planner_feature_sums
from irlkit.envs import Acrobot, MountainCar
from irlkit.features import GaussianGrid, StepGrid, TileCoding
from irlkit.planning import GridModel, GridPolicy, plan
from irlkit.rewards import ProjectedRewards
from irlkit.values import discounted_feature_sums, rollout_values, successor_values


@pytest.fixture(scope="module")
def planners() -> dict[str, GridPolicy]:
    mc = plan(GridModel.build(MountainCar(backend="numpy"), (40, 40)), "task", gamma=0.99)
    acro = plan(
        GridModel.build(
            Acrobot(backend="numpy"),
            (7, 7, 7, 7),
            low=(-np.pi, -np.pi, -8, -16),
            high=(np.pi, np.pi, 8, 16),
        ),
        "task",
        gamma=0.99,
    )
    return {"mountaincar": mc.policy, "acrobot": acro.policy}


def _setting(
    name: str, planners: dict[str, GridPolicy]
) -> tuple[type[MountainCar] | type[Acrobot], GridPolicy, GridPolicy, np.ndarray, list[object]]:
    policy = planners[name]
    fast = GridPolicy(policy.grid, policy.q, backend="numba")
    ref = GridPolicy(policy.grid, policy.q, backend="numpy")
    rng = np.random.default_rng(7)
    if name == "mountaincar":
        env_type: type[MountainCar] | type[Acrobot] = MountainCar
        env = MountainCar()
        states = rng.uniform(env.state_low, env.state_high, (150, 2))
        steps = StepGrid.from_width(-1.2, 0.6, 0.2)
        features: list[object] = [
            GaussianGrid.from_bounds(-1.2, 0.6, 26),  # NR00's 26 over position
            GaussianGrid.from_bounds((-1.2, -0.07), (0.6, 0.07), (4, 3), dims=(0, 1)),
            GaussianGrid.from_bounds((-0.07, -1.2), (0.07, 0.6), (3, 5), dims=(1, 0)),
        ]
    else:
        env_type = Acrobot
        env = Acrobot()
        states = np.concatenate(
            [env.reset(rng, 40), rng.uniform(env.state_low, env.state_high, (40, 4))]
        )
        steps = StepGrid.from_bounds((-np.pi, -np.pi), (np.pi, np.pi), 5, dims=(0, 1))
        features = [
            GaussianGrid.from_bounds((-np.pi, -4.0), (np.pi, 4.0), (3, 4), dims=(0, 2)),
            # a narrow width: most exponents are at the floor
            GaussianGrid.from_bounds(-np.pi, np.pi, 9, dims=(1,), sigma=0.01),
        ]
    features += [steps, ProjectedRewards(steps, rng.normal(size=(3, steps.n_features)))]
    return env_type, fast, ref, states, features


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_compiled_planner_rollouts_equal_the_numpy_loop(
    name: str, planners: dict[str, GridPolicy]
) -> None:
    """Gaussian, step-grid and projected bases, live and terminal rows, short horizons that cut
    every trajectory and long ones that let them terminate: the compiled sums are the reference
    loop's (bit for bit for step grids; Gaussians to 1e-12 relative, as the compiled exp may
    differ from numpy's by an ulp on some machines)."""
    env_type, fast, ref, states, features = _setting(name, planners)
    env, env_ref = env_type(backend="numba"), env_type(backend="numpy")
    live = np.random.default_rng(8).random(len(states)) < 0.8
    for phi in features:
        for horizon in (1, 7, 400):
            got = planner_feature_sums(
                env, fast, phi, states, gamma=0.98, horizon=horizon, live=live
            )
            assert got is not None  # the kernel ran, not the fallback
            want = discounted_feature_sums(
                env_ref, ref, phi, states, gamma=0.98, horizon=horizon, live=live
            )
            assert got.shape == want.shape == (len(states), phi.n_features)  # type: ignore[attr-defined]
            assert np.all(got[~live] == 0)
            if isinstance(phi, GaussianGrid):
                np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
            else:
                assert np.array_equal(got, want)
            # and through the public entry point
            via = discounted_feature_sums(
                env, fast, phi, states, gamma=0.98, horizon=horizon, live=live
            )
            assert np.array_equal(via, got)
    # the step grid's features sum to -(cells - 1) on every step: the sums count the steps,
    # which show trajectories ended by termination and by the horizon
    steps = features[-2]
    sums = planner_feature_sums(env, fast, steps, states, gamma=1.0, horizon=400, live=None)
    assert sums is not None
    lengths = -sums.sum(axis=1) / (steps.n_features - 1)  # type: ignore[attr-defined]
    assert np.array_equal(lengths, np.round(lengths)) and lengths.max() <= 400
    if name == "mountaincar":
        assert lengths.max() < 400 and lengths.min() >= 1


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_successor_and_rollout_values_of_a_planner_equal_numpy(
    name: str, planners: dict[str, GridPolicy]
) -> None:
    env_type, fast, ref, states, features = _setting(name, planners)
    env, env_ref = env_type(backend="numba"), env_type(backend="numpy")
    for phi in (features[0], features[-1]):
        a = successor_values(env, fast, phi, states[:60], gamma=0.99)
        b = successor_values(env_ref, ref, phi, states[:60], gamma=0.99)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0)
        a = rollout_values(env, fast, phi, states, gamma=0.97, horizon=300)
        b = rollout_values(env_ref, ref, phi, states, gamma=0.97, horizon=300)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0)


def test_results_do_not_depend_on_the_thread_count(planners: dict[str, GridPolicy]) -> None:
    env_type, fast, _, _, features = _setting("mountaincar", planners)
    env = env_type()
    states = np.random.default_rng(9).uniform(env.state_low, env.state_high, (1000, 2))
    for phi in (features[0], features[-1]):
        one = planner_feature_sums(env, fast, phi, states, gamma=0.99, horizon=500, live=None)
        assert one is not None
        for threads in (1, 2, 3, 8):
            many = planner_feature_sums(
                env, fast, phi, states, gamma=0.99, horizon=500, live=None, threads=threads
            )
            assert many is not None and np.array_equal(many, one)


def test_the_numpy_loop_runs_where_the_kernel_does_not_apply(
    planners: dict[str, GridPolicy],
) -> None:
    env_type, fast, ref, states, features = _setting("mountaincar", planners)
    env = env_type()
    rbf = features[0]

    def call(e: object, p: object, f: object, x: np.ndarray = states) -> np.ndarray | None:
        return planner_feature_sums(e, p, f, x, gamma=0.99, horizon=9, live=None)

    assert call(env, fast, rbf) is not None
    assert call(env, ref, rbf) is None  # numpy-backend policy
    assert call(env_type(backend="numpy"), fast, rbf) is None  # numpy-backend env
    assert call(env, lambda s: np.zeros(len(s), dtype=np.int64), rbf) is None  # not a planner
    tiles = TileCoding.from_bounds((-1.2, -0.07), (0.6, 0.07), 4, 2, dims=(0, 1))
    assert call(env, fast, tiles) is None  # a feature map the kernel does not know
    bad = states.copy()
    bad[3, 0] = np.nan
    assert call(env, fast, rbf, bad) is None  # the reference reports non-finite states
    # the public entry point then gives the reference's result
    got = discounted_feature_sums(env, fast, tiles, states, gamma=0.99, horizon=9)
    want = discounted_feature_sums(
        env_type(backend="numpy"), ref, tiles, states, gamma=0.99, horizon=9
    )
    assert np.array_equal(got, want)


def test_kernel_selection_follows_irlkit_kernels(
    planners: dict[str, GridPolicy], monkeypatch: pytest.MonkeyPatch
) -> None:
    policy = planners["mountaincar"]
    env = MountainCar()
    states = np.random.default_rng(10).uniform(env.state_low, env.state_high, (5, 2))
    rbf = GaussianGrid.from_bounds(-1.2, 0.6, 5)
    monkeypatch.setenv("IRLKIT_KERNELS", "numpy")
    assert planner_feature_sums(env, policy, rbf, states, gamma=0.9, horizon=5, live=None) is None
    monkeypatch.setenv("IRLKIT_KERNELS", "numba")
    assert (
        planner_feature_sums(env, policy, rbf, states, gamma=0.9, horizon=5, live=None) is not None
    )


def test_trajectories_through_the_left_wall_reuse_its_rollout_exactly(
    planners: dict[str, GridPolicy],
) -> None:
    """MountainCar's rest at the left wall, (-1.2, 0), is where trajectories merge: the kernel
    runs the rollout from it once and replays it for every trajectory that gets there. Starting
    at the wall, reaching it after a few steps, and a policy that pushes left forever (the wall
    is then a fixed point and every replay is cut by the horizon) all give the sums of running
    every step, and the reference loop's."""
    from irlkit._rollout_kernels import _anchor, _feature_args, planner_sums_kernel
    from irlkit.planning import Grid

    planner = planners["mountaincar"]
    grid = Grid(np.array([-1.2, -0.07]), np.array([0.6, 0.07]), (5, 5), np.array([False, False]))
    q_left = np.zeros((3, 25))
    q_left[0] = 1.0  # push left everywhere
    push_left = GridPolicy(grid, q_left, backend="numba")
    rng = np.random.default_rng(11)
    states = np.concatenate(
        [
            [[-1.2, 0.0], [-1.2, 0.0], [-1.19, -0.03], [-1.15, -0.06], [-1.2, 0.01]],
            rng.uniform((-1.2, -0.07), (-0.9, 0.0), (40, 2)),  # heading for the wall
            rng.uniform((-1.2, -0.07), (0.6, 0.07), (40, 2)),
        ]
    )
    env, env_ref = MountainCar(backend="numba"), MountainCar(backend="numpy")
    assert np.array_equal(_anchor(env), [-1.2, 0.0])
    rbf = GaussianGrid.from_bounds(-1.2, 0.6, 26)
    steps = StepGrid.from_width(-1.2, 0.6, 0.2)
    for policy in (planner, push_left):
        fast = GridPolicy(policy.grid, policy.q, backend="numba")
        ref = GridPolicy(policy.grid, policy.q, backend="numpy")
        for phi in (rbf, steps):
            kind, arrays, d = _feature_args(phi, 2)  # type: ignore[misc]
            for horizon in (1, 2, 3, 17, 600):
                sums = {}
                for name, anchor in (("replayed", _anchor(env)), ("run", np.zeros(0))):
                    out = np.zeros((len(states), d))
                    live = np.ones(len(states), dtype=np.bool_)
                    bad = planner_sums_kernel(
                        0, states, live, horizon, 0.99, 2.0, fast.kernel_args(), anchor, 8, kind,
                        *arrays, out,
                    )  # fmt: skip
                    assert bad == -1
                    sums[name] = out
                assert np.array_equal(sums["replayed"], sums["run"])
                want = discounted_feature_sums(
                    env_ref, ref, phi, states, gamma=0.99, horizon=horizon
                )
                np.testing.assert_allclose(sums["replayed"], want, rtol=1e-12, atol=0)
                if phi is steps:
                    assert np.array_equal(sums["replayed"], want)
    # pushing left, every one of the first rows sits at the wall to the horizon: its cells'
    # sums count the horizon's steps
    fast = GridPolicy(grid, q_left, backend="numba")
    sums = planner_feature_sums(env, fast, steps, states[:2], gamma=1.0, horizon=600, live=None)
    assert sums is not None
    assert np.array_equal(-sums.sum(axis=1) / (steps.n_features - 1), [600.0, 600.0])


@pytest.mark.parametrize("gamma", [0.0, 0.5, 0.99, 1.0])
def test_skipped_gaussian_terms_leave_the_sums_bit_identical(
    gamma: float, planners: dict[str, GridPolicy]
) -> None:
    """One-dimensional Gaussians skip the terms below half an ulp of their sums: the sums are
    those of adding every term (the same compiled exp, so bit for bit on any machine), and the
    reference loop's. Narrow and wide bases, weights that vanish (gamma 0) or stay 1, and
    horizons long enough for most terms to be skipped."""
    from irlkit._rollout_kernels import _anchor, _feature_args, planner_sums_kernel

    policy = planners["mountaincar"]
    fast = GridPolicy(policy.grid, policy.q, backend="numba")
    ref = GridPolicy(policy.grid, policy.q, backend="numpy")
    env = MountainCar(backend="numba")
    states = np.random.default_rng(12).uniform((-1.2, -0.07), (0.6, 0.07), (120, 2))
    live = np.ones(len(states), dtype=np.bool_)
    for sigma in (0.005, 0.03, 0.5):
        rbf = GaussianGrid.from_bounds(-1.2, 0.6, 26, sigma=sigma)
        kind, arrays, d = _feature_args(rbf, 2)  # type: ignore[misc]
        for horizon in (2, 9, 300):
            sums = []
            for refresh in (0, 1, 8):
                out = np.zeros((len(states), d))
                bad = planner_sums_kernel(
                    0, states, live, horizon, gamma, 2.0, fast.kernel_args(), _anchor(env),
                    refresh, kind, *arrays, out,
                )  # fmt: skip
                assert bad == -1
                sums.append(out)
            assert np.array_equal(sums[0], sums[1]) and np.array_equal(sums[0], sums[2])
            want = discounted_feature_sums(
                MountainCar(backend="numpy"), ref, rbf, states, gamma=gamma, horizon=horizon
            )
            np.testing.assert_allclose(sums[2], want, rtol=1e-12, atol=0)
