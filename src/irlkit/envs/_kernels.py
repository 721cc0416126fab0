"""Compiled (numba) steps of the batched MountainCar-v0 and Acrobot-v1.

Each kernel walks the batch row by row with Gymnasium's scalar arithmetic in Gymnasium's order,
so its next states equal Gymnasium's (and the numpy reference's in ``mountaincar.py`` and
``acrobot.py``) bit for bit. Two points need care:

- ``cos`` and ``sin`` compile to calls of the C library's ``cos``/``sin`` (numba has no vector
  math library here), the functions that Gymnasium's ``math.cos`` and numpy's float64 ``cos``
  call.
- Gymnasium squares numpy float64 *scalars* (``dtheta2**2``), which numpy sends to libm's
  ``pow``; that is not always the correctly rounded ``x * x`` (see
  :func:`irlkit.envs.acrobot.gym_square`). numba compiles ``x ** 2``, ``x ** 2.0`` and
  ``math.pow(x, 2.0)`` alike to ``x * x`` (LLVM rewrites ``pow(x, 2.0)``), so the kernels take the
  exponent ``two`` as a run-time argument, which LLVM cannot see through, and call ``pow`` only
  for the squares whose exact value lies near a rounding midpoint (the integer test of
  ``gym_square``).

Every kernel also checks its input in the same pass (finite states, actions in range) and
returns the index of the first bad row, or -1; the caller then raises the reference checks'
error message.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from irlkit.envs import acrobot as _a
from irlkit.envs import mountaincar as _m
from irlkit.envs.base import check_actions, check_states

# numba freezes module globals as compile-time constants: plain floats here.
_FORCE = float(_m.FORCE)
_NEG_GRAVITY = float(-_m.GRAVITY)
_MAX_SPEED = float(_m.MAX_SPEED)
_MIN_POSITION = float(_m.MIN_POSITION)
_MAX_POSITION = float(_m.MAX_POSITION)
_GOAL_POSITION = float(_m.GOAL_POSITION)
_GOAL_VELOCITY = float(_m.GOAL_VELOCITY)


@njit(cache=True, nogil=True)
def mountaincar_row(position: float, velocity: float, a: int) -> tuple[float, float, bool]:
    """One MountainCar-v0 step of one state: ``(position, velocity, terminated)``."""
    velocity += (a - 1) * _FORCE + math.cos(3 * position) * _NEG_GRAVITY
    velocity = min(max(velocity, -_MAX_SPEED), _MAX_SPEED)
    position += velocity
    position = min(max(position, _MIN_POSITION), _MAX_POSITION)
    if position == _MIN_POSITION and velocity < 0:
        velocity = 0.0
    return position, velocity, position >= _GOAL_POSITION and velocity >= _GOAL_VELOCITY


@njit(cache=True, nogil=True)
def mountaincar_step_kernel(
    states: np.ndarray, actions: np.ndarray, out: np.ndarray, terminated: np.ndarray
) -> int:
    """MountainCar-v0 steps of ``states (B, 2)`` by ``actions (B,)`` into ``out`` and
    ``terminated``; returns -1, or the first row with a non-finite state or an action not in
    ``range(3)`` (rows before it are written)."""
    for i in range(states.shape[0]):
        position = states[i, 0]
        velocity = states[i, 1]
        a = actions[i]
        if not (math.isfinite(position) and math.isfinite(velocity)) or a < 0 or a > 2:
            return i
        out[i, 0], out[i, 1], terminated[i] = mountaincar_row(position, velocity, a)
    return -1


_D1_CONST = float(_a._D1_CONST)
_D1_INNER = float(_a._D1_INNER)
_I1 = float(_a._I1)
_I2 = float(_a._I2)
_D2_CONST = float(_a._D2_CONST)
_D2_COS = float(_a._D2_COS)
_PHI2 = float(_a._PHI2)
_PHI1_W2SQ = float(_a._PHI1_W2SQ)
_PHI1_COS = float(_a._PHI1_COS)
_DD2_W1SQ = float(_a._DD2_W1SQ)
_DD2_DEN = float(_a._DD2_DEN)
_HALF_PI = float(_a._HALF_PI)
_PI = float(math.pi)
_TWO_PI = float(_a._TWO_PI)
_DT = float(_a.DT)
_H = float(_a._H)
_H6 = float(_a._H6)
_MAX_VEL_1 = float(_a.MAX_VEL_1)
_MAX_VEL_2 = float(_a.MAX_VEL_2)
_WRAP_LIMIT = float(_a._WRAP_LIMIT)
_T_LOW = float(_a.AVAIL_TORQUE[0])
_T_MID = float(_a.AVAIL_TORQUE[1])
_T_HIGH = float(_a.AVAIL_TORQUE[2])
_POW_SAFE_LIMIT = float(_a._POW_SAFE_LIMIT)
_SMALLEST_NORMAL = float(_a._SMALLEST_NORMAL)
_MANTISSA = np.uint64(_a._MANTISSA)
_IMPLICIT_BIT = np.uint64(_a._IMPLICIT_BIT)
_LOW53 = np.uint64(_a._LOW53)
_SQRT2_SIGNIFICAND = np.uint64(_a._SQRT2_SIGNIFICAND)
_CANDIDATE_LOW = np.uint64(_a._CANDIDATE_LOW)
_CANDIDATE_SPAN = np.uint64(_a._CANDIDATE_SPAN)
_ONE = np.uint64(1)
#: Below this |theta1|, cos(theta1) > 0.07 and the tip cannot be above the bar (see below).
_NO_GOAL_T1 = 1.5
if math.cos(_NO_GOAL_T1) < 0.07:  # pragma: no cover - a fixed constant
    raise AssertionError("_NO_GOAL_T1 must keep cos(theta1) clear of 0")


@njit(cache=True, nogil=True)
def _square(x: float, two: float) -> float:
    """``x ** 2`` as numpy computes it for a float64 scalar (libm ``pow``), for finite ``x``.

    ``two`` must be 2.0, passed at run time (see the module docstring).
    """
    p = x * x
    if p >= _POW_SAFE_LIMIT or (p < _SMALLEST_NORMAL and x != 0.0):
        return math.pow(x, two)
    m = (np.float64(x).view(np.uint64) & _MANTISSA) | _IMPLICIT_BIT
    shift = _ONE if m < _SQRT2_SIGNIFICAND else np.uint64(0)
    f = ((m * m) << shift) & _LOW53
    if f - _CANDIDATE_LOW <= _CANDIDATE_SPAN:  # unsigned: wraps around below the window
        return math.pow(x, two)
    return p


@njit(cache=True, nogil=True)
def _dsdt(
    t1: float, t2: float, w1: float, w2: float, torque: float, two: float
) -> tuple[float, float]:
    """Gymnasium's ``AcrobotEnv._dsdt`` ("book"): ``(ddtheta1, ddtheta2)`` at one stage state."""
    c2 = math.cos(t2)
    s2 = math.sin(t2)
    d1 = _D1_CONST + (_D1_INNER + c2) + _I1 + _I2
    d2 = (_D2_CONST + _D2_COS * c2) + _I2
    phi2 = _PHI2 * math.cos(t1 + t2 - _HALF_PI)
    phi1 = (
        _PHI1_W2SQ * _square(w2, two) * s2
        - w2 * w1 * s2
        + _PHI1_COS * math.cos(t1 - _HALF_PI)
        + phi2
    )
    dd2 = (torque + d2 / d1 * phi1 - _DD2_W1SQ * _square(w1, two) * s2 - phi2) / (
        _DD2_DEN - _square(d2, two) / d1
    )
    dd1 = -(d2 * dd2 + phi1) / d1
    return dd1, dd2


