"""Tests for irlkit.features: step grids, Gaussian grids, tile coding, Fourier, one-hot, concat."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irlkit.features import (
    Concat,
    FeatureMap,
    FourierBasis,
    GaussianGrid,
    StepGrid,
    Tabular,
    TileCoding,
)

MC_LOW = np.array([-1.2, -0.07])
MC_HIGH = np.array([0.6, 0.07])


def sample_box(rng: np.random.Generator, low: np.ndarray, high: np.ndarray, n: int) -> np.ndarray:
    return rng.uniform(low, high, size=(n, low.size))


def all_maps() -> list[tuple[FeatureMap, np.ndarray, np.ndarray]]:
    """Every kind of map with the box its states are drawn from."""
    pi = math.pi
    return [
        (StepGrid.from_width(-1.2, 0.6, 0.2), MC_LOW, MC_HIGH),
        (
            StepGrid.from_bounds([-pi, -pi], [pi, pi], 12, dims=(0, 1)),
            np.full(4, -pi),
            np.full(4, pi),
        ),
        (GaussianGrid.from_bounds(-1.2, 0.6, 26), MC_LOW, MC_HIGH),
        (GaussianGrid.from_bounds(0, 1, 15, dims=(0, 1)), np.zeros(2), np.ones(2)),
        (TileCoding.from_bounds(MC_LOW, MC_HIGH, 8, 8, dims=(0, 1)), MC_LOW, MC_HIGH),
        (FourierBasis.from_bounds(MC_LOW, MC_HIGH, 3, dims=(0, 1)), MC_LOW, MC_HIGH),
        (
            Concat((StepGrid.from_width(-1.2, 0.6, 0.2), GaussianGrid.from_bounds(-1.2, 0.6, 5))),
            MC_LOW,
            MC_HIGH,
        ),
    ]


# ------------------------------------------------------------------------------------------
# Properties every map shares
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("fmap,low,high", all_maps())
def test_shape_dtype_names_and_bound(fmap: FeatureMap, low: np.ndarray, high: np.ndarray) -> None:
    x = sample_box(np.random.default_rng(0), low, high, 300)
    phi = fmap(x)
    assert isinstance(fmap, FeatureMap)
    assert phi.shape == (300, fmap.n_features)
    assert phi.dtype == np.float64
    assert len(fmap.names) == fmap.n_features
    assert len(set(fmap.names)) == fmap.n_features
    assert np.all(np.abs(phi) <= fmap.max_abs)


@pytest.mark.parametrize("fmap,low,high", all_maps())
def test_every_basis_function_differs_from_every_other(
    fmap: FeatureMap, low: np.ndarray, high: np.ndarray
) -> None:
    # The seed's defect 1: lambdas built in a loop captured the loop variable late, so every
    # basis was the same function. Here no two columns may agree on all sample states.
    x = sample_box(np.random.default_rng(1), low, high, 4000)
    # States on the box's upper faces too: tile coding's unshifted tiling reaches its extra
    # last row of tiles only there.
    faces = [x[:300].copy() for _ in range(low.size)]
    for j, f in enumerate(faces):
        f[:, j] = high[j]
    phi = fmap(np.vstack([x, *faces]))
    distinct_columns = np.unique(np.round(phi.T, 6), axis=0)
    assert distinct_columns.shape[0] == phi.shape[1]


@pytest.mark.parametrize("fmap,low,high", all_maps())
def test_bad_states_are_rejected(fmap: FeatureMap, low: np.ndarray, high: np.ndarray) -> None:
    with pytest.raises(ValueError, match="shape"):
        fmap(np.zeros(5))
    with pytest.raises(ValueError, match="columns"):
        fmap(np.zeros((3, max(fmap.dims))))
    x = sample_box(np.random.default_rng(2), low, high, 3)
    x[1, fmap.dims[0]] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fmap(x)


# ------------------------------------------------------------------------------------------
# StepGrid
# ------------------------------------------------------------------------------------------


def test_mountaincar_step_grids() -> None:
    full = StepGrid.from_width(-1.2, 0.6, 0.2)
    assert full.n_features == 9
    assert full.edges[0][0] == -1.2 and full.edges[0][-1] == 0.6
    seed = StepGrid.from_width(-1.2, 0.4, 0.2)  # the seed report's eq. 15, literally
    assert seed.n_features == 8
    np.testing.assert_allclose(seed.edges[0], -1.2 + 0.2 * np.arange(9), atol=1e-12)
    # The goal region has no basis in the literal version: all -1 there.
    np.testing.assert_array_equal(seed(np.array([[0.55, 0.0]])), -np.ones((1, 8)))


def test_step_grid_values_at_edges_and_outside() -> None:
    g = StepGrid.from_edges([[0.0, 1.0, 2.0, 3.0]])
    x = np.array([[0.0], [0.5], [1.0], [2.999], [3.0], [-0.1], [3.1]])
    expected = -np.ones((7, 3))
    expected[0, 0] = expected[1, 0] = 0.0  # [0, 1)
    expected[2, 1] = 0.0  # 1.0 belongs to [1, 2), half-open below
    expected[3, 2] = expected[4, 2] = 0.0  # the last cell includes its upper edge
    np.testing.assert_array_equal(g(x), expected)
    np.testing.assert_array_equal(g.cell_index(x), [0, 0, 1, 2, 2, -1, -1])


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 7), st.integers(1, 7))
def test_every_point_in_the_box_is_in_exactly_one_cell(seed: int, n0: int, n1: int) -> None:
    g = StepGrid.from_bounds([-2.0, 0.0], [1.0, 5.0], [n0, n1], dims=(0, 1))
    rng = np.random.default_rng(seed)
    x = rng.uniform([-2.0, 0.0], [1.0, 5.0], size=(200, 2))
    # include the box's corners and grid edges exactly
    edges = list(itertools.product(g.edges[0], g.edges[1]))
    x = np.vstack([x, np.array(edges)])
    phi = g(x)
    assert np.all((phi == 0) | (phi == -1))
    np.testing.assert_array_equal((phi == 0).sum(axis=1), 1)


def test_step_grid_c_order_and_constructors_agree() -> None:
    a = StepGrid.from_bounds([0.0, 0.0], [2.0, 3.0], [2, 3], dims=(0, 1))
    b = StepGrid.from_width([0.0, 0.0], [2.0, 3.0], [1.0, 1.0], dims=(0, 1))
    c = StepGrid.from_edges([[0.0, 1.0, 2.0], [0.0, 1.0, 2.0, 3.0]], dims=(0, 1))
    assert a == b == c
    # C order: the last dimension varies fastest, so cell (1, 2) is feature 1 * 3 + 2 = 5
    assert int(c.cell_index(np.array([[1.5, 2.5]]))[0]) == 5
    assert c.names[5] == "s0[1,2] s1[2,3]"


def test_step_grid_uneven_width_cuts_the_last_cell() -> None:
    g = StepGrid.from_width(-math.pi, math.pi, 0.5)
    assert g.n_features == 13  # ceil(2 pi / 0.5)
    assert g.edges[0][-1] == math.pi
    assert g.edges[0][-1] - g.edges[0][-2] < 0.5


def test_step_grid_reads_only_its_dims() -> None:
    g = StepGrid.from_bounds(-1.0, 1.0, 4, dims=(2,))
    x = np.array([[9.0, 9.0, 0.1], [-9.0, -9.0, 0.1]])
    np.testing.assert_array_equal(g(x)[0], g(x)[1])


def test_step_grid_bad_parameters() -> None:
    with pytest.raises(ValueError, match="increasing"):
        StepGrid.from_edges([[0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="high"):
        StepGrid.from_bounds(1.0, 0.0, 3)
    with pytest.raises(ValueError, match="width"):
        StepGrid.from_width(0.0, 1.0, -0.1)
    with pytest.raises(ValueError, match="dims"):
        StepGrid.from_bounds([0.0, 0.0], [1.0, 1.0], 2, dims=(0, 0))


# ------------------------------------------------------------------------------------------
# GaussianGrid
# ------------------------------------------------------------------------------------------


def test_gaussian_grid_matches_the_formula() -> None:
    g = GaussianGrid.from_bounds(-1.2, 0.6, 26)
    assert g.n_features == 26
    assert g.sigma == pytest.approx((0.25 * 1.8 / 26,))
    np.testing.assert_allclose(g.centers[0], np.linspace(-1.2, 0.6, 26))
    x = np.random.default_rng(3).uniform(MC_LOW, MC_HIGH, size=(50, 2))
    s = g.sigma[0]
    ref = np.array(
        [[math.exp(-((p - c) ** 2) / (2 * s * s)) for c in g.centers[0]] for p in x[:, 0]]
    )
    ref = np.maximum(ref, math.exp(-700.0))
    np.testing.assert_allclose(g(x), ref, rtol=1e-12, atol=0)
    # peak 1 at each centre
    centres = np.column_stack([g.centers[0], np.zeros(26)])
    np.testing.assert_allclose(np.diag(g(centres)), 1.0)


def test_gaussian_grid_2d_is_the_joint_gaussian() -> None:
    g = GaussianGrid(((0.0, 0.5, 1.0), (0.2, 0.8)), sigma=(0.3, 0.1), dims=(0, 1))
    x = np.random.default_rng(4).uniform(0, 1, size=(40, 2))
    ref = np.empty((40, 6))
    for k, (c0, c1) in enumerate(itertools.product(g.centers[0], g.centers[1])):
        ref[:, k] = np.exp(-((x[:, 0] - c0) ** 2) / (2 * 0.09) - (x[:, 1] - c1) ** 2 / (2 * 0.01))
    np.testing.assert_allclose(g(x), np.maximum(ref, math.exp(-700.0)), rtol=1e-12)
    assert GaussianGrid.from_bounds(0, 1, 15, dims=(0, 1)).n_features == 225


def test_gaussian_grid_bad_parameters() -> None:
    with pytest.raises(ValueError, match="sigma"):
        GaussianGrid(((0.0, 1.0),), sigma=(0.0,))
    with pytest.raises(ValueError, match="repeated"):
        GaussianGrid(((0.0, 0.0),), sigma=(1.0,))


# ------------------------------------------------------------------------------------------
# TileCoding
# ------------------------------------------------------------------------------------------


def reference_tiles(x: np.ndarray, low: np.ndarray, high: np.ndarray, tiles: int, n: int) -> list:
    """A per-point, per-tiling loop written from Sutton & Barto's description."""
    k = x.size
    width = (high - low) / tiles
    out = []
    for t in range(n):
        offset = np.array([(t * (2 * j + 1)) % n for j in range(k)]) / n * width
        u = np.clip(x, low, high)
        coords = np.floor((u - low + offset) / width).astype(int)
        flat = 0
        for j in range(k):
            flat = flat * (tiles + 1) + coords[j]
        out.append(t * (tiles + 1) ** k + flat)
    return out


