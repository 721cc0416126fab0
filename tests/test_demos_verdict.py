"""The verdict of a recovered reward against the constant reward (irlkit.experiments.demos.verdict)
and the intervals it reads (irlkit.experiments.demos.intervals): every branch of the rule."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from irlkit.experiments.demos.intervals import (
    AlphaIntervals,
    episode_halves,
    half_sample_intervals,
    is_constant,
    paired_difference,
    profile_intervals_of,
    varying_part,
)
from irlkit.experiments.demos.verdict import (
    UNMOVED,
    constant_verdict,
    demos_verdict,
    gap_kind,
    gap_verdict,
    seeds_verdict,
)

NAN = float("nan")


@pytest.mark.parametrize(
    ("gap", "kind", "words"),
    [
        ((0.93, 0.85, 1.0), "beats", "beats the constant reward by 0.93 of the gap (95% interval "
         "[0.85, 1.00])"),
        ((-0.2, -0.35, -0.05), "falls-short", "falls short of the constant reward by 0.20 of "
         "the gap (95% interval [-0.35, -0.05])"),
        ((0.1, -0.1, 0.3), "no-difference", "does not differ significantly from the constant "
         "reward: 0.10 of the gap (95% interval [-0.10, 0.30])"),
        ((0.0, 0.0, 0.0), "unmoved", UNMOVED),
        ((NAN, NAN, NAN), "separates-not", "the task does not separate rewards"),
        ((0.5, 0.5, 0.5), "beats", "by 0.50 of the gap"),  # a finite task's exact value
        ((-0.5, -0.5, -0.5), "falls-short", "by 0.50 of the gap"),
    ],
)  # fmt: skip
def test_every_branch_of_the_gap_verdict(
    gap: tuple[float, float, float], kind: str, words: str
) -> None:
    assert gap_kind(*gap) == kind
    assert words in gap_verdict(*gap)


def test_a_bench_row_counts_its_seeds_in_each_branch() -> None:
    one = seeds_verdict([(0.93, 0.85, 1.0)], 1)
    assert one == gap_verdict(0.93, 0.85, 1.0)
    text = seeds_verdict([(0.9, 0.8, 1.0), (0.0, 0.0, 0.0), (0.1, -0.1, 0.3)], 4)
    assert text.startswith("the recovered reward beats the constant reward on 1 of 4 seeds")
    assert "does not differ significantly on 1 of 4 seeds" in text
    assert "the demonstrations did not move it on 1 of 4 seeds" in text
    assert text.endswith("(mean 0.33 of the gap)")
    unmoved = seeds_verdict([(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)], 2)
    assert unmoved.startswith(UNMOVED + " on 2 of 2 seeds")
    assert "does not separate" in seeds_verdict([(NAN, NAN, NAN)] * 2, 2)


def _run(**extra: Any) -> dict[str, Any]:
    """A method's metrics of a --demos run, the reward moved and its policy short of the
    constant's."""
    return {
        "alpha": [1.0, 2.0, 3.0],
        "reward_is_constant": False,
        "same_episodes_as_constant": False,
        "alpha_interval_kind": "half-sampling",
        "alpha_interval_level": 0.95,
        "alpha_varying_zero_within_interval": False,
        "alpha_cells_moved": 2,
        "constant_return_difference": -3.5,
        "constant_return_difference_interval": [-4.0, -3.0],
        "reoptimized_episodes": 1000,
        "reoptimized_success_rate": 0.9,
        "control_negated_reoptimized_success_rate": 0.0,
        "control_random_reoptimized_success_rate": 0.1,
        **extra,
    }


def test_a_reward_that_is_the_constant_reads_as_the_prior_s_default() -> None:
    line = constant_verdict(_run(reward_is_constant=True, reward_level=-6.05))
    assert line.startswith(UNMOVED + ": its weights are equal in every cell (-6.05 per step)")
    assert "falls short of the constant reward's by 3.50" in line


def test_a_reward_whose_policy_is_the_constant_s_did_not_move_the_behaviour() -> None:
    line = constant_verdict(_run(same_episodes_as_constant=True))
    assert line.startswith("the demonstrations did not move the behaviour from the constant")
    assert "each of the 1000 starts" in line and "per episode" not in line


def test_a_varying_part_zero_within_its_interval_did_not_move_it_significantly() -> None:
    line = constant_verdict(_run(alpha_varying_zero_within_interval=True))
    assert line.startswith("the demonstrations did not move the reward significantly from the")
    assert "zero within its 95% half-sampling interval" in line


@pytest.mark.parametrize(
    ("diff", "interval", "words"),
    [
        (2.0, [1.0, 3.0], "its policy beats the constant reward's by 2.00 per episode"),
        (-3.5, [-4.0, -3.0], "its policy falls short of the constant reward's by 3.50"),
        (0.5, [-1.0, 2.0], "does not differ significantly from the constant reward's: +0.50"),
    ],
)
def test_a_moved_reward_says_which_cells_moved_and_how_its_policy_compares(
    diff: float, interval: list[float], words: str
) -> None:
    m = _run(constant_return_difference=diff, constant_return_difference_interval=interval)
    line = constant_verdict(m)
    assert line.startswith("the recovered reward moved from the constant: the varying part of")
    assert "nonzero within its 95% half-sampling interval in 2 of 3 cells" in line
    assert words in line and "(95% interval [" in line