@njit(cache=True, nogil=True)
def _wrap(x: float) -> float:
    """Gymnasium's ``wrap(x, -pi, pi)``."""
    while x > _PI:
        x = x - _TWO_PI
    while x < -_PI:
        x = x + _TWO_PI
    return x


@njit(cache=True, nogil=True)
def acrobot_row(
    t1: float, t2: float, w1: float, w2: float, torque: float, two: float
) -> tuple[float, float, float, float, bool, bool]:
    """One Acrobot-v1 step of one state: ``(theta1, theta2, dtheta1, dtheta2, terminated, ok)``;
    ``ok`` is False when an angle lands too far out to wrap (the rest is then meaningless)."""
    # Gymnasium's rk4 over [0, dt]: k1..k4, then y0 + dt / 6 * (k1 + 2 k2 + 2 k3 + k4)
    a1, a2 = _dsdt(t1, t2, w1, w2, torque, two)
    y1, y2, y3, y4 = t1 + _H * w1, t2 + _H * w2, w1 + _H * a1, w2 + _H * a2
    b1, b2 = _dsdt(y1, y2, y3, y4, torque, two)
    z1, z2, z3, z4 = t1 + _H * y3, t2 + _H * y4, w1 + _H * b1, w2 + _H * b2
    c1, c2 = _dsdt(z1, z2, z3, z4, torque, two)
    u1, u2, u3, u4 = t1 + _DT * z3, t2 + _DT * z4, w1 + _DT * c1, w2 + _DT * c2
    d1, d2 = _dsdt(u1, u2, u3, u4, torque, two)
    n1 = t1 + _H6 * (w1 + 2.0 * y3 + 2.0 * z3 + u3)
    n2 = t2 + _H6 * (w2 + 2.0 * y4 + 2.0 * z4 + u4)
    n3 = w1 + _H6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    n4 = w2 + _H6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    if not (abs(n1) <= _WRAP_LIMIT and abs(n2) <= _WRAP_LIMIT):
        return n1, n2, n3, n4, False, False
    n1 = _wrap(n1)
    n2 = _wrap(n2)
    n3 = min(max(n3, -_MAX_VEL_1), _MAX_VEL_1)
    n4 = min(max(n4, -_MAX_VEL_2), _MAX_VEL_2)
    # -cos(t1) - cos(t2 + t1) > 1.0; for |t1| < 1.5, cos(t1) > 0.07 and cos(.) >= -1, so the
    # rounded difference stays below 1 and the cosines are not needed.
    if abs(n1) < _NO_GOAL_T1:
        done = False
    else:
        done = -math.cos(n1) - math.cos(n2 + n1) > 1.0
    return n1, n2, n3, n4, done, True


