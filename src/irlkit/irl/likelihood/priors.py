"""The priors on the logit's coefficients: the ridge, the smooth prior of a step grid, the
level-free ridge, and the precision of the first keys' key biases."""

from __future__ import annotations

from typing import Any

import numpy as np

from irlkit._arrays import FloatArray

__all__ = [
    "KEY_BIAS_PRIOR",
    "PRIORS",
    "SMOOTH_RIDGE",
    "level_free_prior",
    "prior_matrix",
]


#: The priors on ``alpha``: its squared norm, or the squared differences of neighbouring cells.
PRIORS = ("ridge", "smooth")
#: The share of the ridge kept in the smooth prior (so the constant direction stays finite).
SMOOTH_RIDGE = 1e-2


def prior_matrix(features: Any, prior: str) -> FloatArray:
    """The ``(d, d)`` matrix ``P`` of the penalty ``l2 / 2 * alpha @ P @ alpha``.

    ``"ridge"``: the identity. ``"smooth"``: for a step grid (a feature map with ``edges``), the
    graph Laplacian of the cells' grid (``sum`` over neighbouring cells of ``(alpha_i -
    alpha_j)^2``) plus ``SMOOTH_RIDGE`` times the identity: a Gaussian Markov random field that
    lets the reward's level float and asks that it vary slowly from cell to cell. A constant
    reward is the smoothest of all, so on tasks whose reward is a constant per step (MountainCar,
    Acrobot) this prior leans towards the truth: say so when reporting with it. Other feature
    maps get the ridge.
    """
    d = int(features.n_features)
    if prior == "ridge":
        return np.eye(d)
    if prior != "smooth":
        raise ValueError(f"prior must be one of {PRIORS}; got {prior!r}")
    edges = getattr(features, "edges", None)
    if edges is None:
        return np.eye(d)
    shape = tuple(len(e) - 1 for e in edges)
    if int(np.prod(shape)) != d:
        return np.eye(d)
    idx = np.arange(d).reshape(shape)
    L = np.zeros((d, d))
    for axis in range(len(shape)):
        a = np.take(idx, np.arange(shape[axis] - 1), axis=axis).ravel()
        b = np.take(idx, np.arange(1, shape[axis]), axis=axis).ravel()
        np.add.at(L, (a, a), 1.0)
        np.add.at(L, (b, b), 1.0)
        np.add.at(L, (a, b), -1.0)
        np.add.at(L, (b, a), -1.0)
    return L + SMOOTH_RIDGE * np.eye(d)


def level_free_prior(features: Any, states: FloatArray, *, level: float = 1e-4) -> FloatArray:
    """The ``(d, d)`` matrix ``P`` of a ridge that leaves the reward's level (nearly) free.

    ``P = (I - U) + level * U`` with ``U`` the projector on the constant direction ``c`` of the
    basis over ``states`` (:func:`irlkit.features.constant_direction`: the weights whose reward
    is 1 everywhere). The penalty ``l2 / 2 * alpha @ P @ alpha`` is then the usual ridge on the
    part of ``alpha`` that varies the reward between states, and ``level`` times weaker on the
    part that shifts it by a constant: the intercept of a regression, left (almost) unpenalised
    as is customary (Hastie, Tibshirani & Friedman 2009, section 3.4.1), the small ``level``
    keeping the optimum finite when the choices are separable. A constant reward still has to
    be *chosen* by the data: in a task that ends, a constant cost per step makes the quicker
    actions the likelier ones, a constant gain the slower ones. A basis that cannot represent
    a constant (RMS residual above 1e-6) gets the plain ridge.
    """
    from irlkit.features import constant_direction

    d = int(features.n_features)
    if not level > 0:
        raise ValueError(f"level must be > 0; got {level}")
    c, residual = constant_direction(features, states)
    if residual > 1e-6 or not np.any(c):
        return np.eye(d)
    u = c / np.linalg.norm(c)
    U = np.outer(u, u)
    return np.asarray(np.eye(d) - U + level * U, dtype=np.float64)


#: ``first_key="bias"``: the prior precision of the first keys' key biases relative to ``l2``,
#: the same factor as the reward's level gets (:func:`level_free_prior`'s ``level``): the biases
#: are as nearly free as the level, held back only enough to stay finite when every episode
#: starts with the same key.
KEY_BIAS_PRIOR = 1e-4
