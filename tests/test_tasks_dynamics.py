"""The changed dynamics of the tasks' envs: Acrobot's link masses, equal to Gymnasium's with the
same masses; the default path unchanged; the Unterminated wrapper."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from irlkit.envs import Acrobot
from irlkit.envs._acrobot_masses import acrobot_step_masses
from irlkit.tasks.wrappers import Unterminated


def _states(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lim = [np.pi, np.pi, 4 * np.pi, 9 * np.pi]
    return rng.uniform(np.negative(lim), lim, (n, 4)), rng.integers(0, 3, n)


def _gym(states: np.ndarray, actions: np.ndarray, m1: float, m2: float):  # type: ignore[no-untyped-def]
    env = gym.make("Acrobot-v1").unwrapped
    env.reset(seed=0)
    env.LINK_MASS_1, env.LINK_MASS_2 = m1, m2
    out = np.empty_like(states)
    term = np.empty(len(states), dtype=bool)
    for i in range(len(states)):
        env.state = states[i].copy()
        _, _, term[i], _, _ = env.step(int(actions[i]))
        out[i] = env.state
    return out, term


@pytest.mark.parametrize(("m1", "m2"), [(1.0, 1.0), (1.0, 1.5), (0.8, 1.2)])
def test_changed_masses_step_as_gymnasium_with_those_masses(m1: float, m2: float) -> None:
    states, actions = _states(1500, 0)
    nxt, term = _gym(states, actions, m1, m2)
    res = Acrobot(link_mass_1=m1, link_mass_2=m2).step(states, actions)
    assert np.array_equal(res.next_states, nxt)
    assert np.array_equal(res.terminated, term)
    np.testing.assert_array_equal(res.reward, np.where(term, 0.0, -1.0))


def test_default_masses_keep_the_compiled_step() -> None:
    states, actions = _states(500, 1)
    default = Acrobot()
    assert default.default_dynamics and default.backend is None
    np.testing.assert_array_equal(
        default.step(states, actions).next_states,
        acrobot_step_masses(states, actions, 1.0, 1.0)[0],
    )
    heavy = Acrobot(link_mass_2=1.5)
    assert heavy.backend == "numpy" and not heavy.default_dynamics
    assert not np.array_equal(
        heavy.step(states, actions).next_states, default.step(states, actions).next_states
    )


def test_changed_masses_name_bad_settings() -> None:
    with pytest.raises(ValueError, match="compiled kernel holds Gymnasium's constants"):
        Acrobot(link_mass_1=2.0, backend="numba")
    with pytest.raises(ValueError, match="must be positive and finite"):
        Acrobot(link_mass_2=0.0)
    with pytest.raises(ValueError, match=r"actions\[0\] = 5 is not in range\(3\)"):
        Acrobot(link_mass_2=2.0).step(np.zeros((1, 4)), np.array([5]))


def test_unterminated_steps_as_its_env_and_never_ends() -> None:
    env = Acrobot()
    wrapped = Unterminated(env)
    up = np.array([[np.pi, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    assert env.is_terminal(up)[0] and not wrapped.is_terminal(up).any()
    states, actions = _states(200, 2)
    a, b = env.step(states, actions), wrapped.step(states, actions)
    np.testing.assert_array_equal(a.next_states, b.next_states)
    assert a.terminated.any() and not b.terminated.any()
    assert wrapped.name == "acrobot" and wrapped.state_dim == 4 and wrapped.n_actions == 3
    np.testing.assert_array_equal(
        wrapped.reset(np.random.default_rng(0), 3), env.reset(np.random.default_rng(0), 3)
    )


def test_noisy_continuous_grid_at_the_old_noise_is_the_continuous_grid() -> None:
    from irlkit.envs import ContinuousGrid
    from irlkit.tasks.grids import NoisyContinuousGrid

    rng = np.random.default_rng(0)
    x, a = rng.uniform(0, 1, (300, 2)), rng.integers(0, 4, 300)
    base = ContinuousGrid().step(x, a, np.random.default_rng(1))
    same = NoisyContinuousGrid(noise=0.1).step(x, a, np.random.default_rng(1))
    np.testing.assert_array_equal(base.next_states, same.next_states)
    np.testing.assert_array_equal(base.reward, same.reward)
    wide = NoisyContinuousGrid().step(x, a, np.random.default_rng(1))
    assert wide.next_states.std() > 0 and not np.array_equal(wide.next_states, base.next_states)
    # the changed noise spreads successors twice as wide (interior states, away from the walls)
    inner = np.all((x > 0.45) & (x < 0.55), axis=1)
    spread = np.abs(wide.next_states - x - 0.2 * np.array([[0, 1], [1, 0], [0, -1], [-1, 0]])[a])
    assert spread[inner].max() <= 0.2 + 1e-12 and spread[inner].max() > 0.1
    with pytest.raises(ValueError, match="needs rng"):
        NoisyContinuousGrid().step(x, a)


def test_current_continuous_grid_moves_the_step_by_its_current() -> None:
    from irlkit.envs import ContinuousGrid
    from irlkit.tasks import get_task
    from irlkit.tasks.grids import CHANGED_CURRENT, CurrentContinuousGrid

    rng = np.random.default_rng(0)
    x, a = rng.uniform(0, 1, (300, 2)), rng.integers(0, 4, 300)
    base = ContinuousGrid().step(x, a, np.random.default_rng(1))
    still = CurrentContinuousGrid(current=(0.0, 0.0)).step(x, a, np.random.default_rng(1))
    np.testing.assert_array_equal(base.next_states, still.next_states)
    moved = CurrentContinuousGrid().step(x, a, np.random.default_rng(1))
    np.testing.assert_array_equal(moved.reward, base.reward)
    expect = np.clip(base.next_states + np.array(CHANGED_CURRENT), 0.0, 1.0)
    np.testing.assert_array_equal(moved.next_states, expect)
    assert CHANGED_CURRENT == (0.0, -0.18) and np.all(
        moved.next_states[:, 1] <= base.next_states[:, 1]
    )
    task = get_task("continuous-grid")
    assert isinstance(task.changed_env, CurrentContinuousGrid)


def test_the_changed_pole_and_arm_are_the_documented_ones() -> None:
    from irlkit.tasks import get_task
    from irlkit.tasks.classic import CHANGED_LINK_MASSES, CHANGED_POLE_LENGTH

    pole = get_task("seals-cartpole").changed_env
    assert pole is not None and pole.length == CHANGED_POLE_LENGTH == 2.0
    arm = get_task("acrobot-swingup").changed_env
    assert isinstance(arm, Unterminated) and isinstance(arm.env, Acrobot)
    assert (arm.env.link_mass_1, arm.env.link_mass_2) == CHANGED_LINK_MASSES == (0.5, 0.5)


def test_the_longer_pole_tests_a_reward_over_the_clone() -> None:
    """On seals' CartPole the clone of the planner balances the original pole and falls far
    below the truth re-planned for the pole four times as long."""
    from irlkit.tasks import ContinuousTask, get_task
    from irlkit.tasks.separation import transfer

    task = get_task("seals-cartpole")
    assert isinstance(task, ContinuousTask)
    row = transfer(task, n_starts=60, clone_seeds=(0,))
    assert row["clone_here"] > 450 and row["changed_optimum"] > 400
    assert row["clone_below_optimum"] >= 0.5 and row["changed_share_lost"] >= 0.5


def test_changed_envs_stay_off_the_compiled_rollouts() -> None:
    """The compiled rollouts hold Gymnasium's constants: a changed car or arm never takes them
    (its backend is numpy), the default ones still do."""
    from irlkit._compiled import resolve_backend
    from irlkit._planning_kernels import grid_policy_env_code
    from irlkit.envs import MountainCar
    from irlkit.planning import GridModel, plan

    compiled = resolve_backend() == "numba"  # $IRLKIT_KERNELS=numpy takes neither

    car = MountainCar()
    policy = plan(GridModel.build(car, (10, 10)), "task").policy
    assert (grid_policy_env_code(car, policy) is not None) == compiled
    assert grid_policy_env_code(MountainCar(force=0.0009), policy) is None
    arm = Acrobot(link_mass_2=1.5)
    arm_policy = plan(GridModel.build(Acrobot(), (3, 3, 3, 3)), "task").policy
    assert (grid_policy_env_code(Acrobot(), arm_policy) is not None) == compiled
    assert grid_policy_env_code(arm, arm_policy) is None
