"""Tests of the grid planner: interpolation, exact values on small problems, the experts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irlkit.envs import run_episodes
from irlkit.envs.base import StepResult
from irlkit.envs.mountaincar import MountainCar
from irlkit.experts import planner_expert
from irlkit.mdp import FiniteMDP, value_iteration
from irlkit.planning import Grid, GridModel, GridPolicy, interpolation_weights, plan


class Walk:
    """1-D walk on [0, 1]: actions move by -h, 0, +h (h = one node spacing); ends at x >= 1.

    With ``noise``, the move is +-h/2 off with equal probability (a stochastic env).
    """

    name = "walk"
    gym_id = None
    state_dim = 1
    n_actions = 3
    max_episode_steps = 100

    def __init__(self, n_nodes: int = 11, noise: bool = False) -> None:
        self.h = 1.0 / (n_nodes - 1)
        self.noise = noise
        self.deterministic = not noise
        self.state_low = np.array([0.0])
        self.state_high = np.array([1.0])

    def step(self, states, actions, rng=None):
        move = (np.asarray(actions) - 1) * self.h
        if self.noise:
            move = move + rng.choice([-0.5, 0.5], size=move.shape) * self.h
        x = np.clip(states[:, 0] + move, 0.0, 1.0)
        term = x >= 1.0 - 1e-12
        return StepResult(x[:, None], term, np.full(x.shape, -1.0))

    def reset(self, rng, n):
        return np.zeros((n, 1))

    def is_terminal(self, states):
        return states[:, 0] >= 1.0 - 1e-12

    def obs_to_state(self, obs):
        return np.asarray(obs, dtype=np.float64)

    def state_to_obs(self, states):
        return np.asarray(states, dtype=np.float64)


# ------------------------------------------------------------------ interpolation


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-2.0, 3.0), min_size=3, max_size=3),
    st.integers(2, 6),
    st.integers(2, 6),
    st.integers(2, 6),
)
def test_interpolation_reproduces_affine_functions(coef, n0, n1, n2):
    grid = Grid(np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.5, 5.0]), (n0, n1, n2), [0, 0, 0])
    nodes = grid.nodes()
    f = nodes @ np.array(coef) + 0.7
    pts = np.random.default_rng(n0 * 100 + n1 * 10 + n2).uniform(grid.low, grid.high, (50, 3))
    _, w = grid.weights(pts)
    assert np.all(w >= 0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(grid.interpolate(f, pts), pts @ np.array(coef) + 0.7, atol=1e-10)


def test_interpolation_exact_at_nodes_and_clipped_outside():
    grid = Grid(np.array([0.0, -1.0]), np.array([1.0, 1.0]), (4, 3), [False, False])
    f = np.arange(12.0) ** 2
    np.testing.assert_allclose(grid.interpolate(f, grid.nodes()), f, atol=1e-12)
    outside = np.array([[-5.0, -9.0], [7.0, 9.0]])
    np.testing.assert_allclose(grid.interpolate(f, outside), [f[0], f[-1]])


def test_periodic_dimension_wraps():
    low, high = np.array([-np.pi]), np.array([np.pi])
    # 8 nodes on [-pi, pi); the value between the last node and -pi again mixes nodes 7 and 0
    f = np.arange(8.0)
    x_last = -np.pi + 7 * 2 * np.pi / 8
    mid = np.array([[x_last + np.pi / 8]])
    idx, w = interpolation_weights(mid, low, high, (8,), np.array([True]))
    assert sorted(idx[0].tolist()) == [0, 7]
    np.testing.assert_allclose(w[0], [0.5, 0.5])
    grid = Grid(low, high, (8,), [True])
    pts = np.array([[0.3], [0.3 + 2 * np.pi], [0.3 - 4 * np.pi]])
    vals = grid.interpolate(f, pts)
    np.testing.assert_allclose(vals, vals[0])


def test_grid_rejects_bad_shapes():
    with pytest.raises(ValueError, match="at least 2 nodes"):
        Grid(np.zeros(1), np.ones(1), (1,), [False])
    with pytest.raises(ValueError, match="high > low"):
        Grid(np.ones(1), np.ones(1), (3,), [False])
    with pytest.raises(ValueError, match="grid_shape has 2 entries"):
        GridModel.build(Walk(), (5, 5))


# ------------------------------------------------------------------ value iteration


def test_walk_values_are_steps_to_goal():
    env = Walk(11)
    model = GridModel.build(env, (11,))
    res = plan(model, "task", gamma=1.0, tol=1e-12)
    x = model.grid.nodes()[:, 0]
    steps = np.round((1.0 - x) / env.h)
    # task reward: -1 per step, the terminating one included; the goal node is terminal: worth 0
    np.testing.assert_allclose(res.values, -steps, atol=1e-9)
    assert res.values[-1] == 0.0 and np.all(res.q[:, -1] == 0.0)
    assert res.bellman_residual <= 1e-12
    assert res.iterations <= 12
    np.testing.assert_array_equal(res.policy(model.grid.nodes()[:-1]), 2)


def test_state_reward_matches_finite_mdp_value_iteration():
    env = Walk(9, noise=True)
    model = GridModel.build(env, (9,), n_samples=64, rng=3)
    N, A = model.n_nodes, model.n_actions
    # reference: the same model as a FiniteMDP with one extra absorbing terminal state
    P = np.zeros((A, N + 1, N + 1))
    P[:, :N, :N] = model.transitions.toarray().reshape(A, N, N)
    P[:, :N, N] = model.terminal_prob
    P[:, N, N] = 1.0
    reward = lambda s: np.sin(3 * s[:, 0]) - 0.5  # noqa: E731
    R = np.append(reward(model.grid.nodes()), 0.0)
    # the goal node x = 1 is terminal: absorbing, no reward (the extra state in all but name)
    np.testing.assert_array_equal(model.terminal_nodes, np.arange(N) == N - 1)
    R[N - 1] = 0.0
    ref = value_iteration(FiniteMDP(P, 0.9), R, tol=1e-12)
    res = plan(model, reward, gamma=0.9, tol=1e-12)
    np.testing.assert_allclose(res.values, ref.V[:N], atol=1e-9)
    np.testing.assert_allclose(res.q.T, ref.Q[:N], atol=1e-9)


def test_stochastic_model_is_seeded():
    env = Walk(9, noise=True)
    a = GridModel.build(env, (9,), n_samples=8, rng=5)
    b = GridModel.build(env, (9,), n_samples=8, rng=5)
    c = GridModel.build(env, (9,), n_samples=8, rng=6)
    assert (a.transitions != b.transitions).nnz == 0
    assert (a.transitions != c.transitions).nnz > 0
    with pytest.raises(ValueError, match="stochastic"):
        GridModel.build(env, (9,))


def test_bad_rewards_are_rejected():
    model = GridModel.build(Walk(5), (5,))
    with pytest.raises(ValueError, match="shape"):
        plan(model, lambda s: np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        plan(model, lambda s: np.full(s.shape[0], np.nan))
    with pytest.raises(ValueError, match="gamma"):
        plan(model, "task", gamma=1.5)
    with pytest.raises(RuntimeError, match="did not converge"):
        plan(model, "task", gamma=0.999, max_iterations=3)


def test_ties_go_to_the_lowest_action():
    grid = Grid(np.zeros(1), np.ones(1), (3,), [False])
    q = np.array([[1.0, 1.0, 2.0], [1.0, 0.0, 2.0]])  # (A=2, N=3)
    pol = GridPolicy(grid, q)
    np.testing.assert_array_equal(pol(np.array([[0.0], [0.5], [1.0]])), [0, 0, 0])
    assert pol.deterministic


# ------------------------------------------------------------------ experts


def test_mountaincar_planner_reaches_goal_from_1000_starts():
    env = MountainCar()
    policy = planner_expert("mountaincar", env=env)
    stats = run_episodes(env, policy, env.reset(np.random.default_rng(0), 1000))
    assert stats.success_rate == 1.0
    assert stats.mean_length <= 110


def test_mountaincar_terminal_nodes_are_worth_zero():
    env = MountainCar()
    model = GridModel.build(env, (40, 40))
    nodes = model.grid.nodes()
    goal = env.is_terminal(nodes)
    assert goal.sum() > 0
    np.testing.assert_array_equal(model.terminal_nodes, goal)
    A, N = model.n_actions, model.n_nodes
    rows = model.transitions.toarray().reshape(A, N, N)
    assert np.all(rows[:, goal, :] == 0.0)
    np.testing.assert_array_equal(model.terminal_prob[:, goal], 1.0)
    for reward in ("task", lambda s: 1.0 + s[:, 0] ** 2):
        res = plan(model, reward, gamma=0.95)
        assert np.all(res.values[goal] == 0.0)
        assert np.all(res.q[:, goal] == 0.0)
        assert np.all(res.values[~goal] != 0.0)


def test_planner_env_names_resolve_through_irlkit_envs():
    from irlkit.envs import canonical_name

    for alias, key in [
        ("MountainCar-v0", "mountaincar"),
        (" acrobot-v1 ", "acrobot"),
        ("irlkit/ContinuousGrid-v0", "continuous-grid"),
        ("continuous_grid", "continuous-grid"),
        ("continuous-grid", "continuous-grid"),
    ]:
        assert canonical_name(alias) == key
    with pytest.raises(ValueError, match="unknown environment 'pong'"):
        canonical_name("pong")
    policy = planner_expert("irlkit/ContinuousGrid-v0", grid_shape=(4, 4), n_samples=1)
    assert policy.q.shape == (4, 16)


def test_replanning_reuses_the_model_and_follows_the_reward():
    env = MountainCar()
    model = GridModel.build(env, (60, 60))
    # reward for staying in the left valley: the car should avoid the goal entirely
    left = plan(model, lambda s: (s[:, 0] < -0.5).astype(float), gamma=0.95)
    stats = run_episodes(env, left.policy, env.reset(np.random.default_rng(1), 200))
    assert stats.success_rate == 0.0
    task = plan(model, "task", gamma=0.99)
    stats = run_episodes(env, task.policy, env.reset(np.random.default_rng(1), 200))
    assert stats.success_rate == 1.0


@pytest.mark.slow
def test_acrobot_planner_expert():
    from irlkit.envs.acrobot import Acrobot
    from irlkit.experts import acrobot_expert

    env = Acrobot()
    stats = run_episodes(env, acrobot_expert(env), env.reset(np.random.default_rng(0), 1000))
    assert stats.success_rate >= 0.99
    assert stats.mean_length <= 100


def test_continuous_grid_planner_is_as_good_as_heading_for_the_corner():
    from irlkit.envs import ContinuousGrid

    env = ContinuousGrid()
    policy = planner_expert("continuous-grid", env=env)
    starts = env.reset(np.random.default_rng(0), 2000)

    def corner(s):  # north or east, whichever coordinate is further from the goal square
        return np.where(s[:, 1] < s[:, 0], 0, 1).astype(np.int64)

    def rand(s):
        return np.random.default_rng(9).integers(0, 4, s.shape[0])

    ret = {}
    for name, pol in [("planner", policy), ("corner", corner), ("random", rand)]:
        stats = run_episodes(env, pol, starts, max_steps=30, rng=1, gamma=0.9)
        ret[name] = stats.mean_return
    assert ret["planner"] >= ret["corner"] - 0.02
    assert ret["planner"] > ret["random"] + 3.0
    # away from the goal square the plan heads north or east
    far = starts[(starts[:, 0] < 0.6) & (starts[:, 1] < 0.6)]
    assert np.all(np.isin(policy(far), [0, 1]))


def test_planner_expert_arguments_are_checked():
    with pytest.raises(ValueError, match="unknown environment"):
        planner_expert("pong")
    with pytest.raises(ValueError, match="unknown planner settings"):
        planner_expert("mountaincar", resolution=3)
    from irlkit.experts import acrobot_expert
    from irlkit.policies import AcrobotEnergyPolicy

    assert isinstance(acrobot_expert(kind="controller"), AcrobotEnergyPolicy)
    with pytest.raises(ValueError, match="kind"):
        acrobot_expert(kind="oracle")  # type: ignore[arg-type]


def _steps_to_goal(env, policy, states, limit):
    """Steps each state needs to terminate under ``policy`` (``limit + 1`` if it does not)."""
    x = np.array(states, dtype=np.float64)
    steps = np.full(x.shape[0], limit + 1)
    live = np.ones(x.shape[0], dtype=bool)
    rng = np.random.default_rng(0)
    for t in range(limit):
        idx = np.flatnonzero(live)
        if idx.size == 0:
            break
        res = env.step(x[idx], policy(x[idx]), rng)
        x[idx] = res.next_states
        done = idx[res.terminated]
        steps[done] = t + 1
        live[done] = False
    return steps


def test_rollout_expert_takes_the_action_after_which_the_base_finishes_soonest():
    from irlkit.envs.mountaincar import MountainCar
    from irlkit.experts import rollout_expert

    env = MountainCar()

    def pump(s):  # push the way the car moves: reaches the goal from every start
        return np.where(s[:, 1] >= 0, 2, 0).astype(np.int64)

    expert = rollout_expert(env, pump, gamma=0.99, horizon=400)
    states = env.reset(np.random.default_rng(3), 200)
    states[:, 1] = np.random.default_rng(4).uniform(-0.03, 0.03, 200)
    chosen = expert(states)
    # independent reference: each action's successor, then the base's steps to the goal from it
    A = env.n_actions
    succ = env.step(np.repeat(states, A, 0), np.tile(np.arange(A), 200), None)
    left = _steps_to_goal(env, pump, succ.next_states, 400).reshape(200, A)
    left = np.where(succ.terminated.reshape(200, A), 0, left)
    assert np.all(left[np.arange(200), chosen] == left.min(axis=1))
    # where several actions finish equally soon, the base's own action is kept
    tie = (left == left.min(axis=1, keepdims=True)).sum(axis=1) > 1
    base_is_best = left[np.arange(200), pump(states)] == left.min(axis=1)
    assert np.any(tie & base_is_best)
    np.testing.assert_array_equal(chosen[tie & base_is_best], pump(states)[tie & base_is_best])
    assert np.any(chosen != pump(states))  # it is not the base itself


@pytest.mark.slow
def test_rollout_expert_is_near_optimal_where_the_planner_is_not():
    """The LP's constraints ask for an expert whose action is best under its own values: under the
    task's reward the Acrobot planner passes that in under 60% of its states, its rollout expert
    in at least 80%, and it is faster."""
    from irlkit.envs.acrobot import Acrobot
    from irlkit.experts import acrobot_expert, rollout_expert
    from irlkit.improve import greedy_keep_expert
    from irlkit.irl.samplers import on_policy_states
    from irlkit.values import successor_values

    env = Acrobot()
    planner = acrobot_expert(env)
    expert = rollout_expert(env, planner)

    def task(s):
        return np.where(env.is_terminal(s), 0.0, -1.0)

    from irlkit.rewards import RewardFeature

    share = {}
    for name, pol in [("planner", planner), ("rollout", expert)]:
        states = on_policy_states(env, pol, 60, np.random.default_rng(1), n_episodes=4)
        q = successor_values(
            env, pol, RewardFeature(task, 4, 1.0), states, gamma=0.99, horizon=500
        )[:, :, 0]
        acts = pol(states)
        share[name] = float(np.mean(greedy_keep_expert(q, acts) == acts))
    assert share["planner"] < 0.6
    assert share["rollout"] >= 0.8
    starts = env.reset(np.random.default_rng(2), 30)
    assert (
        run_episodes(env, expert, starts).mean_length
        < run_episodes(env, planner, starts).mean_length
    )


def test_interpolation_weights_match_a_per_point_reference():
    """Every corner's node and weight, against a plain loop over points, corners and dimensions
    (a periodic and two clipped dimensions, points inside, outside and on the box's faces)."""
    rng = np.random.default_rng(5)
    shape = (5, 4, 3)
    periodic = np.array([False, True, False])
    low, high = np.array([-1.0, -np.pi, 0.0]), np.array([2.0, np.pi, 0.5])
    pts = rng.uniform(low - 1.0, high + 1.0, size=(300, 3))
    pts[:10] = low
    pts[10:20] = high
    idx, w = interpolation_weights(pts, low, high, shape, periodic)
    for m, p in enumerate(pts):
        lower, upper, frac = [], [], []
        for d, size in enumerate(shape):
            if periodic[d]:
                h = (high[d] - low[d]) / size
                u = ((p[d] - low[d]) / h) % size
                i0 = min(int(np.floor(u)), size - 1)
                lower.append(i0)
                upper.append((i0 + 1) % size)
            else:
                h = (high[d] - low[d]) / (size - 1)
                u = min(max((p[d] - low[d]) / h, 0.0), size - 1)
                i0 = min(int(np.floor(u)), size - 2)
                lower.append(i0)
                upper.append(i0 + 1)
            frac.append(min(max(u - i0, 0.0), 1.0))
        for c in range(8):
            node, weight = 0, 1.0
            for d in range(3):
                up = (c >> d) & 1
                node = node * shape[d] + (upper[d] if up else lower[d])
                weight *= frac[d] if up else 1.0 - frac[d]
            assert idx[m, c] == node
            assert w[m, c] == weight  # the same products in the same order: bit for bit


def test_racing_rollout_expert_chooses_as_the_full_valuation_does():
    """RolloutExpert stops each state's race at the first finish; ImprovedPolicy under the task's
    reward values every successor in full. They must choose the same actions, also with a short
    horizon, where rollouts that do not end in time tie and the base's action is kept."""
    from irlkit.envs.acrobot import Acrobot
    from irlkit.experts import rollout_expert
    from irlkit.improve import ImprovedPolicy, RolloutExpert
    from irlkit.policies import AcrobotEnergyPolicy
    from irlkit.rewards import task_state_reward

    def pump(s):
        return np.where(s[:, 1] >= 0, 2, 0).astype(np.int64)

    cases = [
        (MountainCar(), pump, np.random.default_rng(3)),
        (Acrobot(), AcrobotEnergyPolicy("dtheta1"), np.random.default_rng(4)),
    ]
    for env, base, rng in cases:
        states = rng.uniform(env.state_low, env.state_high, size=(120, env.state_dim))
        starts = env.reset(rng, 40)
        if env.name == "mountaincar":  # starts at rest are all the pump's: give them speed
            starts[:, 1] = rng.uniform(-0.03, 0.03, 40)
        states = np.concatenate([states[~env.is_terminal(states)], starts])
        for horizon in (300, 12):
            racing = rollout_expert(env, base, gamma=0.99, horizon=horizon)
            assert isinstance(racing, RolloutExpert)
            full = ImprovedPolicy(
                env, base, task_state_reward(env), gamma=0.99, horizon=horizon, bound=1.0
            )
            chosen = racing(states)
            np.testing.assert_array_equal(chosen, full(states))
            if horizon == 300:
                assert np.any(chosen != base(states))
        # the winners' finish times are exact; with 12 steps some states tie every action
        finish = RolloutExpert(env, base, horizon=12).finish_times(states)
        A = env.n_actions
        succ = env.step(np.repeat(states, A, 0), np.tile(np.arange(A), states.shape[0]), None)
        left = _steps_to_goal(env, base, succ.next_states, 11).reshape(-1, A)
        left = np.where(succ.terminated.reshape(-1, A), 0, np.minimum(left, 12))
        np.testing.assert_array_equal(finish.min(axis=1), left.min(axis=1))
        winners = finish == finish.min(axis=1, keepdims=True)
        np.testing.assert_array_equal(finish[winners], left[winners])
        assert np.any(finish.min(axis=1) == 12)
    assert RolloutExpert(MountainCar(), pump).finish_times(np.zeros((0, 2))).shape == (0, 3)


def test_racing_rollout_expert_arguments_are_checked():
    from irlkit.envs.continuous_grid import ContinuousGrid
    from irlkit.experts import rollout_expert
    from irlkit.improve import ImprovedPolicy, RolloutExpert

    def stay(s):
        return np.zeros(s.shape[0], dtype=np.int64)

    env = MountainCar()
    with pytest.raises(ValueError, match="gamma"):
        RolloutExpert(env, stay, gamma=0.0)
    with pytest.raises(ValueError, match="horizon"):
        RolloutExpert(env, stay, horizon=0)
    with pytest.raises(ValueError, match="explicit horizon"):
        RolloutExpert(env, stay, gamma=1.0, horizon=None)
    assert RolloutExpert(env, stay, horizon=None).horizon > 500  # H_eps at gamma 0.99
    with pytest.raises(ValueError, match="shape"):
        RolloutExpert(env, stay)(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="shape"):
        RolloutExpert(env, stay)(np.zeros(2))  # one state without its batch axis
    noisy = ContinuousGrid()
    with pytest.raises(ValueError, match="deterministic env"):
        RolloutExpert(noisy, stay)
    assert isinstance(rollout_expert(noisy, stay), ImprovedPolicy)


def test_plan_cache_plans_each_reward_once_and_returns_the_plan():
    from irlkit.features import StepGrid
    from irlkit.planning import PlanCache, plan_many
    from irlkit.rewards import LinearReward

    env = MountainCar()
    model = GridModel.build(env, (25, 25))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 5, dims=(0,))
    rng = np.random.default_rng(3)
    r1 = LinearReward(feats, rng.uniform(-1, 1, 5))
    r2 = LinearReward(feats, rng.uniform(-1, 1, 5))
    zero = LinearReward(feats, np.zeros(5))
    cache = PlanCache(model, gamma=0.95)
    got = cache.plan_many([r1, r2, -r1, r1, zero, -zero], progress=False)
    assert cache.planned == 4  # r1, r2, -r1, zero; the second r1 and -zero (-0.0) are reused
    assert cache.reused == 2
    assert got[3] is got[0] and got[5] is got[4]
    fresh = plan_many(model, [r1, r2, -r1, zero], gamma=0.95)
    for mine, ref in zip([got[0], got[1], got[2], got[4]], fresh, strict=True):
        assert np.array_equal(mine.values, ref.values)
        assert np.array_equal(mine.q, ref.q)
        assert mine.iterations == ref.iterations
    # a new reward object with the same weights is the same reward; a changed one is not
    again = cache.plan(LinearReward(feats, r2.alpha.copy()))
    assert again is got[1] and cache.planned == 4
    other = cache.plan(LinearReward(feats, r2.alpha + 1e-9))
    assert other is not got[1] and cache.planned == 5
    task = cache.plan("task")
    assert cache.plan("task") is task and cache.planned == 6
    assert np.array_equal(task.values, plan(model, "task", gamma=0.95).values)
    with pytest.raises(ValueError, match="gamma"):
        PlanCache(model, gamma=1.5)


def test_grid_model_policy_transitions_and_node_features() -> None:
    from irlkit.envs import make
    from irlkit.features import StepGrid
    from irlkit.planning import GridModel

    env = make("mountaincar")
    model = GridModel.build(env, (12, 10))
    N, A = model.n_nodes, model.n_actions
    actions = np.random.default_rng(0).integers(0, A, N)
    P = model.policy_transitions(actions)
    onehot = np.zeros((A, N))
    onehot[actions, np.arange(N)] = 1.0
    assert P.shape == (N, N)
    assert np.array_equal(P.toarray(), model.policy_transitions(onehot).toarray())
    T = model.transitions.toarray()
    assert np.array_equal(P.toarray()[5], T[actions[5] * N + 5])
    with pytest.raises(ValueError, match="policy has shape"):
        model.policy_transitions(np.zeros((A + 1, N)))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    Phi = model.node_features(feats)
    assert Phi.shape == (N, feats.n_features)
    assert model.terminal_nodes is not None and model.terminal_nodes.any()
    assert np.all(Phi[model.terminal_nodes] == 0.0)
    alive = ~model.terminal_nodes
    assert np.array_equal(Phi[alive], feats(model.grid.nodes())[alive])