@njit(cache=True, nogil=True)
def acrobot_torque(a: int) -> float:
    """The torque of action ``a`` (NaN for an action not in ``range(3)``)."""
    if a == 0:
        return _T_LOW
    if a == 1:
        return _T_MID
    if a == 2:
        return _T_HIGH
    return math.nan


@njit(cache=True, nogil=True)
def acrobot_step_kernel(
    states: np.ndarray, actions: np.ndarray, two: float, out: np.ndarray, terminated: np.ndarray
) -> int:
    """Acrobot-v1 steps of ``states (B, 4)`` by ``actions (B,)`` into ``out`` and
    ``terminated``; ``two`` must be 2.0 (see the module docstring). Returns -1, or the first row
    with a non-finite state, an action not in ``range(3)`` or an angle too far out to wrap after
    the step (rows before it are written)."""
    for i in range(states.shape[0]):
        t1 = states[i, 0]
        t2 = states[i, 1]
        w1 = states[i, 2]
        w2 = states[i, 3]
        if not (
            math.isfinite(t1) and math.isfinite(t2) and math.isfinite(w1) and math.isfinite(w2)
        ):
            return i
        a = actions[i]
        if a < 0 or a > 2:
            return i
        n1, n2, n3, n4, done, ok = acrobot_row(t1, t2, w1, w2, acrobot_torque(a), two)
        if not ok:
            return i
        out[i, 0] = n1
        out[i, 1] = n2
        out[i, 2] = n3
        out[i, 3] = n4
        terminated[i] = done
    return -1


def run_kernel(env: str, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step ``env`` (``"mountaincar"`` or ``"acrobot"``) by the compiled kernel.

    Checks the input like :func:`irlkit.envs.base.check_states` and
    :func:`~irlkit.envs.base.check_actions` (and Acrobot's wrap limit), with the same errors, but
    inside the kernel's pass over the batch. Returns ``(next_states (B, dim), terminated (B,))``.
    """
    dim = 2 if env == "mountaincar" else 4
    arr = np.asarray(states, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != dim:
        check_states(arr, dim, env)  # raises
    acts = np.asarray(actions)
    if acts.shape != (arr.shape[0],) or acts.dtype.kind not in "iu":
        check_actions(acts, arr.shape[0], 3, env)  # raises
    arr = np.ascontiguousarray(arr)
    acts = np.ascontiguousarray(acts, dtype=np.int64)
    out = np.empty((arr.shape[0], dim))
    terminated = np.empty(arr.shape[0], dtype=np.bool_)
    if env == "mountaincar":
        bad = mountaincar_step_kernel(arr, acts, out, terminated)
    else:
        bad = acrobot_step_kernel(arr, acts, 2.0, out, terminated)
    if bad >= 0:  # the reference checks name the problem
        check_states(arr, dim, env)
        check_actions(np.asarray(actions), arr.shape[0], 3, env)
        _a.acrobot_step(arr[bad : bad + 1], acts[bad : bad + 1], backend="numpy")
        raise AssertionError(f"{env}: the kernel refused row {bad} that the checks accept")
    return out, terminated
