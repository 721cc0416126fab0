"""GridMCEIRL's solves with the LU of an earlier policy (:mod:`irlkit.irl._reused_lu`): the same
fit as factoring every system, with fewer factorizations."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from irlkit.data import Demonstrations
from irlkit.envs import make
from irlkit.experts import human_trajectories


def _system(n: int, seed: int, scale: float) -> sp.csr_matrix:
    """``I - 0.99 P`` with ``P`` a random sparse row-stochastic matrix (``scale``: how far it
    is from the first one of the same seed's pattern)."""
    rng = np.random.default_rng(seed)
    rows = np.repeat(np.arange(n), 4)
    cols = (rows + rng.integers(-3, 4, rows.size)) % n
    w = rng.uniform(0.5, 1.5, rows.size) * (1.0 + scale * rng.uniform(-1, 1, rows.size))
    P = sp.csr_matrix((w, (rows, cols)), shape=(n, n))
    P = sp.diags(1.0 / np.asarray(P.sum(axis=1)).ravel()) @ P
    return sp.csr_matrix(sp.identity(n) - 0.99 * P)


@pytest.mark.parametrize("transpose", [False, True])
def test_a_nearby_lu_solves_the_system_to_the_residual_asked(transpose: bool) -> None:
    from irlkit.irl._reused_lu import REUSE_RTOL, preconditioned_solve

    base, near = _system(200, 0, 0.0), _system(200, 0, 0.05)
    b = np.random.default_rng(1).normal(size=200)
    x = preconditioned_solve(near, splu(base.tocsc()), b, transpose)
    assert x is not None
    A = near.T if transpose else near
    assert np.linalg.norm(b - A @ x) <= REUSE_RTOL * np.linalg.norm(b)
    exact = splu(near.tocsc()).solve(b, trans="T" if transpose else "N")
    assert np.allclose(x, exact, rtol=1e-9, atol=1e-9)
    assert np.array_equal(preconditioned_solve(near, splu(base.tocsc()), 0 * b, False), 0 * b)


def test_a_far_lu_gives_up_instead_of_a_wrong_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    from irlkit.irl import _reused_lu

    monkeypatch.setattr(_reused_lu, "REUSE_KRYLOV_STEPS", 2)
    far = _system(200, 5, 0.0)  # another pattern altogether
    b = np.random.default_rng(2).normal(size=200)
    assert (
        _reused_lu.preconditioned_solve(far, splu(_system(200, 0, 0.0).tocsc()), b, False) is None
    )
    monkeypatch.setattr(_reused_lu, "REUSE_KRYLOV_STEPS", 0)
    near = _system(200, 0, 0.01)
    assert (
        _reused_lu.preconditioned_solve(near, splu(_system(200, 0, 0.0).tocsc()), b, False) is None
    )


def test_mce_with_reused_lus_fits_as_with_an_lu_per_system(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from irlkit.experiments.demos import task_features, task_model
    from irlkit.irl import _reused_lu, demo_methods

    env = make("mountaincar")
    trajs, meta = human_trajectories(env, 3, seed=3)
    demos = Demonstrations(trajs, env_id=env.gym_id, metadata=meta)
    model, features = task_model(env, 20), task_features(env, 9)
    counts: dict[str, int] = {}
    real = demo_methods._SoftPolicyIteration.solve

    def spy(self: Any, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = real(self, alpha)
        counts["factorizations"] = self.factorizations
        counts["reused"] = self.reused
        return out

    monkeypatch.setattr(demo_methods._SoftPolicyIteration, "solve", spy)
    reused = demo_methods.GridMCEIRL().fit(model, demos, features)
    assert counts["reused"] > counts["factorizations"] > 0
    monkeypatch.setattr(_reused_lu, "REUSE_KRYLOV_STEPS", 0)
    each = demo_methods.GridMCEIRL().fit(model, demos, features)
    assert counts["reused"] == 0
    assert reused.converged_ and each.converged_
    scale = float(np.max(np.abs(each.alpha_)))
    assert np.allclose(reused.alpha_, each.alpha_, rtol=0, atol=1e-4 * scale)
