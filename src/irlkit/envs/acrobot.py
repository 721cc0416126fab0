"""Batched Acrobot-v1: Gymnasium 1.x's "book" dynamics and RK4 step, bit for bit, over a batch."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from math import pi

import numpy as np
from numba import njit

from irlkit._compiled import resolve_backend
from irlkit.envs.base import (
    FloatArray,
    IntArray,
    StepResult,
    check_actions,
    check_states,
    prepare_kernel_input,
)

#: Integration time step of one env step, in seconds (one RK4 step over ``[0, DT]``).
DT = 0.2
#: Link lengths [m], masses [kg], centre-of-mass positions [m], moments of inertia [kg m^2].
LINK_LENGTH_1 = 1.0
LINK_MASS_1 = 1.0
LINK_MASS_2 = 1.0
LINK_COM_POS_1 = 0.5
LINK_COM_POS_2 = 0.5
LINK_MOI = 1.0
#: Gravitational acceleration [m/s^2].
GRAVITY = 9.8
#: Angular velocity limits [rad/s] of the two joints (applied with ``bound`` after each step).
MAX_VEL_1 = 4 * pi
MAX_VEL_2 = 9 * pi
#: Torque [N m] applied at the second joint by actions 0, 1, 2.
AVAIL_TORQUE = (-1.0, 0.0, 1.0)
#: Start states are uniform on ``[-START_HALF_WIDTH, START_HALF_WIDTH]^4`` (then float32).
START_HALF_WIDTH = 0.1
#: Gymnasium's time limit for ``Acrobot-v1``.
MAX_EPISODE_STEPS = 500

# Coefficients of Gymnasium's ``_dsdt``, each computed with the same Python expression (and so
# rounded the same way) as the constant prefix of the corresponding product there. Products with a
# coefficient of exactly 1.0 (``m2``, ``2 * m2 * l1 * lc2``) are exact and are skipped below.
_M1, _M2, _L1 = LINK_MASS_1, LINK_MASS_2, LINK_LENGTH_1
_LC1, _LC2, _I1, _I2 = LINK_COM_POS_1, LINK_COM_POS_2, LINK_MOI, LINK_MOI
_D1_CONST = _M1 * _LC1**2  # first term of d1
_D1_INNER = _L1**2 + _LC2**2  # l1^2 + lc2^2 inside m2 * (...)
_D1_COS = 2 * _L1 * _LC2  # coefficient of cos(theta2) inside m2 * (...)
_D2_CONST = _LC2**2
_D2_COS = _L1 * _LC2
_PHI2 = _M2 * _LC2 * GRAVITY
_PHI1_W2SQ = -_M2 * _L1 * _LC2
_PHI1_W1W2 = 2 * _M2 * _L1 * _LC2
_PHI1_COS = (_M1 * _LC1 + _M2 * _L1) * GRAVITY
_DD2_W1SQ = _M2 * _L1 * _LC2
_DD2_DEN = _M2 * _LC2**2 + _I2
_HALF_PI = pi / 2.0
_TWO_PI = pi - -pi  # Gymnasium's wrap: diff = M - m
_H = DT / 2.0  # RK4 half step, as Gymnasium's rk4 computes it (dt = t[1] - t[0])
_H6 = DT / 6.0
if _M2 != 1.0 or _D1_COS != 1.0 or _PHI1_W1W2 != 1.0:  # pragma: no cover - constants are fixed
    raise AssertionError("acrobot constants changed: restore the skipped products")

#: Columns per chunk of the batched step: small enough that the temporaries stay in cache.
_CHUNK = 8192
#: The termination test is first decided in float32; values this close to 1 are redone in float64.
_TERMINAL_MARGIN = 1e-5
#: Angles beyond this after a step (never reached from the state box) are refused by ``_wrap``.
_WRAP_LIMIT = 1000 * pi
_VEL_LOW = np.array([[-MAX_VEL_1], [-MAX_VEL_2]])
_VEL_HIGH = np.array([[MAX_VEL_1], [MAX_VEL_2]])


#: Squares whose exact value lies at least this far (in ULPs) from the correctly rounded one are
#: recomputed by ``pow``. glibc's ``pow`` (``sysdeps/ieee754/dbl-64/e_pow.c``) is within
#: ``0.511 + |y log x| * 1.5 * 2**-15`` ULP of the exact value (0.54 at worst); for ``y = 2`` and
#: ``x * x < 2**128`` that is below 0.515, so ``pow`` can differ from the correctly rounded
#: ``x * x`` only past 0.485 ULP. Larger squares all go through ``pow``.
_POW_MARGIN = 0.47
_POW_SAFE_LIMIT = 2.0**128
_SMALLEST_NORMAL = 2.0**-1022
_MANTISSA = np.uint64((1 << 52) - 1)
_IMPLICIT_BIT = np.uint64(1 << 52)
_LOW53 = np.uint64((1 << 53) - 1)
#: The smallest 53-bit significand m with m * m >= 2**105 (ceil(2**52.5)).
_SQRT2_SIGNIFICAND = np.uint64(6369051672525773)
#: Discarded bits F (scaled to 53 bits) mark a candidate when |F - 2**52| <= _HALF_WIDTH.
_HALF_WIDTH = int((0.5 - _POW_MARGIN) * 2.0**53)
_CANDIDATE_LOW = np.uint64((1 << 52) - _HALF_WIDTH)
_CANDIDATE_SPAN = np.uint64(2 * _HALF_WIDTH)
#: Arrays up to this size are squared by ``pow`` outright (faster than the test below this size).
_POW_DIRECT_SIZE = 256


def gym_square(x: FloatArray) -> FloatArray:
    """``x ** 2`` as numpy computes it for a float64 *scalar* (libm ``pow``), for an array ``x``.

    Gymnasium squares scalars (``dtheta2**2``), which numpy sends to libm's ``pow``; that is not
    always the correctly rounded ``x * x`` that an array's ``x ** 2`` gives (about 1 square in
    1,000 differs by one ULP). Calling ``pow`` on a large array is slow, so the bits that
    rounding ``x * x`` discards are computed exactly in integers (the low bits of the 53-bit
    significand squared, modulo 2**64) and only the squares whose exact value lies within
    ``0.5 - _POW_MARGIN`` ULP of a rounding midpoint (about 6%) go through ``pow``. Arrays of up
    to ``_POW_DIRECT_SIZE`` squares, where that test costs more than it saves, all go through
    ``pow``.

    Args:
        x: finite float64 array of any shape.
    """
    if x.size <= _POW_DIRECT_SIZE:  # few squares: pow itself is cheaper than the bit test
        return np.float_power(x, 2.0)
    p = x * x
    if p.max() >= _POW_SAFE_LIMIT:
        return np.float_power(x, np.full(x.shape, 2.0))
    m = x.view(np.uint64) & _MANTISSA
    m |= _IMPLICIT_BIT
    # m * m has 105 bits below 2**105, and then rounding drops 52 bits, else 53: scale to 53.
    shift = (m < _SQRT2_SIGNIFICAND).view(np.uint8).astype(np.uint64)
    m *= m  # modulo 2**64: the low bits are exact
    m <<= shift
    m &= _LOW53
    m -= _CANDIDATE_LOW  # wraps around below the window
    candidates = m <= _CANDIDATE_SPAN
    if p.min() < _SMALLEST_NORMAL:  # subnormal or zero squares: pow decides (0 is exact)
        candidates |= (x != 0) & (np.abs(x) < 2.0**-511)
    idx = np.flatnonzero(candidates)
    if idx.size:
        flat = p.reshape(-1)
        flat[idx] = np.float_power(x.reshape(-1)[idx], np.full(idx.size, 2.0))
    return p


def _derivs(
    y: FloatArray, torque: FloatArray, k: FloatArray, trig: FloatArray, sq: FloatArray
) -> None:
    """Gymnasium's ``AcrobotEnv._dsdt`` ("book") on a ``(4, C)`` stage state ``y``.

    Writes ``k (4, C)`` = (dtheta1, dtheta2, ddtheta1, ddtheta2); ``trig`` and ``sq`` are
    ``(3, C)`` scratch buffers. Every floating-point operation is Gymnasium's, in its order
    (products with an exact coefficient of 1.0 are skipped, sums are reordered only where IEEE
    addition commutes).
    """
    t1, t2, w1, w2 = y[0], y[1], y[2], y[3]
    k[:2] = y[2:]
    # cos(t1 + t2 - pi/2), cos(t1 - pi/2), cos t2
    np.add(t1, t2, out=trig[0])
    trig[0] -= _HALF_PI
    np.subtract(t1, _HALF_PI, out=trig[1])
    np.cos(trig[:2], out=trig[:2])
    phi2, cos_phi1 = trig[0], trig[1]
    c2 = np.cos(t2, out=trig[2])
    s2 = np.sin(t2)
    # d1 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos t2) + I1 + I2, left to right, kept negated
    # (nd1 = -d1 exactly: IEEE rounding is symmetric), which saves a negation below
    nd1 = np.subtract(-_D1_INNER, c2)
    nd1 -= _D1_CONST
    nd1 -= _I1
    nd1 -= _I2
    # d2 = m2 (lc2^2 + l1 lc2 cos t2) + I2
    d2 = np.multiply(_D2_COS, c2, out=sq[2])
    d2 += _D2_CONST
    d2 += _I2
    # dtheta1**2, dtheta2**2 and d2**2 as Gymnasium's numpy scalars compute them, in one call
    sq[:2] = y[2:]
    sq = gym_square(sq)
    # phi2 = m2 lc2 g cos(t1 + t2 - pi/2)
    phi2 *= _PHI2
    # phi1 = -m2 l1 lc2 w2^2 sin t2 - 2 m2 l1 lc2 w2 w1 sin t2 + (m1 lc1 + m2 l1) g cos(t1 - pi/2)
    #        + phi2
    phi1 = sq[1]
    phi1 *= _PHI1_W2SQ
    phi1 *= s2
    tmp = w2 * w1
    tmp *= s2
    phi1 -= tmp
    cos_phi1 *= _PHI1_COS
    phi1 += cos_phi1
    phi1 += phi2
    # ddtheta2 = (a + d2 / d1 * phi1 - m2 l1 lc2 w1^2 sin t2 - phi2) / (m2 lc2^2 + I2 - d2^2 / d1)
    # with d2 / d1 * phi1 = -(d2 / nd1 * phi1) and d2^2 / d1 = -(d2^2 / nd1), exactly
    num = d2 / nd1
    num *= phi1
    np.subtract(torque, num, out=num)
    w1sq = sq[0]
    w1sq *= _DD2_W1SQ
    w1sq *= s2
    num -= w1sq
    num -= phi2
    den = sq[2]
    den /= nd1
    den += _DD2_DEN
    dd2 = np.divide(num, den, out=k[3])
    # ddtheta1 = -(d2 ddtheta2 + phi1) / d1 = (d2 ddtheta2 + phi1) / nd1
    dd1 = np.multiply(d2, dd2, out=k[2])
    dd1 += phi1
    dd1 /= nd1


def _wrap(x: FloatArray) -> None:
    """Gymnasium's ``wrap(x, -pi, pi)`` in place: -2 pi while ``x > pi``, +2 pi while ``< -pi``."""
    out = np.flatnonzero((x > pi) | (x < -pi))
    if out.size == 0:
        return
    sub = x[out]
    if not np.all(np.abs(sub) <= _WRAP_LIMIT):
        raise ValueError(
            f"acrobot: a step produced the angle {sub[~(np.abs(sub) <= _WRAP_LIMIT)][0]!r}, "
            "too far out to wrap by repeated 2 pi steps; the state is far outside the state box"
        )
    while True:
        high = sub > pi
        if not high.any():
            break
        sub[high] -= _TWO_PI
    while True:
        low = sub < -pi
        if not low.any():
            break
        sub[low] += _TWO_PI
    x[out] = sub


