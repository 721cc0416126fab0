"""Acrobot-v1's step under changed link masses (the changed-dynamics variant of the tasks), in
numpy: Gymnasium's ``_dsdt`` ("book"), rk4, wrap and bound with ``LINK_MASS_1``, ``LINK_MASS_2``
replaced. :class:`irlkit.envs.Acrobot` steps by it when its masses are not Gymnasium's."""

from __future__ import annotations

from math import pi

import numpy as np

from irlkit.envs._acrobot_kernel import (
    _H,
    _H6,
    _TWO_PI,
    AVAIL_TORQUE,
    DT,
    GRAVITY,
    LINK_COM_POS_1,
    LINK_COM_POS_2,
    LINK_LENGTH_1,
    LINK_MOI,
    MAX_VEL_1,
    MAX_VEL_2,
    WRAP_LIMIT,
)
from irlkit.envs.base import FloatArray, IntArray, check_actions, check_states

__all__ = ["acrobot_step_masses", "changed_backend"]


def _square(x: FloatArray) -> FloatArray:
    """``x ** 2`` as Gymnasium's numpy scalars compute it: libm's ``pow``."""
    return np.float_power(x, 2.0)


def _derivs_masses(y: FloatArray, torque: FloatArray, m1: float, m2: float) -> FloatArray:
    """Gymnasium's ``AcrobotEnv._dsdt`` ("book") on a ``(4, C)`` stage state for link masses
    ``m1``, ``m2``: every product of Gymnasium's expression in its order. Returns ``(4, C)``."""
    l1, lc1, lc2, i1, i2, g = (
        LINK_LENGTH_1,
        LINK_COM_POS_1,
        LINK_COM_POS_2,
        LINK_MOI,
        LINK_MOI,
        GRAVITY,
    )
    t1, t2, w1, w2 = y[0], y[1], y[2], y[3]
    c2, s2 = np.cos(t2), np.sin(t2)
    d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + i1 + i2
    d2 = m2 * (lc2**2 + l1 * lc2 * c2) + i2
    phi2 = m2 * lc2 * g * np.cos(t1 + t2 - pi / 2.0)
    phi1 = (
        -m2 * l1 * lc2 * _square(w2) * s2
        - 2 * m2 * l1 * lc2 * w2 * w1 * s2
        + (m1 * lc1 + m2 * l1) * g * np.cos(t1 - pi / 2)
        + phi2
    )
    dd2 = (torque + d2 / d1 * phi1 - m2 * l1 * lc2 * _square(w1) * s2 - phi2) / (
        m2 * lc2**2 + i2 - _square(d2) / d1
    )
    dd1 = -(d2 * dd2 + phi1) / d1
    return np.stack([w1, w2, dd1, dd2])


def _wrap(x: FloatArray) -> FloatArray:
    """Gymnasium's ``wrap(x, -pi, pi)``: -2 pi while ``x > pi``, then +2 pi while ``x < -pi``."""
    x = x.copy()
    while np.any(x > pi):
        x = np.where(x > pi, x - _TWO_PI, x)
    while np.any(x < -pi):
        x = np.where(x < -pi, x + _TWO_PI, x)
    return x


def acrobot_step_masses(
    states: FloatArray, actions: IntArray, link_mass_1: float, link_mass_2: float
) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """One Acrobot-v1 step of ``states (B, 4)`` (checked here) by ``actions (B,)`` with link masses
    ``link_mass_1``, ``link_mass_2``. Returns ``(next_states, terminated, reward)`` like
    :func:`irlkit.envs.acrobot.acrobot_step` (a ``ValueError`` names a row past
    ``WRAP_LIMIT``)."""
    states = check_states(states, 4, "acrobot")
    actions = check_actions(actions, states.shape[0], 3, "acrobot")
    y0 = np.ascontiguousarray(states.T)
    torque = np.asarray(AVAIL_TORQUE)[actions]
    m = (link_mass_1, link_mass_2)
    k1 = _derivs_masses(y0, torque, *m)
    k2 = _derivs_masses(y0 + _H * k1, torque, *m)
    k3 = _derivs_masses(y0 + _H * k2, torque, *m)
    k4 = _derivs_masses(y0 + DT * k3, torque, *m)
    nxt = y0 + _H6 * (k1 + 2 * k2 + 2 * k3 + k4)
    far = ~(np.abs(nxt[:2]) <= WRAP_LIMIT)
    if far.any():
        row = int(np.flatnonzero(far.any(axis=0))[0])
        raise ValueError(
            f"acrobot: row {row}, the state {np.asarray(states)[row].tolist()}, steps too far "
            f"out to wrap by repeated 2 pi steps (WRAP_LIMIT = {WRAP_LIMIT:g} rad)"
        )
    nxt[0] = _wrap(nxt[0])
    nxt[1] = _wrap(nxt[1])
    nxt[2] = np.minimum(np.maximum(nxt[2], -MAX_VEL_1), MAX_VEL_1)
    nxt[3] = np.minimum(np.maximum(nxt[3], -MAX_VEL_2), MAX_VEL_2)
    terminated = np.asarray(-np.cos(nxt[0]) - np.cos(nxt[1] + nxt[0]) > 1.0)
    return np.ascontiguousarray(nxt.T), terminated, np.where(terminated, 0.0, -1.0)


def changed_backend(
    name: str, values: tuple[float, ...], defaults: tuple[float, ...], backend: str | None
) -> str | None:
    """The backend of an env with dynamics parameters ``values``: ``backend`` when they are the
    ``defaults``, else ``"numpy"`` (the compiled kernels hold the defaults), after checking
    that each is a positive finite number and that ``"numba"`` was not asked for."""
    for value in values:
        if not (np.isfinite(float(value)) and float(value) > 0.0):
            raise ValueError(
                f"{name}: dynamics parameters must be positive and finite; got {values}"
            )
    if tuple(float(v) for v in values) == tuple(defaults):
        return backend
    if backend == "numba":
        raise ValueError(
            f"{name}: changed dynamics {values} step by the numpy step; the compiled kernel "
            "holds Gymnasium's constants"
        )
    return "numpy"
