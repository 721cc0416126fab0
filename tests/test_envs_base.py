"""The batched episode runner: exact answers on a counter env, agreement with Gymnasium loops."""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import pytest

from irlkit.envs import Acrobot, MountainCar, StepResult, run_episodes
from irlkit.envs.base import check_actions, check_states
from irlkit.policies import AcrobotEnergyPolicy, MountainCarEnergyPolicy


@dataclass(frozen=True, eq=False)
class Counter:
    """1-D env: the state grows by the action (0, 1 or 2); terminal at >= 5; reward = -action."""

    name: str = "counter"
    gym_id: str | None = None
    state_dim: int = 1
    n_actions: int = 3
    state_low: np.ndarray = field(default_factory=lambda: np.zeros(1))
    state_high: np.ndarray = field(default_factory=lambda: np.full(1, 10.0))
    max_episode_steps: int | None = 4
    deterministic: bool = True

    def step(self, states, actions, rng=None):
        nxt = states + actions[:, None]
        return StepResult(nxt, nxt[:, 0] >= 5, -actions.astype(float))

    def reset(self, rng, n):
        return np.zeros((n, 1))

    def is_terminal(self, states):
        return states[:, 0] >= 5

    def obs_to_state(self, obs):
        return obs

    def state_to_obs(self, states):
        return states


def test_counter_lengths_returns_and_success_are_exact() -> None:
    starts = np.array([[0.0], [3.0], [4.0], [1.0]])
    stats = run_episodes(Counter(), lambda s: np.full(len(s), 1), starts, gamma=0.5)
    # From 0 the four allowed steps end at 4 (time limit); from 1 the fourth step reaches 5.
    assert stats.lengths.tolist() == [4, 2, 1, 4]
    assert stats.success.tolist() == [False, True, True, True]
    assert stats.returns.tolist() == [-1.875, -1.5, -1.0, -1.875]
    assert stats.final_states[:, 0].tolist() == [4.0, 5.0, 5.0, 5.0]
    assert stats.success_rate == 0.75 and stats.mean_length == 2.75
    assert stats.mean_return == pytest.approx(-1.5625)


def test_policy_sees_only_live_episodes_and_records() -> None:
    seen: list[int] = []

    def policy(states: np.ndarray) -> np.ndarray:
        seen.append(len(states))
        return np.full(len(states), 2)

    starts = np.array([[0.0], [4.0], [2.0]])
    stats = run_episodes(Counter(), policy, starts, max_steps=10, record=True)
    assert seen == [3, 2, 1]
    assert stats.lengths.tolist() == [3, 1, 2]
    assert stats.states is not None and stats.actions is not None
    assert stats.states.shape == (4, 3, 1) and stats.actions.shape == (3, 3)
    assert stats.states[:, 0, 0].tolist() == [0.0, 2.0, 4.0, 6.0]
    assert np.isnan(stats.states[2:, 1, 0]).all() and stats.actions[1:, 1].tolist() == [-1, -1]


def test_on_step_sees_every_step_of_the_live_episodes() -> None:
    steps: list[tuple[list[int], list[float], list[int], list[bool]]] = []

    def watch(live, states, actions, result) -> None:
        steps.append(
            (live.tolist(), states[:, 0].tolist(), actions.tolist(), result.terminated.tolist())
        )

    starts = np.array([[0.0], [4.0], [2.0]])
    run_episodes(Counter(), lambda s: np.full(len(s), 2), starts, max_steps=10, on_step=watch)
    assert steps == [
        ([0, 1, 2], [0.0, 4.0, 2.0], [2, 2, 2], [False, True, False]),
        ([0, 2], [2.0, 4.0], [2, 2], [False, True]),
        ([0], [4.0], [2], [True]),
    ]


def test_zero_steps_and_empty_batches() -> None:
    stats = run_episodes(
        Counter(), lambda s: np.ones(len(s), dtype=int), np.zeros((2, 1)), max_steps=0
    )
    assert stats.lengths.tolist() == [0, 0] and not stats.success.any()
    empty = run_episodes(Counter(), lambda s: np.ones(len(s), dtype=int), np.zeros((0, 1)))
    assert np.isnan(empty.success_rate)


def test_bad_policy_output_is_named() -> None:
    with pytest.raises(ValueError, match="policy returned shape"):
        run_episodes(Counter(), lambda s: np.ones((len(s), 1), dtype=int), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="gamma"):
        run_episodes(Counter(), lambda s: np.ones(len(s), dtype=int), np.zeros((2, 1)), gamma=1.5)