def test_tile_coding_matches_a_reference_loop() -> None:
    tc = TileCoding.from_bounds(MC_LOW, MC_HIGH, 8, 8, dims=(0, 1))
    assert tc.n_features == 8 * 9 * 9
    x = np.random.default_rng(5).uniform(MC_LOW - 0.01, MC_HIGH + 0.01, size=(100, 2))
    got = tc.active(x)
    for i in range(x.shape[0]):
        assert list(got[i]) == reference_tiles(x[i], MC_LOW, MC_HIGH, 8, 8)
    phi = tc(x)
    np.testing.assert_array_equal(phi.sum(axis=1), 8)
    assert set(np.unique(phi)) == {0.0, 1.0}


def test_tile_coding_generalises_locally() -> None:
    tc = TileCoding.from_bounds(MC_LOW, MC_HIGH, 8, 8, dims=(0, 1))
    x = np.array([[-0.5, 0.0]])
    near = tc(x + np.array([[0.01, 0.0]]))
    far = tc(x + np.array([[0.5, 0.0]]))
    shared_near = float((tc(x) * near).sum())
    shared_far = float((tc(x) * far).sum())
    assert shared_near > shared_far
    assert shared_far == 0.0
    # the tilings are offset from each other: each tiling's tile boundaries are in a different place
    xs = np.column_stack([np.linspace(-1.2, 0.6, 2000), np.zeros(2000)])
    changes = np.abs(np.diff(tc.active(xs), axis=0)) > 0  # (1999, n_tilings)
    where = [set(np.flatnonzero(changes[:, t])) for t in range(8)]
    assert all(where[a] != where[b] for a in range(8) for b in range(a + 1, 8))