def _terminal(t1: FloatArray, t2: FloatArray) -> np.ndarray:
    """Gymnasium's ``-cos(t1) - cos(t2 + t1) > 1.0``, decided in float32 unless within 1e-5 of 1.

    float32 cos of float32-rounded angles in ``[-pi, pi]`` is within about 2e-6 of the float64
    value, so outside the margin the float32 answer is the float64 one; inside it, float64 decides.
    """
    a = t1.astype(np.float32)
    b = (t2 + t1).astype(np.float32)
    np.cos(a, out=a)
    np.cos(b, out=b)
    np.negative(a, out=a)
    a -= b
    done = a > 1.0
    close = np.flatnonzero(np.abs(a - np.float32(1.0)) <= _TERMINAL_MARGIN)
    if close.size:
        u, v = t1[close], t2[close]
        done[close] = -np.cos(u) - np.cos(v + u) > 1.0
    return done


def acrobot_step_columns(y0: FloatArray, torque: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """One Acrobot-v1 step on a ``(4, C)`` column-major batch (Gymnasium's rk4, wrap, bound).

    Args:
        y0: ``(4, C)`` rows theta1, theta2, dtheta1, dtheta2.
        torque: ``(C,)`` torque of each column's action.

    Returns:
        ``(next (4, C), terminated (C,))``.
    """
    k1 = np.empty_like(y0)
    k2 = np.empty_like(y0)
    k3 = np.empty_like(y0)
    k4 = np.empty_like(y0)
    y = np.empty_like(y0)
    trig = np.empty((3, y0.shape[1]))
    sq = np.empty((3, y0.shape[1]))
    _derivs(y0, torque, k1, trig, sq)
    np.multiply(_H, k1, out=y)
    y += y0
    _derivs(y, torque, k2, trig, sq)
    np.multiply(_H, k2, out=y)
    y += y0
    _derivs(y, torque, k3, trig, sq)
    np.multiply(DT, k3, out=y)
    y += y0
    _derivs(y, torque, k4, trig, sq)
    # y0 + dt / 6 * (k1 + 2 k2 + 2 k3 + k4)
    k2 *= 2.0
    k1 += k2
    k3 *= 2.0
    k1 += k3
    k1 += k4
    k1 *= _H6
    k1 += y0
    _wrap(k1[0])
    _wrap(k1[1])
    # Gymnasium's bound(x, m, M) = min(max(x, m), M)
    np.maximum(k1[2:], _VEL_LOW, out=k1[2:])
    np.minimum(k1[2:], _VEL_HIGH, out=k1[2:])
    return k1, _terminal(k1[0], k1[1])


def acrobot_step(
    states: FloatArray, actions: IntArray, backend: str | None = None
) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """One step of Acrobot-v1 for a batch.

    Args:
        states: ``(B, 4)`` float64 (theta1, theta2, dtheta1, dtheta2), finite.
        actions: ``(B,)`` int in {0, 1, 2} (torque -1, 0, +1).
        backend: ``"numba"`` (the compiled kernel) or ``"numpy"`` (the reference below); by
            default ``$IRLKIT_KERNELS``, else numba (:mod:`irlkit._compiled`). Both give the same
            bits.

    Returns:
        ``(next_states (B, 4), terminated (B,), reward (B,))``: reward -1, and 0 on the step that
        terminates (Gymnasium's ``-1.0 if not terminated else 0.0``).
    """
    if resolve_backend(backend) == "numba":
        next_states, terminated = _compiled_step(states, actions)
        return next_states, terminated, np.where(terminated, 0.0, -1.0)
    B = states.shape[0]
    cols = np.ascontiguousarray(states.T)
    torque = np.asarray(AVAIL_TORQUE)[actions]
    out = np.empty((B, 4))
    terminated = np.empty(B, dtype=np.bool_)
    for lo in range(0, B, _CHUNK):
        hi = min(lo + _CHUNK, B)
        nxt, done = acrobot_step_columns(cols[:, lo:hi], torque[lo:hi])
        out[lo:hi] = nxt.T
        terminated[lo:hi] = done
    reward = np.where(terminated, 0.0, -1.0)
    return out, terminated, reward


# The compiled step (numba). Each kernel walks the batch row by row with Gymnasium's scalar
# arithmetic in Gymnasium's order, so its next states equal Gymnasium's (and the numpy
# reference's above) bit for bit. ``cos`` and ``sin`` compile to calls of the C library's
# functions, the ones Gymnasium's numpy scalars call. Gymnasium squares numpy float64 *scalars*
# (``dtheta2**2``), which numpy sends to libm's ``pow``, not always the correctly rounded
# ``x * x`` (see :func:`gym_square`); numba compiles ``x ** 2``, ``x ** 2.0`` and
# ``math.pow(x, 2.0)`` alike to ``x * x`` (LLVM rewrites ``pow(x, 2.0)``), so the kernels take the
# exponent ``two`` as a run-time argument, which LLVM cannot see through, and call ``pow`` only for
# the squares whose exact value lies near a rounding midpoint (the integer test of
# ``gym_square``). The input is checked in the same pass; the first bad row's index comes back.


_K_D1_CONST = float(_D1_CONST)
_K_D1_INNER = float(_D1_INNER)
_K_I1 = float(_I1)
_K_I2 = float(_I2)
_K_D2_CONST = float(_D2_CONST)
_K_D2_COS = float(_D2_COS)
_K_PHI2 = float(_PHI2)
_K_PHI1_W2SQ = float(_PHI1_W2SQ)
_K_PHI1_COS = float(_PHI1_COS)
_K_DD2_W1SQ = float(_DD2_W1SQ)
_K_DD2_DEN = float(_DD2_DEN)
_K_HALF_PI = float(_HALF_PI)
_K_PI = float(math.pi)
_K_TWO_PI = float(_TWO_PI)
_K_DT = float(DT)
_K_H = float(_H)
_K_H6 = float(_H6)
_K_MAX_VEL_1 = float(MAX_VEL_1)
_K_MAX_VEL_2 = float(MAX_VEL_2)
_K_WRAP_LIMIT = float(_WRAP_LIMIT)
_K_T_LOW = float(AVAIL_TORQUE[0])
_K_T_MID = float(AVAIL_TORQUE[1])
_K_T_HIGH = float(AVAIL_TORQUE[2])
_K_POW_SAFE_LIMIT = float(_POW_SAFE_LIMIT)
_K_SMALLEST_NORMAL = float(_SMALLEST_NORMAL)
_K_MANTISSA = np.uint64(_MANTISSA)
_K_IMPLICIT_BIT = np.uint64(_IMPLICIT_BIT)
_K_LOW53 = np.uint64(_LOW53)
_K_SQRT2_SIGNIFICAND = np.uint64(_SQRT2_SIGNIFICAND)
_K_CANDIDATE_LOW = np.uint64(_CANDIDATE_LOW)
_K_CANDIDATE_SPAN = np.uint64(_CANDIDATE_SPAN)
_K_ONE = np.uint64(1)
#: Below this |theta1|, cos(theta1) > 0.07 and the tip cannot be above the bar (see below).
_K_NO_GOAL_T1 = 1.5
if math.cos(_K_NO_GOAL_T1) < 0.07:  # pragma: no cover - a fixed constant
    raise AssertionError("_K_NO_GOAL_T1 must keep cos(theta1) clear of 0")


@njit(cache=True, nogil=True)
def _gym_square_scalar(x: float, two: float) -> float:
    """``x ** 2`` as numpy computes it for a float64 scalar (libm ``pow``), for finite ``x``.

    ``two`` must be 2.0, passed at run time (see ``acrobot_step_kernel``).
    """
    p = x * x
    if p >= _K_POW_SAFE_LIMIT or (p < _K_SMALLEST_NORMAL and x != 0.0):
        return math.pow(x, two)
    m = (np.float64(x).view(np.uint64) & _K_MANTISSA) | _K_IMPLICIT_BIT
    shift = _K_ONE if m < _K_SQRT2_SIGNIFICAND else np.uint64(0)
    f = ((m * m) << shift) & _K_LOW53
    if f - _K_CANDIDATE_LOW <= _K_CANDIDATE_SPAN:  # unsigned: wraps around below the window
        return math.pow(x, two)
    return p


@njit(cache=True, nogil=True)
def _dsdt(
    t1: float, t2: float, w1: float, w2: float, torque: float, two: float
) -> tuple[float, float]:
    """Gymnasium's ``AcrobotEnv._dsdt`` ("book"): ``(ddtheta1, ddtheta2)`` at one stage state."""
    c2 = math.cos(t2)
    s2 = math.sin(t2)
    d1 = _K_D1_CONST + (_K_D1_INNER + c2) + _K_I1 + _K_I2
    d2 = (_K_D2_CONST + _K_D2_COS * c2) + _K_I2
    phi2 = _K_PHI2 * math.cos(t1 + t2 - _K_HALF_PI)
    phi1 = (
        _K_PHI1_W2SQ * _gym_square_scalar(w2, two) * s2
        - w2 * w1 * s2
        + _K_PHI1_COS * math.cos(t1 - _K_HALF_PI)
        + phi2
    )
    dd2 = (torque + d2 / d1 * phi1 - _K_DD2_W1SQ * _gym_square_scalar(w1, two) * s2 - phi2) / (
        _K_DD2_DEN - _gym_square_scalar(d2, two) / d1
    )
    dd1 = -(d2 * dd2 + phi1) / d1
    return dd1, dd2


@njit(cache=True, nogil=True)
def _wrap_scalar(x: float) -> float:
    """Gymnasium's ``wrap(x, -pi, pi)``."""
    while x > _K_PI:
        x = x - _K_TWO_PI
    while x < -_K_PI:
        x = x + _K_TWO_PI
    return x


@njit(cache=True, nogil=True)
def acrobot_row(
    t1: float, t2: float, w1: float, w2: float, torque: float, two: float
) -> tuple[float, float, float, float, bool, bool]:
    """One Acrobot-v1 step of one state: ``(theta1, theta2, dtheta1, dtheta2, terminated, ok)``;
    ``ok`` is False when an angle lands too far out to wrap (the rest is then meaningless)."""
    # Gymnasium's rk4 over [0, dt]: k1..k4, then y0 + dt / 6 * (k1 + 2 k2 + 2 k3 + k4)
    a1, a2 = _dsdt(t1, t2, w1, w2, torque, two)
    y1, y2, y3, y4 = t1 + _K_H * w1, t2 + _K_H * w2, w1 + _K_H * a1, w2 + _K_H * a2
    b1, b2 = _dsdt(y1, y2, y3, y4, torque, two)
    z1, z2, z3, z4 = t1 + _K_H * y3, t2 + _K_H * y4, w1 + _K_H * b1, w2 + _K_H * b2
    c1, c2 = _dsdt(z1, z2, z3, z4, torque, two)
    u1, u2, u3, u4 = t1 + _K_DT * z3, t2 + _K_DT * z4, w1 + _K_DT * c1, w2 + _K_DT * c2
    d1, d2 = _dsdt(u1, u2, u3, u4, torque, two)
    n1 = t1 + _K_H6 * (w1 + 2.0 * y3 + 2.0 * z3 + u3)
    n2 = t2 + _K_H6 * (w2 + 2.0 * y4 + 2.0 * z4 + u4)
    n3 = w1 + _K_H6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    n4 = w2 + _K_H6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    if not (abs(n1) <= _K_WRAP_LIMIT and abs(n2) <= _K_WRAP_LIMIT):
        return n1, n2, n3, n4, False, False
    n1 = _wrap_scalar(n1)
    n2 = _wrap_scalar(n2)
    n3 = min(max(n3, -_K_MAX_VEL_1), _K_MAX_VEL_1)
    n4 = min(max(n4, -_K_MAX_VEL_2), _K_MAX_VEL_2)
    # -cos(t1) - cos(t2 + t1) > 1.0; for |t1| < 1.5, cos(t1) > 0.07 and cos(.) >= -1, so the
    # rounded difference stays below 1 and the cosines are not needed.
    if abs(n1) < _K_NO_GOAL_T1:
        done = False
    else:
        done = -math.cos(n1) - math.cos(n2 + n1) > 1.0
    return n1, n2, n3, n4, done, True


@njit(cache=True, nogil=True)
def acrobot_torque(a: int) -> float:
    """The torque of action ``a`` (NaN for an action not in ``range(3)``)."""
    if a == 0:
        return _K_T_LOW
    if a == 1:
        return _K_T_MID
    if a == 2:
        return _K_T_HIGH
    return math.nan


@njit(cache=True, nogil=True)
def acrobot_step_kernel(
    states: np.ndarray, actions: np.ndarray, two: float, out: np.ndarray, terminated: np.ndarray
) -> int:
    """Acrobot-v1 steps of ``states (B, 4)`` by ``actions (B,)`` into ``out`` and
    ``terminated``; ``two`` must be 2.0 (see ``acrobot_step_kernel``). Returns -1, or the first row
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


def _compiled_step(states: FloatArray, actions: IntArray) -> tuple[FloatArray, np.ndarray]:
    """The compiled step with the reference checks' errors (see :func:`acrobot_step`)."""
    arr, acts = prepare_kernel_input(states, actions, 4, "acrobot")
    out = np.empty((arr.shape[0], 4))
    terminated = np.empty(arr.shape[0], dtype=np.bool_)
    bad = acrobot_step_kernel(arr, acts, 2.0, out, terminated)
    if bad >= 0:  # the reference checks name the problem
        check_states(arr, 4, "acrobot")
        check_actions(np.asarray(actions), arr.shape[0], 3, "acrobot")
        acrobot_step(arr[bad : bad + 1], acts[bad : bad + 1], backend="numpy")
        raise AssertionError(f"acrobot: the kernel refused row {bad} that the checks accept")
    return out, terminated


@dataclass(frozen=True, eq=False)
class Acrobot:
    """Gymnasium's ``Acrobot-v1`` as pure batched dynamics (no torque noise, "book" dynamics).

    **Internal state**: ``(theta1, theta2, dtheta1, dtheta2)``; angles in ``[-pi, pi]`` (theta2
    relative to link 1), velocities in ``[-4 pi, 4 pi] x [-9 pi, 9 pi]`` rad/s. Gymnasium's
    observation is ``(cos t1, sin t1, cos t2, sin t2, dtheta1, dtheta2)``
    (:meth:`state_to_obs`, :meth:`obs_to_state`).

    **Actions**: torque -1, 0, +1 N m on the joint between the links (actions 0, 1, 2).

    **Dynamics**: one RK4 step of the "book" equations over ``DT = 0.2`` s, with Gymnasium's
    arithmetic in its order; then both angles wrapped into ``[-pi, pi]`` by repeated +-2 pi (an
    angle can move by more than 2 pi in one step) and the velocities clipped to their bounds.
    Next states equal Gymnasium's bit for bit, including its squares of numpy scalars, which go
    through libm's ``pow`` (see :func:`gym_square`).

    **Reward**: -1 per step, 0 on the step that reaches the goal.

    **Episode end**: terminated when ``-cos(t1) - cos(t1 + t2) > 1`` (the tip above the bar);
    Gymnasium's ``TimeLimit`` truncates after 500 steps (``max_episode_steps``).

    **Start**: ``U[-0.1, 0.1]^4`` rounded to float32, as Gymnasium's ``reset`` does.
    """

    name: str = "acrobot"
    gym_id: str | None = "Acrobot-v1"
    state_dim: int = 4
    n_actions: int = 3
    state_low: FloatArray = field(
        default_factory=lambda: np.array([-pi, -pi, -MAX_VEL_1, -MAX_VEL_2])
    )
    state_high: FloatArray = field(default_factory=lambda: np.array([pi, pi, MAX_VEL_1, MAX_VEL_2]))
    max_episode_steps: int | None = MAX_EPISODE_STEPS
    deterministic: bool = True
    #: ``"numba"`` or ``"numpy"`` step (see :func:`acrobot_step`); None: ``$IRLKIT_KERNELS``.
    backend: str | None = None

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        """Advance every state by its action (``rng`` is ignored: there is no torque noise)."""
        if resolve_backend(self.backend) == "numba":  # the kernel checks its input itself
            next_states, terminated, reward = acrobot_step(states, actions, "numba")
            return StepResult(next_states, terminated, reward)
        states = check_states(states, self.state_dim, self.name)
        actions = check_actions(actions, states.shape[0], self.n_actions, self.name)
        next_states, terminated, reward = acrobot_step(states, actions, "numpy")
        return StepResult(next_states, terminated, reward)

    def reset(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, 4)`` start states, ``U[-0.1, 0.1]^4`` rounded to float32 like Gymnasium's.

        With ``rng = numpy.random.default_rng(seed)`` and ``n = 1`` this is exactly the state of
        Gymnasium's ``reset(seed=seed)``.
        """
        if n < 0:
            raise ValueError(f"n must be >= 0; got {n}")
        draw = rng.uniform(-START_HALF_WIDTH, START_HALF_WIDTH, size=(n, 4))
        return draw.astype(np.float32).astype(np.float64)

    def is_terminal(self, states: FloatArray) -> np.ndarray:
        """``(B,)`` True where ``-cos(theta1) - cos(theta2 + theta1) > 1`` (tip above the bar)."""
        states = check_states(states, self.state_dim, self.name)
        t1, t2 = states[:, 0], states[:, 1]
        return np.asarray(-np.cos(t1) - np.cos(t2 + t1) > 1.0)

    def obs_to_state(self, obs: FloatArray) -> FloatArray:
        """Observations ``(B, 6)`` (cos t1, sin t1, cos t2, sin t2, dt1, dt2) to states ``(B, 4)``.

        Angles come back through ``arctan2(sin, cos)``, so they are as precise as the observation
        (float32 for Gymnasium's).
        """
        obs = check_states(obs, 6, f"{self.name} observation")
        states = np.empty((obs.shape[0], 4))
        states[:, 0] = np.arctan2(obs[:, 1], obs[:, 0])
        states[:, 1] = np.arctan2(obs[:, 3], obs[:, 2])
        states[:, 2:] = obs[:, 4:]
        return states

    def state_to_obs(self, states: FloatArray) -> FloatArray:
        """States ``(B, 4)`` to Gymnasium's 6-D observation (float64; Gymnasium's is float32)."""
        states = check_states(states, self.state_dim, self.name)
        obs = np.empty((states.shape[0], 6))
        obs[:, 0] = np.cos(states[:, 0])
        obs[:, 1] = np.sin(states[:, 0])
        obs[:, 2] = np.cos(states[:, 1])
        obs[:, 3] = np.sin(states[:, 1])
        obs[:, 4:] = states[:, 2:]
        return obs
