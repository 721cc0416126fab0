"""The named tasks and the demonstrators under their true rewards (irlkit.tasks)."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs import MountainCar
from irlkit.envs.mountaincar import GRAVITY
from irlkit.irl.maxent import MaxCausalEntIRL
from irlkit.mdp import value_iteration
from irlkit.tasks import (
    TASK_NAMES,
    ContinuousTask,
    FiniteTask,
    demonstrate,
    get_task,
    plan_reward,
    register_task,
    rollouts,
)
from irlkit.tasks.demonstrate import boltzmann_actions, task_model
from irlkit.tasks.mountaincar import cell_reward, left_hill_reward, position_cells


@pytest.fixture(scope="module")
def pothole() -> ContinuousTask:
    task = get_task("mountaincar-pothole")
    assert isinstance(task, ContinuousTask)
    return task


@pytest.fixture(scope="module")
def pothole_plan(pothole: ContinuousTask):  # type: ignore[no-untyped-def]
    return plan_reward(pothole, pothole.true_reward)


def test_every_named_task_builds_with_its_name() -> None:
    assert {"mountaincar-pothole", "gridworld"} <= set(TASK_NAMES)
    for name in TASK_NAMES:
        task = get_task(name)
        assert isinstance(task, ContinuousTask | FiniteTask)
        assert task.name == name
        assert get_task(name.upper()).name == name


def test_unknown_task_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown task 'nope'.*mountaincar-pothole.*gridworld"):
        get_task("nope")


def test_register_task_makes_a_users_task_reachable() -> None:
    register_task("my-grid", lambda: get_task("gridworld"))
    assert get_task("my-grid").name == "gridworld"
    assert "my-grid" not in TASK_NAMES
    with pytest.raises(ValueError, match="callable"):
        register_task("bad", 3)  # type: ignore[arg-type]


def test_pothole_reward_is_in_the_basis_and_costs_four_more_in_its_cell() -> None:
    x = np.array([[-0.5, 0.0], [-0.4, 0.0], [-0.21, 0.01], [-0.2, 0.0], [0.55, 0.0]])
    r = get_task("mountaincar-pothole").true_reward(x)  # type: ignore[union-attr]
    np.testing.assert_allclose(r, [-1.0, -5.0, -5.0, -1.0, -1.0], atol=1e-12)
    # any cell, any cost: the reward is -1 - cost inside, -1 outside
    centres = np.column_stack([-1.1 + 0.2 * np.arange(9), np.zeros(9)])
    for k in range(9):
        expected = np.where(np.arange(9) == k, -3.5, -1.0)
        np.testing.assert_allclose(cell_reward(k, 2.5)(centres), expected, atol=1e-12)
    with pytest.raises(ValueError, match=r"cell must be in 0\.\.8"):
        cell_reward(9, 1.0)
    assert position_cells().n_features == 9


def test_left_hill_reward_costs_more_left_of_minus_point_nine() -> None:
    x = np.array([[-0.95, 0.0], [-0.9, 0.0], [-0.5, 0.0]])
    np.testing.assert_array_equal(left_hill_reward(x), [-5.0, -1.0, -1.0])
    assert not get_task("mountaincar-lefthill").truth_in_basis


def test_planner_demonstrations_record_the_true_reward(pothole, pothole_plan) -> None:  # type: ignore[no-untyped-def]
    demos = demonstrate(pothole, "planner", 6, seed=3, plan=pothole_plan)
    assert len(demos) == 6 and demos.env_id == "MountainCar-v0"
    assert demos.metadata["task"] == "mountaincar-pothole"
    assert demos.metadata["demonstrator"] == "planner"
    crossed = 0
    for traj in demos:
        states = np.asarray(traj.observations[:-1], dtype=np.float64)
        np.testing.assert_allclose(traj.rewards, pothole.true_reward(states), atol=1e-12)
        assert traj.terminated  # the planner reaches the flag
        crossed += int(np.any(traj.rewards == -5.0))
        # the actions are the planner's at the (float64) states it was in
    assert crossed == 6  # every episode pays the pothole, so the env's -1 per step is not it
    again = demonstrate(pothole, "planner", 6, seed=3, plan=pothole_plan)
    for a, b in zip(demos, again, strict=True):
        np.testing.assert_array_equal(a.observations, b.observations)
    other = demonstrate(pothole, "planner", 6, seed=4, plan=pothole_plan)
    assert not np.array_equal(demos[0].observations, other[0].observations)


def test_planner_actions_are_the_plans_actions(pothole, pothole_plan) -> None:  # type: ignore[no-untyped-def]
    starts = pothole.sample_starts(np.random.default_rng(0), 5)
    ro = rollouts(pothole, pothole_plan.policy, starts)
    for t in range(5):
        live = ro.lengths > t
        expect = pothole_plan.policy(ro.states[t])
        np.testing.assert_array_equal(ro.actions[t][live], expect[live])
    np.testing.assert_allclose(ro.returns, ro.rewards.sum(axis=0))
    assert np.all(ro.terminated) and np.all(ro.lengths < 200)


def test_rollouts_on_a_fixed_horizon_absorb_at_the_goal() -> None:
    task = get_task("seals-mountaincar")
    assert isinstance(task, ContinuousTask) and task.fixed_horizon
    truth = plan_reward(task, task.true_reward)
    demos = demonstrate(task, "planner", 4, seed=0, plan=truth)
    for traj in demos:
        assert len(traj) == 200 and traj.truncated and not traj.terminated
        at_goal = MountainCar().is_terminal(np.asarray(traj.observations, dtype=np.float64))
        first = int(np.argmax(at_goal))
        assert at_goal[first] and np.all(at_goal[first:])  # absorbed: stays at the goal
        np.testing.assert_array_equal(traj.rewards[:first], -1.0)
        np.testing.assert_array_equal(traj.rewards[first:], 0.0)
        assert np.all(traj.observations[first:] == traj.observations[first])


def test_boltzmann_follows_q_and_at_low_temperature_is_the_planner(pothole, pothole_plan) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(0)
    q = np.array([[0.0, 1.0, 0.0]] * 20000)
    a = boltzmann_actions(q, 1.0, rng)
    p = np.exp([0.0, 1.0, 0.0]) / np.exp([0.0, 1.0, 0.0]).sum()
    np.testing.assert_allclose(np.bincount(a, minlength=3) / a.size, p, atol=0.01)
    cold = demonstrate(pothole, "boltzmann", 3, seed=1, plan=pothole_plan, temperature=1e-9)
    hot = demonstrate(pothole, "boltzmann", 3, seed=1, plan=pothole_plan, temperature=100.0)
    exact = demonstrate(pothole, "planner", 3, seed=1, plan=pothole_plan)
    for c in cold:  # at every state it visits, a clear best action is the planner's
        x = np.asarray(c.observations[:-1], dtype=np.float64)
        top = np.sort(pothole_plan.policy.q_values(x), axis=1)
        clear = top[:, -1] - top[:, -2] > 1e-6  # where no two actions tie
        assert clear.mean() > 0.9
        np.testing.assert_array_equal(c.actions[clear], pothole_plan.policy(x)[clear])
    assert not np.array_equal(hot[0].actions[:50], exact[0].actions[:50])
    assert cold.metadata["temperature"] == 1e-9
    with pytest.raises(ValueError, match="temperature must be a positive"):
        demonstrate(pothole, "boltzmann", 1, seed=0, plan=pothole_plan, temperature=0.0)


def test_human_is_steered_by_the_truths_planner(pothole, pothole_plan) -> None:  # type: ignore[no-untyped-def]
    demos = demonstrate(pothole, "human", 4, seed=2, plan=pothole_plan)
    assert demos.metadata["demonstrator"] == "human"
    assert demos.metadata["strategy"] == "planner of the true reward of mountaincar-pothole"
    assert all(len(t) <= 200 for t in demos)
    for traj in demos:
        states = np.asarray(traj.observations[:-1], dtype=np.float64)
        np.testing.assert_allclose(traj.rewards, pothole.true_reward(states), atol=1e-12)


def test_demonstrate_names_bad_arguments(pothole, pothole_plan) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=r"unknown demonstrator 'oracle'.*planner"):
        demonstrate(pothole, "oracle", 1, seed=0)
    with pytest.raises(ValueError, match="n_episodes must be >= 1"):
        demonstrate(pothole, "planner", 0, seed=0)
    with pytest.raises(ValueError, match=r"takes no option\(s\) \['temperature'\]"):
        demonstrate(pothole, "planner", 1, seed=0, temperature=2.0)
    with pytest.raises(ValueError, match="horizon 200"):
        demonstrate(pothole, "planner", 1, seed=0, plan=pothole_plan, horizon=10)
    with pytest.raises(ValueError, match="human-like player needs"):
        demonstrate(get_task("gridworld"), "human", 1, seed=0)


def test_gridworld_demonstrations_are_state_indices_under_the_optimum() -> None:
    task = get_task("gridworld")
    assert isinstance(task, FiniteTask)
    opt = value_iteration(task.mdp, task.true_reward)
    demos = demonstrate(task, "planner", 30, seed=0, horizon=20)
    P = task.mdp.P
    for traj in demos:
        s = np.asarray(traj.observations)
        assert s.dtype.kind == "i" and s.shape == (21,) and s[0] == 0  # NR00's start
        np.testing.assert_array_equal(traj.actions, opt.policy[s[:-1]])
        np.testing.assert_array_equal(traj.rewards, task.true_reward[s[:-1]])
        assert np.all(P[traj.actions, s[:-1], s[1:]] > 0)  # every move is possible
    assert np.mean([t.rewards.sum() for t in demos]) > 5  # most reach the goal and stay
    mce = MaxCausalEntIRL().fit(task.mdp, demos)  # MCE IRL reads them as they are
    assert mce.reward_.shape == (task.mdp.n_states,)


def test_finite_boltzmann_draws_from_the_softmax_of_q() -> None:
    task = get_task("gridworld")
    assert isinstance(task, FiniteTask)
    cold = demonstrate(task, "boltzmann", 5, seed=1, horizon=10, temperature=1e-9)
    hot = demonstrate(task, "boltzmann", 5, seed=1, horizon=10, temperature=1e3)
    opt = value_iteration(task.mdp, task.true_reward)
    top = np.sort(opt.Q, axis=1)
    clear = top[:, -1] - top[:, -2] > 1e-9  # states where no two actions tie
    for c in cold:  # at every state it visits, a clear best action is the planner's
        s = np.asarray(c.observations[:-1])
        np.testing.assert_array_equal(c.actions[clear[s]], opt.policy[s][clear[s]])
    assert len(np.unique(np.concatenate([t.actions for t in hot]))) == 4


def test_mountaincar_changed_dynamics_step_by_their_own_constants() -> None:
    x = np.array([[-0.5, 0.01], [0.3, -0.02]])
    a = np.array([0, 2])
    base = MountainCar().step(x, a)
    same = MountainCar(gravity=GRAVITY, backend="numpy").step(x, a)
    np.testing.assert_array_equal(base.next_states, same.next_states)
    heavy = MountainCar(gravity=1.2 * GRAVITY)
    assert heavy.backend == "numpy" and not heavy.default_dynamics
    v = x[:, 1] + (a - 1) * 0.001 + np.cos(3 * x[:, 0]) * (-1.2 * GRAVITY)
    np.testing.assert_allclose(heavy.step(x, a).next_states[:, 1], v, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="compiled kernel holds Gymnasium's constants"):
        MountainCar(force=0.002, backend="numba")
    with pytest.raises(ValueError, match="force must be a positive"):
        MountainCar(force=-1.0)


def test_every_task_has_a_changed_variant_of_the_same_shape() -> None:
    for name in TASK_NAMES:
        task = get_task(name)
        if isinstance(task, FiniteTask):
            assert task.changed_mdp is not None
            assert not np.array_equal(task.changed_mdp.P, task.mdp.P)
        else:
            assert task.changed_env is not None
            x = task.sample_starts(np.random.default_rng(0), 8)
            a = np.arange(8) % task.env.n_actions
            rng = [np.random.default_rng(1), np.random.default_rng(1)]
            r0 = task.env.step(x, a, None if task.env.deterministic else rng[0])
            r1 = task.changed_env.step(x, a, None if task.env.deterministic else rng[1])
            assert not np.array_equal(r0.next_states, r1.next_states)


def test_task_model_plans_on_the_changed_env(pothole) -> None:  # type: ignore[no-untyped-def]
    model = task_model(pothole, pothole.changed_env)
    assert model.env is pothole.changed_env