def test_profile_intervals_and_no_intervals_are_said_so() -> None:
    prof = constant_verdict(_run(alpha_interval_kind="profile", alpha_cells_moved=None))
    assert "no constant reward lies inside every weight's 95% profile interval" in prof
    none = constant_verdict(_run(alpha_interval_kind=None))
    assert "(no interval on alpha)" in none
    old = constant_verdict({"reoptimized_success_rate": 0.5})
    assert old == "nothing says whether the recovered reward moved from the constant"


def test_the_whole_line_is_never_a_success_rate_alone() -> None:
    line = demos_verdict(_run())
    head, controls = line.rsplit("; ", 1)
    assert head == constant_verdict(_run())
    assert controls == (
        "re-optimised success rate 0.90 beats its controls' 0.00 (negated) and 0.10 (random)"
    )
    worse = demos_verdict(_run(control_negated_reoptimized_success_rate=0.95))
    assert "does NOT beat its controls'" in worse
    flagged = demos_verdict(_run(lp_objective=0.0, degenerate=True))
    assert "the recovered reward is zero" in flagged and "LP found no margin" in flagged


def test_the_varying_part_and_the_constant() -> None:
    np.testing.assert_allclose(varying_part(np.array([1.0, 2.0, 3.0])), [-1.0, 0.0, 1.0])
    assert is_constant(np.full(9, 0.75)) and is_constant(np.zeros(4))
    assert is_constant(np.array([0.75, 0.75 + 1e-13]))
    assert not is_constant(np.array([0.75, 0.7501]))


def test_half_sampling_intervals_are_student_t_with_the_jackknife_s_scale() -> None:
    """The refits on halves of n episodes: their spread times m / (n - m) (the delete-half
    jackknife) is the whole estimate's variance; Student's t with B - 1 degrees of freedom."""
    from scipy.stats import t

    alpha = np.array([1.0, 1.0, 4.0])
    draws = alpha + 0.1 * np.random.default_rng(0).standard_normal((6, 3))
    iv = half_sample_intervals(alpha, draws, 9, failed=1)
    assert iv is not None and iv.kind == "half-sampling" and (iv.n_resamples, iv.n_failed) == (7, 1)
    half = t.ppf(0.975, 5) * np.sqrt(4 / 5) * draws.std(axis=0, ddof=1)  # halves of 4 of 9
    np.testing.assert_allclose(iv.lower, alpha - half)
    np.testing.assert_allclose(iv.upper, alpha + half)
    even = half_sample_intervals(alpha, draws, 10)
    assert even is not None
    np.testing.assert_allclose(even.upper - alpha, t.ppf(0.975, 5) * draws.std(axis=0, ddof=1))
    assert iv.varying_lower is not None and iv.varying_upper is not None
    assert iv.varying_lower[2] > 0.0 and iv.varying_upper[0] < 0.0 and iv.cells_moved() == 3
    assert not iv.varying_zero()
    m = iv.to_metrics()
    assert m["alpha_interval_kind"] == "half-sampling" and m["alpha_cells_moved"] == 3
    assert (m["alpha_resamples"], m["alpha_resamples_failed"]) == (7, 1)
    assert half_sample_intervals(alpha, draws[:1], 9) is None  # one refit: no interval
    levels = np.array([[0.1], [0.0], [-0.1], [0.2]])  # the level moves, the shape does not
    flat = half_sample_intervals(np.ones(3), np.ones((4, 3)) + levels, 8)
    assert flat is not None and flat.varying_zero() and flat.cells_moved() == 0


def test_profile_intervals_fit_a_constant_when_they_share_a_point() -> None:
    info = {"alpha_interval_lower": [0.0, 0.5], "alpha_interval_upper": [1.0, 2.0]}
    iv = profile_intervals_of(info)
    assert iv is not None and iv.kind == "profile" and iv.varying_zero()
    assert iv.cells_moved() is None and "alpha_resamples" not in iv.to_metrics()
    apart = AlphaIntervals("profile", 0.95, np.array([0.0, 2.0]), np.array([1.0, 3.0]))
    assert not apart.varying_zero()
    assert profile_intervals_of({}) is None


def test_paired_difference_and_episode_halves() -> None:
    rng = np.random.default_rng(0)
    mine = np.array([-90.0, -100.0, -110.0, -95.0])
    const = mine + 5.0
    assert paired_difference(mine, const, None) == (-5.0, -5.0, -5.0)
    rs = rng.integers(0, 4, size=(200, 4))
    assert paired_difference(mine, const, rs) == (-5.0, -5.0, -5.0)  # no spread at all
    noisy = const + np.array([1.0, -2.0, 0.5, 3.0])
    mean, lo, hi = paired_difference(noisy, const, rs)
    assert mean == pytest.approx(0.625) and lo < mean < hi
    with pytest.raises(ValueError, match="one non-empty row"):
        paired_difference(np.zeros(0), np.zeros(0), None)
    idx = episode_halves(np.random.default_rng(1), 9, 50)
    assert idx.shape == (50, 4) and idx.min() >= 0 and idx.max() < 9
    assert all(np.unique(row).size == 4 for row in idx)  # each episode once in a half
    assert np.all(np.diff(idx, axis=1) > 0)
    assert np.unique(idx).size == 9  # every episode in some half
    np.testing.assert_array_equal(idx, episode_halves(np.random.default_rng(1), 9, 50))
    with pytest.raises(ValueError, match="n_episodes"):
        episode_halves(rng, 1, 3)
