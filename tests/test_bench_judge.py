"""The judge against the truth (irlkit.bench.judge): the gap closed, its interval, the nulls and
transfer, on tasks built here (MountainCar with a pothole cost, NR00's grid world)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from irlkit.bench.judge import (
    BOOTSTRAP_INTERVAL,
    ContinuousJudge,
    FiniteJudge,
    GapClosed,
    bootstrap_indices,
    constant_reward,
    finite_greedy_policy,
    gap_closed,
    true_returns,
)
from irlkit.envs.base import StepResult
from irlkit.envs.gridworld import nr00_gridworld
from irlkit.envs.mountaincar import MountainCar
from irlkit.features import StepGrid
from irlkit.mdp import FiniteMDP
from irlkit.planning.spec import PlannerSpec
from irlkit.rewards import LinearReward
from irlkit.tasks import ContinuousTask, FiniteTask

FEATURES = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
POTHOLE = 2  # the basis cell [-0.8, -0.6) costs 4 more per step


def pothole(states: np.ndarray) -> np.ndarray:
    cell = np.floor((np.asarray(states)[:, 0] + 1.2) / 0.2)
    return -1.0 - 4.0 * (cell == POTHOLE)


def pothole_value() -> float:
    """Not a task (tests/test_bench_runner.py names it to see it refused)."""
    return -4.0


@dataclass(frozen=True)
class WeakMountainCar(MountainCar):
    """MountainCar with a weaker engine (force 0.0008 instead of 0.001): changed dynamics."""

    name: str = "mountaincar-weak"

    def step(self, states, actions, rng=None):  # type: ignore[no-untyped-def]
        x, v = np.asarray(states, dtype=np.float64).T
        v = np.clip(v + (np.asarray(actions) - 1) * 0.0008 - 0.0025 * np.cos(3 * x), -0.07, 0.07)
        x = np.clip(x + v, -1.2, 0.6)
        v = np.where((x == -1.2) & (v < 0), 0.0, v)
        done = (x >= 0.5) & (v >= 0)
        return StepResult(np.stack([x, v], axis=1), done, -np.ones(x.shape[0]))


def task(fixed: bool = False, changed: bool = False) -> ContinuousTask:
    return ContinuousTask(
        name="mc-pothole-test",
        env=MountainCar(),
        true_reward=pothole,
        features=FEATURES,
        planner=PlannerSpec((41, 41), gamma=0.99),
        horizon=200,
        fixed_horizon=fixed,
        changed_env=WeakMountainCar() if changed else None,
        truth_in_basis=True,
    )


def truth_in_basis() -> LinearReward:
    # -1 - 4 [cell] = sum_i a_i phi_i with phi_i = -1 outside cell i, 0 inside: a_i = 4/9
    # everywhere but the pothole (a = 4/9 - 4 there) ... solved exactly by least squares.
    x = np.column_stack([np.linspace(-1.19, 0.59, 400), np.zeros(400)])
    alpha, *_ = np.linalg.lstsq(FEATURES(x), pothole(x), rcond=None)
    r = LinearReward(FEATURES, alpha)
    assert np.allclose(r(x), pothole(x))
    return r


@pytest.fixture(scope="module")
def judge() -> ContinuousJudge:
    return ContinuousJudge(task(changed=True), n_starts=200, n_random=2, n_boot=200, seed=3)


def test_gap_closed_exact_and_interval() -> None:
    rng = np.random.default_rng(0)
    c = -150.0 + rng.normal(0, 5, 500)
    o = c + 30.0 + rng.normal(0, 2, 500)
    m = c + 0.5 * (o - c) + rng.normal(0, 1, 500)
    g = gap_closed(m, c, o, bootstrap_indices(rng, 500, 400))
    assert g.estimate == pytest.approx(np.mean(m - c) / np.mean(o - c))
    assert g.lower < g.estimate < g.upper
    assert 0.4 < g.lower and g.upper < 0.6
    assert gap_closed(c, c, o, bootstrap_indices(rng, 500, 50)) == GapClosed(0.0, 0.0, 0.0)
    assert gap_closed(o, c, o, bootstrap_indices(rng, 500, 50)) == GapClosed(1.0, 1.0, 1.0)
    assert np.isnan(gap_closed(m, c, c).estimate)  # the task does not separate
    with pytest.raises(ValueError, match="one shape"):
        gap_closed(m[:3], c, o)


def test_true_returns_sums_the_occupied_states() -> None:
    env = MountainCar()
    starts = np.array([[-0.5, 0.0], [0.49, 0.05]])
    ret, reached = true_returns(env, pothole, lambda s: np.full(len(s), 2), starts, 200)
    # the second start reaches the goal in one step: it paid for its start state only
    assert ret[1] == -1.0 and reached[1] == 1.0
    # a policy that never moves right stays 200 steps, every state paid
    ret2, reached2 = true_returns(
        env, lambda s: -np.ones(len(s)), lambda s: np.ones(len(s), int), starts[:1], 200
    )
    assert ret2[0] == -200.0 and reached2[0] == 0.0


def test_truth_scores_one_constant_zero_negated_below(judge: ContinuousJudge) -> None:
    truth = truth_in_basis()
    j = judge.judge(truth, epic=False)
    assert j.interval == BOOTSTRAP_INTERVAL
    m = j.scores["method"]
    assert (m.gap.estimate, m.gap.lower, m.gap.upper) == (1.0, 1.0, 1.0)
    # the task separates: the constant null is well below the optimum
    assert j.scores["constant"].mean_return < 1.05 * j.scores["optimum"].mean_return
    assert j.scores["negated"].gap.estimate < 0
    for scale in (1.0, 0.3, 17.0):  # any negative constant is the constant null
        x = np.column_stack([np.linspace(-1.2, 0.6, 300), np.zeros(300)])
        alpha = np.linalg.lstsq(FEATURES(x), -scale * np.ones(300), rcond=None)[0]
        jc = judge.judge(LinearReward(FEATURES, alpha), epic=False)
        g = jc.scores["method"].gap
        assert (g.estimate, g.lower, g.upper) == (0.0, 0.0, 0.0), scale


def test_transfer_and_clone(judge: ContinuousJudge) -> None:
    truth = truth_in_basis()
    j = judge.judge(truth, clone=lambda s: np.full(len(s), 2, dtype=np.int64), epic=True)
    assert j.transfer["method"].gap.estimate == 1.0  # the truth re-planned there is the optimum
    assert j.transfer["optimum"].mean_return != j.scores["optimum"].mean_return
    assert "clone" in j.scores and "clone" in j.transfer
    assert j.epic is not None and j.epic < 0.05
    assert set(j.to_dict()) >= {"scores", "transfer", "epic", "interval"}


def test_fixed_horizon_constant_ties_to_the_lowest_action() -> None:
    j = ContinuousJudge(task(fixed=True), n_starts=50, n_random=0, n_boot=20, seed=1)
    plan = j.plans.plan(constant_reward(True))
    assert np.all(plan.policy(j.starts) == 0)
    assert j.judge(lambda s: np.zeros(len(s)), epic=False).scores["method"].gap.estimate == 0.0
    assert j.judge(lambda s: np.full(len(s), 1e-13), epic=False).scores["method"].gap == GapClosed(
        0.0, 0.0, 0.0
    )
    # a negative constant pays less than the absorbing goal (worth 0): it plans to reach it
    jc = j.judge(lambda s: -np.ones(len(s)), epic=False)
    assert jc.scores["constant"].success_rate == 0.0
    assert jc.scores["method"].success_rate == 1.0
    assert jc.scores["method"].gap.estimate > 0.5


def gridworld_task(changed: bool = False) -> FiniteTask:
    mdp = nr00_gridworld()
    other = nr00_gridworld(noise=0.6) if changed else None
    return FiniteTask(
        "grid-test", mdp, mdp.reward, np.eye(25), changed_mdp=other, truth_in_basis=True
    )


def test_finite_judge() -> None:
    t = gridworld_task(changed=True)
    fj = FiniteJudge(t, n_random=3, seed=0)
    j = fj.judge(t.true_reward, clone=finite_greedy_policy(t.mdp, t.true_reward))
    assert j.scores["method"].gap.estimate == 1.0 and j.evd == 0.0
    assert j.scores["clone"].gap.estimate == 1.0
    assert j.scores["negated"].gap.estimate < 0
    assert j.transfer["method"].gap.estimate == 1.0
    for c in (-1.0, 0.0, 2.5):
        g = fj.judge(np.full(25, c)).scores["method"].gap
        assert (g.estimate, g.lower, g.upper) == (0.0, 0.0, 0.0)
    assert np.all(finite_greedy_policy(t.mdp, np.zeros(25)) == 0)
    with pytest.raises(ValueError, match="25 states"):
        fj.judge(np.zeros(3))


def test_finite_judge_needs_no_changed_mdp_start() -> None:
    mdp = nr00_gridworld()
    other = FiniteMDP(nr00_gridworld(noise=0.5).P, 0.9)  # uniform start: the task's is used
    t = FiniteTask("g", mdp, mdp.reward, np.eye(25), changed_mdp=other)
    assert FiniteJudge(t, n_random=0).judge(mdp.reward).transfer["method"].gap.estimate == 1.0