def _gym_episode(gym_id: str, seed: int, policy) -> tuple[int, float, bool]:
    env = gym.make(gym_id)
    env.reset(seed=seed)
    length, ret = 0, 0.0
    while True:
        state = np.asarray(env.unwrapped.state, dtype=np.float64)[None, :]
        _, r, terminated, truncated, _ = env.step(int(policy(state)[0]))
        length += 1
        ret += float(r)
        if terminated or truncated:
            env.close()
            return length, ret, bool(terminated)


@pytest.mark.parametrize(
    ("env", "policy"),
    [
        (MountainCar(), MountainCarEnergyPolicy()),
        (MountainCar(), lambda s: np.ones(len(s), dtype=np.int64)),  # never arrives: time limit
        (Acrobot(), AcrobotEnergyPolicy()),
        (Acrobot(), lambda s: np.where(s[:, 3] > 0, 0, 2)),  # damps the swing: time limit
    ],
)
def test_run_episodes_agrees_with_a_gymnasium_episode_loop(env, policy) -> None:
    seeds = range(4)
    starts = np.concatenate([env.reset(np.random.default_rng(s), 1) for s in seeds])
    stats = run_episodes(env, policy, starts)
    for i, seed in enumerate(seeds):
        length, ret, terminated = _gym_episode(env.gym_id, seed, policy)
        assert (stats.lengths[i], stats.returns[i], stats.success[i]) == (length, ret, terminated)


def test_check_helpers() -> None:
    assert check_states([[1, 2]], 2, "x").dtype == np.float64
    assert check_actions(np.array([0, 1], dtype=np.int32), 2, 3, "x").dtype == np.int64
    with pytest.raises(ValueError, match=r"x: actions\[0\] = -1"):
        check_actions(np.array([-1, 1]), 2, 3, "x")


def test_periodic_dims_and_planner_spec_default_to_none_on_an_env_without_them() -> None:
    from irlkit.envs.base import periodic_dims, planner_spec

    env = Counter()
    assert not hasattr(env, "periodic") and not hasattr(env, "planner")
    assert periodic_dims(env) == (False,)
    assert planner_spec(env) is None


def test_the_builtin_envs_carry_their_periodic_dimensions_and_planner_settings() -> None:
    from irlkit.envs import ContinuousGrid
    from irlkit.envs.base import periodic_dims, planner_spec
    from irlkit.planning.spec import PlannerSpec

    mc, ac, cg = MountainCar(), Acrobot(), ContinuousGrid()
    assert periodic_dims(mc) == (False, False)
    assert periodic_dims(ac) == (True, True, False, False)
    assert periodic_dims(cg) == (False, False)
    assert planner_spec(mc) == PlannerSpec((150, 150), gamma=0.99)
    assert planner_spec(ac) == PlannerSpec(
        (21, 21, 21, 21), gamma=0.99, low=(-np.pi, -np.pi, -8.0, -16.0), high=(np.pi, np.pi, 8, 16)
    )
    assert planner_spec(cg) == PlannerSpec((50, 50), gamma=0.9, n_samples=16)
    # the planner's box lies inside the env's box, angles on the full circle
    assert np.all(np.asarray(ac.planner.low) >= ac.state_low)
    assert np.all(np.asarray(ac.planner.high) <= ac.state_high)
    # a frozen value: an env built with other settings carries those
    custom = MountainCar(planner=PlannerSpec((7, 9), gamma=0.5))
    assert planner_spec(custom) == PlannerSpec((7, 9), gamma=0.5)
    assert planner_spec(MountainCar()) == PlannerSpec((150, 150), gamma=0.99)


def test_bad_periodic_or_planner_fields_name_the_env() -> None:
    from irlkit.envs.base import periodic_dims, planner_spec
    from irlkit.planning.spec import PlannerSpec

    @dataclass(frozen=True, eq=False)
    class Odd(Counter):
        name: str = "odd"
        periodic: object = (True, False)
        planner: object = None

    with pytest.raises(ValueError, match=r"env 'odd': periodic must hold 1 booleans"):
        periodic_dims(Odd())
    with pytest.raises(ValueError, match=r"env 'odd': periodic must hold 1 booleans"):
        periodic_dims(Odd(periodic=("yes",)))
    assert periodic_dims(Odd(periodic=np.array([True]))) == (True,)
    with pytest.raises(ValueError, match=r"env 'odd': planner must be a PlannerSpec"):
        planner_spec(Odd(planner={"grid_shape": (5,)}))
    with pytest.raises(ValueError, match=r"env 'odd': planner.grid_shape has 2 entries"):
        planner_spec(Odd(planner=PlannerSpec((5, 5))))
    assert planner_spec(Odd(planner=PlannerSpec((5,)))) == PlannerSpec((5,))
