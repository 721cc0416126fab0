"""The compiled (numba) Acrobot-v1 step and the constants it shares with the numpy reference.

The physical constants and the coefficients of Gymnasium's ``_dsdt`` live here, beside the
kernels that use them; :mod:`irlkit.envs.acrobot` (the batched env and its numpy reference
step) imports them from here and re-exports the public ones.
"""

from __future__ import annotations

import math
from math import pi

import numpy as np
from numba import njit

from irlkit._arrays import FloatArray
from irlkit.envs._threads import finish_slice, take_slice

__all__ = [
    "AVAIL_TORQUE",
    "DT",
    "GRAVITY",
    "LINK_COM_POS_1",
    "LINK_COM_POS_2",
    "LINK_LENGTH_1",
    "LINK_MASS_1",
    "LINK_MASS_2",
    "LINK_MOI",
    "MAX_EPISODE_STEPS",
    "MAX_VEL_1",
    "MAX_VEL_2",
    "START_HALF_WIDTH",
    "WRAP_LIMIT",
    "acrobot_row",
    "acrobot_step_kernel",
    "acrobot_step_slices",
    "acrobot_terminal",
    "acrobot_torque",
    "gym_square",
]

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

#: The largest ``|angle|`` [rad] a step may produce before wrapping. Gymnasium's ``wrap``
#: subtracts 2 pi until the angle is in ``[-pi, pi]``, however far out it is; the same loop here
#: takes up to 160,000 rounds at this limit. States in Gymnasium's box move an angle by at most
#: about 8 pi in one step, twice its speeds by about 400 pi and |dtheta2| = 100 by about
#: 1,000 pi; only states far outside every box Gymnasium uses go past it, and those are refused
#: (a ValueError naming the row; :func:`irlkit.envs.acrobot.acrobot_step`).
WRAP_LIMIT = 1e6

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
#
# The helpers are inlined into their callers by numba (``inline="always"``: the four stages of a
# step then compile as one function, about 10% faster than four calls of ``_dsdt``), and
# ``error_model="numpy"`` drops the divide-by-zero checks of Python's model, which cannot fire:
# ``d1 = 3.5 + cos(theta2) >= 2.5`` and ``m2 lc2^2 + I2 - d2^2 / d1 >= 1.25 - 1.75^2 / 4.5 > 0.5``
# (a NaN stage, from an overflowing state, divides to NaN in both models). Together about 12%
# faster on one core; the arithmetic, and so every bit, is unchanged.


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
_K_WRAP_LIMIT = float(WRAP_LIMIT)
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
#: Where ``|x| <= _K_COS_POSITIVE`` or ``_K_COS_POSITIVE_BEYOND <= |x| <= 2 pi + pi / 2``,
#: ``cos(x) > 0`` (at least about 8e-4, far beyond the C library's error of an ULP): the tip
#: cannot be above the bar there (see :func:`acrobot_terminal`).
_K_COS_POSITIVE = 1.57
_K_COS_POSITIVE_BEYOND = 3 * math.pi / 2 + 0.001
if not (
    math.cos(_K_COS_POSITIVE) > 5e-4 and math.cos(_K_COS_POSITIVE_BEYOND) > 5e-4
):  # pragma: no cover - fixed constants
    raise AssertionError("the no-goal bounds must keep cos clear of 0")


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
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


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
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


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _wrap_scalar(x: float) -> float:
    """Gymnasium's ``wrap(x, -pi, pi)``."""
    while x > _K_PI:
        x = x - _K_TWO_PI
    while x < -_K_PI:
        x = x + _K_TWO_PI
    return x


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def acrobot_row(
    t1: float, t2: float, w1: float, w2: float, torque: float, two: float
) -> tuple[float, float, float, float, bool, bool]:
    """One Acrobot-v1 step of one state: ``(theta1, theta2, dtheta1, dtheta2, terminated, ok)``;
    ``ok`` is False when an angle lands past ``WRAP_LIMIT`` or is not finite (the rest is then
    meaningless)."""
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
    return n1, n2, n3, n4, acrobot_terminal(n1, n2), True


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def acrobot_terminal(t1: float, t2: float) -> bool:
    """Gymnasium's ``-cos(t1) - cos(t2 + t1) > 1.0`` for wrapped angles (``|t1|, |t2| <= pi``),
    skipping the cosines where the answer is known to be False.

    Both cosines lie in ``[-1, 1]``. If either is ``>= 0``, the exact difference is at most
    ``0 + 1 = 1``, so its rounding (monotonic, and 1 is a double) is at most 1, not above it.
    ``cos(t1) > 0`` for ``|t1| <= _K_COS_POSITIVE``; ``cos(t2 + t1) > 0`` when the rounded sum
    (the argument Gymnasium passes) is within ``_K_COS_POSITIVE`` of 0 or at least
    ``_K_COS_POSITIVE_BEYOND`` from it (it is at most 2 pi). Elsewhere (about a quarter of
    uniform angles) both cosines are computed as Gymnasium computes them.
    """
    if abs(t1) <= _K_COS_POSITIVE:
        return False
    x = t2 + t1
    if abs(x) <= _K_COS_POSITIVE or abs(x) >= _K_COS_POSITIVE_BEYOND:
        return False
    return -math.cos(t1) - math.cos(x) > 1.0


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def acrobot_torque(a: int) -> float:
    """The torque of action ``a`` (NaN for an action not in ``range(3)``)."""
    if a == 0:
        return _K_T_LOW
    if a == 1:
        return _K_T_MID
    if a == 2:
        return _K_T_HIGH
    return math.nan


@njit(cache=True, nogil=True, error_model="numpy")
def acrobot_step_kernel(
    states: np.ndarray,
    actions: np.ndarray,
    two: float,
    out: np.ndarray,
    terminated: np.ndarray,
    reward: np.ndarray,
) -> int:
    """Acrobot-v1 steps of ``states (B, 4)`` by ``actions (B,)`` into ``out``, ``terminated``
    and ``reward`` (0 on the terminating step, else -1); ``two`` must be 2.0 (see the comment
    above). Returns -1, or the first row
    with a non-finite state, an action not in ``range(3)`` or an angle past ``WRAP_LIMIT`` after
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
        reward[i] = 0.0 if done else -1.0
    return -1


@njit(cache=True, nogil=True, error_model="numpy")
def acrobot_step_slices(
    states: np.ndarray,
    actions: np.ndarray,
    two: float,
    out: np.ndarray,
    terminated: np.ndarray,
    reward: np.ndarray,
    table: np.ndarray,
    counter: np.ndarray,
    results: np.ndarray,
) -> None:
    """:func:`acrobot_step_kernel` on the slices ``table[k]`` that this thread takes, until none
    is left (see :func:`irlkit.envs._threads.run_counted_slices`)."""
    while True:
        k = take_slice(counter)
        if k >= table.shape[0]:
            return
        lo, hi = table[k, 0], table[k, 1]
        results[k] = acrobot_step_kernel(
            states[lo:hi], actions[lo:hi], two, out[lo:hi], terminated[lo:hi], reward[lo:hi]
        )
        finish_slice(counter)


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
