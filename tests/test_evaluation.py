"""Tests of irlkit.evaluation: improved policies, joint runs, tie handling, held-out checks."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs.base import run_episodes
from irlkit.envs.mountaincar import MountainCar
from irlkit.evaluation import Behaviour, behaviour, improved_behaviours, random_basis_rewards
from irlkit.experiments.mountaincar import step_bases
from irlkit.improve import ImprovedPolicy, greedy_by_index, greedy_keep_expert, tied_for_best
from irlkit.policies import MountainCarEnergyPolicy
from irlkit.rewards import LinearReward


def test_greedy_keeps_expert_on_ties() -> None:
    q = np.array([[1.0, 1.0, 0.0], [0.0, 2.0, 1.0], [3.0, 3.0, 3.0]])
    expert = np.array([1, 2, 0])
    np.testing.assert_array_equal(greedy_keep_expert(q, expert), [1, 1, 0])


def test_greedy_by_index_takes_the_lowest_tied_action() -> None:
    q = np.array([[1.0, 1.0, 0.0], [0.0, 2.0, 2.0], [3.0, 3.0, 3.0], [-5.0, -5.0 + 1e-12, -4.0]])
    np.testing.assert_array_equal(greedy_by_index(q), [0, 1, 0, 2])
    near = np.array([[100.0, 100.0 + 1e-8, 99.0]])  # within TIE_RTOL of the best: a tie
    np.testing.assert_array_equal(greedy_by_index(near), [0])


def test_tied_for_best_marks_every_action_within_the_tolerance() -> None:
    q = np.array([[1.0, 1.0, 0.0], [-300.0, -300.0 + 1e-8, -299.9], [2.0, 2.0, 2.0]])
    np.testing.assert_array_equal(
        tied_for_best(q), [[True, True, False], [False, False, True], [True, True, True]]
    )
    near = np.array([[-300.0, -300.0 + 1e-8, -400.0]])  # 1e-8 apart at scale 300: a tie
    np.testing.assert_array_equal(tied_for_best(near), [[True, True, False]])


def test_ties_decide_what_a_constant_reward_is_credited_with() -> None:
    """A zero reward ties every action everywhere. Ties kept for the expert turn its improved
    policy into the expert (it reaches the flag); ties by index push left forever (it never
    does), so the improved policy of a reward that says nothing cannot pass."""
    env = MountainCar()
    starts = env.reset(np.random.default_rng(1), 20)
    heuristic = MountainCarEnergyPolicy()
    feats = step_bases(0.2, False)
    zero = np.zeros((1, feats.n_features))
    (kept,) = improved_behaviours(env, heuristic, feats, zero, [starts], gamma=0.99, ties="expert")
    base = behaviour(env, heuristic, starts)
    assert kept.success_rate == base.success_rate == 1.0
    assert kept.mean_length == base.mean_length
    seen: list[tuple[int, int, int]] = []

    def watch(idx, states, q, actions, terminated):
        assert states.shape == (idx.size, 2) and q.shape == (idx.size, 3)
        seen.append((idx.size, int(np.sum(actions == 0)), int(np.sum(terminated))))

    (blind,) = improved_behaviours(env, heuristic, feats, zero, [starts], gamma=0.99, on_step=watch)
    assert blind.success_rate == 0.0
    assert len(seen) == env.max_episode_steps and all(n == k == 20 and d == 0 for n, k, d in seen)
    # the single-reward policy object follows the same two rules
    nothing = LinearReward(feats, zero[0])
    policy = ImprovedPolicy(env, heuristic, nothing, gamma=0.99, ties="index")
    np.testing.assert_array_equal(policy(starts), np.zeros(starts.shape[0]))
    kept_policy = ImprovedPolicy(env, heuristic, nothing, gamma=0.99)
    np.testing.assert_array_equal(kept_policy(starts), heuristic(starts))
    with pytest.raises(ValueError, match="ties"):
        ImprovedPolicy(env, heuristic, nothing, gamma=0.99, ties="any")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="ties"):
        improved_behaviours(env, heuristic, feats, zero, [starts], gamma=0.99, ties="best")  # type: ignore[arg-type]


def test_improvement_over_heuristic_under_task_like_reward() -> None:
    """All step bases at alpha = 1 give a constant reward per non-terminal step: the task's
    reward scaled. One step of improvement over the energy heuristic must not be worse, and the
    negated reward (which pays for staying away from the flag) must be much worse."""
    env = MountainCar()
    rng = np.random.default_rng(0)
    starts = env.reset(rng, 40)
    heuristic = MountainCarEnergyPolicy()
    feats = step_bases(0.2, False)
    task_like = LinearReward(feats, np.ones(feats.n_features))
    base = behaviour(env, heuristic, starts)
    better, worse = improved_behaviours(
        env,
        heuristic,
        feats,
        np.stack([task_like.alpha, -task_like.alpha]),
        [starts, starts],
        gamma=0.99,
    )
    assert better.success_rate == 1.0
    assert better.mean_length <= base.mean_length
    assert worse.success_rate < 0.5
    assert base.n_episodes == better.n_episodes == worse.n_episodes == 40
    assert better.n_successes == 40
    # The single-reward policy object agrees with the joint run up to exact ties, which the
    # scalar and the per-basis sums may round differently.
    single = run_episodes(env, ImprovedPolicy(env, heuristic, task_like, gamma=0.99), starts)
    assert abs(single.mean_length - better.mean_length) <= 0.02 * better.mean_length
    assert single.success_rate == better.success_rate


def test_random_rewards_are_seeded_and_in_the_box() -> None:
    feats = step_bases(0.2, False)
    a = random_basis_rewards(feats, 3, np.random.default_rng(4))
    b = random_basis_rewards(feats, 3, np.random.default_rng(4))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.alpha, y.alpha)
        assert np.all(np.abs(x.alpha) <= 1)
    assert not np.array_equal(a[0].alpha, a[1].alpha)


def test_projected_rewards_match_linear_rewards() -> None:
    from irlkit.rewards import ProjectedRewards

    feats = step_bases(0.2, False)
    rng = np.random.default_rng(3)
    alphas = rng.uniform(-1, 1, size=(4, feats.n_features))
    states = MountainCar().reset(rng, 50)
    proj = ProjectedRewards(feats, alphas)
    assert proj.n_features == 4 and proj.max_abs == feats.max_abs
    expected = np.column_stack([LinearReward(feats, a)(states) for a in alphas])
    np.testing.assert_allclose(proj(states), expected, atol=1e-12)


def test_task_state_reward_pays_minus_one_until_termination():
    from irlkit.envs.mountaincar import MountainCar
    from irlkit.experiments._sampled import true_state_reward
    from irlkit.rewards import task_state_reward

    env = MountainCar()
    states = np.array([[-0.5, 0.0], [0.49, 0.01], [0.5, 0.0], [0.6, 0.07]])
    np.testing.assert_array_equal(task_state_reward(env)(states), [-1.0, -1.0, 0.0, 0.0])
    assert true_state_reward is task_state_reward


def _wilson(k: int, n: int, z: float) -> tuple[float, float]:
    """The Wilson score interval written out (Wilson 1927, as in Brown, Cai & DasGupta 2001)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


@pytest.mark.parametrize(("k", "n"), [(0, 10), (4, 30), (6, 50), (50, 50)])
def test_success_interval_is_the_wilson_interval(k: int, n: int) -> None:
    b = Behaviour(k / n, 100.0, -100.0, n)
    assert b.n_successes == k
    lo, hi = b.success_interval(0.95)
    want = _wilson(k, n, 1.959963984540054)
    assert lo == pytest.approx(max(want[0], 0.0), abs=1e-12)
    assert hi == pytest.approx(min(want[1], 1.0), abs=1e-12)
    lo90, hi90 = b.success_interval(0.9)
    assert lo <= lo90 <= hi90 <= hi


def test_success_interval_of_no_episodes_and_bad_level() -> None:
    assert Behaviour(float("nan"), float("nan"), float("nan"), 0).success_interval() == (0.0, 1.0)
    with pytest.raises(ValueError, match="level must be in"):
        Behaviour(0.5, 1.0, 1.0, 2).success_interval(1.0)
