"""Tests for irlkit.data.trajectory: validation and immutability of Trajectory / Demonstrations."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from irlkit.data import Demonstrations, Trajectory
from irlkit.data.trajectory import check_trajectories


def _traj(t: int = 4, **kw: object) -> Trajectory:
    args: dict[str, object] = {
        "observations": np.arange(2 * (t + 1), dtype=np.float64).reshape(t + 1, 2),
        "actions": np.arange(t) % 3,
        "rewards": -np.ones(t),
    }
    args.update(kw)
    return Trajectory(**args)  # type: ignore[arg-type]


def test_valid_trajectory_fields_and_length() -> None:
    traj = _traj(4, terminated=True, metadata={"source": "test", "k": (1, 2)})
    assert len(traj) == 4
    assert traj.observations.shape == (5, 2)
    assert traj.obs_t.shape == (4, 2) and traj.next_obs.shape == (4, 2)
    np.testing.assert_array_equal(traj.next_obs[0], [2.0, 3.0])
    assert traj.terminated and not traj.truncated
    assert traj.metadata == {"source": "test", "k": [1, 2]}  # JSON-normalised copy
    assert traj.rewards is not None and traj.rewards.dtype == np.float64


def test_arrays_are_read_only_copies() -> None:
    obs = np.zeros((3, 2))
    traj = Trajectory(obs, np.array([0, 1]))
    obs[0, 0] = 5.0
    assert traj.observations[0, 0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        traj.observations[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        traj.actions[0] = 2
    with pytest.raises(AttributeError):
        traj.terminated = True  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"observations": np.zeros((4, 2))}, r"observations has 4 rows.*needs 5"),
        ({"rewards": np.zeros(3)}, r"rewards must have shape \(4,\)"),
        ({"actions": np.array([], dtype=np.int64), "observations": np.zeros((1, 2))}, "T >= 1"),
        ({"terminated": True, "truncated": True}, "both true"),
        ({"terminated": 1}, "terminated must be a bool"),
        ({"metadata": {"x": object()}}, "metadata must be JSON"),
        ({"metadata": {"x": float("nan")}}, "metadata must be JSON"),
        ({"metadata": [1]}, "metadata must be a dict"),
        ({"observations": np.array([["a", "b"]] * 5)}, "observations must be a numeric"),
    ],
)
def test_bad_input_names_the_field(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        _traj(4, **kwargs)


def test_non_finite_values_name_field_and_index() -> None:
    obs = np.zeros((5, 2))
    obs[3, 1] = np.nan
    with pytest.raises(
        ValueError, match=r"observations has a non-finite value nan at index \(3, 1\)"
    ):
        _traj(4, observations=obs)
    rews = np.zeros(4)
    rews[2] = np.inf
    with pytest.raises(ValueError, match=r"rewards has a non-finite value inf at index \(2,\)"):
        _traj(4, rewards=rews)


def test_actions_checked_against_n_actions_and_spaces() -> None:
    _traj(4, actions=np.array([0, 1, 2, 1]), action_space=3)
    with pytest.raises(ValueError, match=r"actions\[2\] = 3 is outside the action space"):
        _traj(4, actions=np.array([0, 1, 3, 1]), action_space=3)
    with pytest.raises(ValueError, match=r"actions\[0\] = -1"):
        _traj(4, actions=np.array([-1, 1, 0, 1]), action_space=gym.spaces.Discrete(3))
    with pytest.raises(ValueError, match="must be integers"):
        _traj(4, actions=np.array([0.0, 1.0, 2.0, 1.0]), action_space=3)
    with pytest.raises(ValueError, match=r"shape \(T,\)"):
        _traj(4, actions=np.zeros((4, 1), dtype=np.int64), action_space=3)
    # Discrete with a start offset
    _traj(4, actions=np.array([5, 6, 5, 6]), action_space=gym.spaces.Discrete(2, start=5))
    box = gym.spaces.Box(-1.0, 1.0, shape=(2,))
    _traj(4, actions=np.zeros((4, 2)), action_space=box)
    bad = np.zeros((4, 2))
    bad[1, 0] = 1.5
    with pytest.raises(ValueError, match=r"actions\[1, 0\] = 1.5 is outside"):
        _traj(4, actions=bad, action_space=box)
    with pytest.raises(ValueError, match="action space must be"):
        _traj(4, action_space=gym.spaces.MultiBinary(2))


def test_without_action_space_any_numeric_actions_are_kept() -> None:
    traj = _traj(4, actions=np.array([7, 9, 11, 13]))
    np.testing.assert_array_equal(traj.actions, [7, 9, 11, 13])


def test_demonstrations_container() -> None:
    demos = Demonstrations([_traj(3), _traj(5)], env_id="MountainCar-v0", metadata={"a": 1})
    assert isinstance(demos.trajectories, tuple)
    assert len(demos) == 2 and demos.n_steps == 8
    assert [len(t) for t in demos] == [3, 5]
    assert demos[1].observations.shape == (6, 2)
    with pytest.raises(ValueError, match=r"trajectories\[1\] is a dict"):
        Demonstrations((_traj(3), {}))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="env_id"):
        Demonstrations((_traj(3),), env_id="")


def test_check_trajectories_consistency() -> None:
    with pytest.raises(ValueError, match="empty"):
        check_trajectories([])
    with pytest.raises(ValueError, match=r"trajectories\[1\]\.observations rows"):
        check_trajectories([_traj(3), _traj(3, observations=np.zeros((4, 3)))])
    with pytest.raises(ValueError, match="all or none must have rewards"):
        check_trajectories([_traj(3), _traj(3, rewards=None)])
    assert len(check_trajectories([_traj(3), _traj(2)])) == 2