def test_tile_coding_bad_parameters() -> None:
    with pytest.raises(ValueError, match="n_tilings"):
        TileCoding.from_bounds(0.0, 1.0, 4, 0)
    with pytest.raises(ValueError, match="tiles"):
        TileCoding.from_bounds(0.0, 1.0, 0, 4)


# ------------------------------------------------------------------------------------------
# Fourier, Tabular, Concat
# ------------------------------------------------------------------------------------------


def test_fourier_basis_matches_the_formula() -> None:
    fb = FourierBasis.from_bounds(MC_LOW, MC_HIGH, 2, dims=(0, 1))
    assert fb.n_features == 9
    x = np.random.default_rng(6).uniform(MC_LOW, MC_HIGH, size=(30, 2))
    u = (x - MC_LOW) / (MC_HIGH - MC_LOW)
    ref = np.column_stack(
        [np.cos(np.pi * (c0 * u[:, 0] + c1 * u[:, 1])) for c0 in range(3) for c1 in range(3)]
    )
    np.testing.assert_allclose(fb(x), ref, atol=1e-12)
    np.testing.assert_array_equal(fb(x)[:, 0], 1.0)


def test_tabular_is_one_hot_and_checks_indices() -> None:
    tab = Tabular(4)
    np.testing.assert_array_equal(tab(np.array([[2.0], [0.0], [3.0]])), np.eye(4)[[2, 0, 3]])
    np.testing.assert_array_equal(tab.active(np.array([[1.0]])), [[1]])
    with pytest.raises(ValueError, match=r"states\[1, 0\]"):
        tab(np.array([[1.0], [1.5]]))
    with pytest.raises(ValueError, match=r"0\.\.3"):
        tab(np.array([[4.0]]))
    with pytest.raises(ValueError, match="n_states"):
        Tabular(0)


def test_concat_stacks_features_and_names() -> None:
    a = StepGrid.from_width(-1.2, 0.6, 0.2)
    b = GaussianGrid.from_bounds(-0.07, 0.07, 3, dims=(1,))
    c = Concat((a, b))
    x = np.random.default_rng(7).uniform(MC_LOW, MC_HIGH, size=(10, 2))
    np.testing.assert_array_equal(c(x), np.hstack([a(x), b(x)]))
    assert c.dims == (0, 1)
    assert c.names == a.names + b.names
    with pytest.raises(ValueError, match="feature map"):
        Concat((a, "not a map"))  # type: ignore[arg-type]


def test_step_grid_projection_equals_dense_product() -> None:
    grid = StepGrid.from_bounds((-1.0, -2.0), (1.0, 2.0), (3, 4), dims=(0, 1))
    rng = np.random.default_rng(8)
    states = rng.uniform(-1.5, 2.5, size=(500, 2))  # some outside the box
    W = rng.normal(size=(grid.n_features, 3))
    np.testing.assert_allclose(grid.project(states, W), grid(states) @ W, atol=1e-12)
    with pytest.raises(ValueError, match="weights must have shape"):
        grid.project(states, W[:5])
