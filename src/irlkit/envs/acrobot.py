"""Batched Acrobot-v1: Gymnasium 1.x's "book" dynamics and RK4 step, bit for bit, over a batch."""

from __future__ import annotations

from dataclasses import dataclass, field
from math import pi

import numpy as np

from irlkit._compiled import resolve_backend
from irlkit.envs._acrobot_kernel import (
    _D1_CONST,
    _D1_INNER,
    _D2_CONST,
    _D2_COS,
    _DD2_DEN,
    _DD2_W1SQ,
    _H,
    _H6,
    _HALF_PI,
    _I1,
    _I2,
    _PHI1_COS,
    _PHI1_W2SQ,
    _PHI2,
    _TWO_PI,
    AVAIL_TORQUE,
    DT,
    GRAVITY,
    LINK_COM_POS_1,
    LINK_COM_POS_2,
    LINK_LENGTH_1,
    LINK_MASS_1,
    LINK_MASS_2,
    LINK_MOI,
    MAX_EPISODE_STEPS,
    MAX_VEL_1,
    MAX_VEL_2,
    START_HALF_WIDTH,
    WRAP_LIMIT,
    acrobot_row,
    acrobot_step_kernel,
    acrobot_step_slices,
    acrobot_torque,
    gym_square,
)
from irlkit.envs._acrobot_masses import acrobot_step_masses, changed_backend
from irlkit.envs._threads import keep_freed_memory, run_counted_slices, slice_bounds
from irlkit.envs.base import (
    FloatArray,
    IntArray,
    StepResult,
    check_actions,
    check_states,
    prepare_kernel_input,
)
from irlkit.envs.spec import PlannerSpec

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
    "THREAD_MIN_ROWS",
    "WRAP_LIMIT",
    "Acrobot",
    "acrobot_row",
    "acrobot_step",
    "acrobot_step_columns",
    "acrobot_step_kernel",
    "acrobot_step_masses",
    "acrobot_step_slices",
    "acrobot_torque",
    "gym_square",
]

#: Columns per chunk of the batched step: small enough that the temporaries stay in cache.
_CHUNK = 8192
#: The compiled step splits a batch over threads only from twice this many rows (this many are
#: about 0.5 ms of work on one core, against a few tens of microseconds to hand a slice to a pool
#: thread); smaller batches run in the calling thread alone. Slices shrink along the batch down
#: to a quarter of this (see :func:`irlkit.envs._threads.slice_bounds`).
THREAD_MIN_ROWS = 2048
#: The termination test is first decided in float32; values this close to 1 are redone in float64.
_TERMINAL_MARGIN = 1e-5
_VEL_LOW = np.array([[-MAX_VEL_1], [-MAX_VEL_2]])
_VEL_HIGH = np.array([[MAX_VEL_1], [MAX_VEL_2]])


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


class _FarOut(ValueError):
    """A column whose step produced an angle past ``WRAP_LIMIT`` (see :func:`acrobot_step`)."""

    def __init__(self, column: int, angle: float) -> None:
        super().__init__(column, angle)
        self.column = column
        self.angle = angle


def acrobot_step_columns(y0: FloatArray, torque: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """One Acrobot-v1 step on a ``(4, C)`` column-major batch (Gymnasium's rk4, wrap, bound).

    Args:
        y0: ``(4, C)`` rows theta1, theta2, dtheta1, dtheta2.
        torque: ``(C,)`` torque of each column's action.

    Returns:
        ``(next (4, C), terminated (C,))``.

    Raises:
        _FarOut: naming the first column whose step produced an angle past ``WRAP_LIMIT``.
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
    far = ~(np.abs(k1[:2]) <= WRAP_LIMIT)  # NaN too
    if far.any():
        col = int(np.flatnonzero(far.any(axis=0))[0])
        angle = k1[0, col] if far[0, col] else k1[1, col]
        raise _FarOut(col, float(angle))
    _wrap(k1[0])
    _wrap(k1[1])
    # Gymnasium's bound(x, m, M) = min(max(x, m), M)
    np.maximum(k1[2:], _VEL_LOW, out=k1[2:])
    np.minimum(k1[2:], _VEL_HIGH, out=k1[2:])
    return k1, _terminal(k1[0], k1[1])


def acrobot_step(
    states: FloatArray, actions: IntArray, backend: str | None = None, threads: int | None = None
) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """One step of Acrobot-v1 for a batch.

    Args:
        states: ``(B, 4)`` float64 (theta1, theta2, dtheta1, dtheta2), finite. Like
            Gymnasium's, the step takes any angle and speed, and wraps the angles it produces
            by Gymnasium's own loop of 2 pi steps, however many it takes, up to ``WRAP_LIMIT``
            (1e6 rad, 160,000 rounds; |dtheta2| = 100 reaches about 1,000 pi). A row whose
            step goes past that (a state far outside Gymnasium's box, where its own loop would
            run for hours) is refused: a ``ValueError`` names the first such row, its state and
            the angle, and no result is returned for the batch.
        actions: ``(B,)`` int in {0, 1, 2} (torque -1, 0, +1).
        backend: ``"numba"`` (the compiled kernel) or ``"numpy"`` (the reference below); by
            default ``$IRLKIT_KERNELS``, else numba (:mod:`irlkit._compiled`). Both give the same
            bits.
        threads: the most threads the compiled step may use; by default
            :func:`irlkit._compiled.thread_count` (``$IRLKIT_THREADS``, else the CPUs). A batch
            of at least ``2 * THREAD_MIN_ROWS`` rows is split into contiguous slices that
            shrink along the batch, smaller ones run in the calling thread; the result is the
            same whatever the split.

    Returns:
        ``(next_states (B, 4), terminated (B,), reward (B,))``: reward -1, and 0 on the step that
        terminates (Gymnasium's ``-1.0 if not terminated else 0.0``).
    """
    if resolve_backend(backend) == "numba":
        return _compiled_step(states, actions, threads)
    B = states.shape[0]
    cols = np.ascontiguousarray(states.T)
    torque = np.asarray(AVAIL_TORQUE)[actions]
    out = np.empty((B, 4))
    terminated = np.empty(B, dtype=np.bool_)
    for lo in range(0, B, _CHUNK):
        hi = min(lo + _CHUNK, B)
        try:
            nxt, done = acrobot_step_columns(cols[:, lo:hi], torque[lo:hi])
        except _FarOut as e:
            row = lo + e.column
            raise ValueError(
                f"acrobot: row {row}, the state {states[row].tolist()}, steps to the angle "
                f"{e.angle!r}, too far out to wrap by repeated 2 pi steps (WRAP_LIMIT = "
                f"{WRAP_LIMIT:g} rad): the state is far outside Gymnasium's box"
            ) from None
        out[lo:hi] = nxt.T
        terminated[lo:hi] = done
    reward = np.where(terminated, 0.0, -1.0)
    return out, terminated, reward


def _compiled_step(
    states: FloatArray, actions: IntArray, threads: int | None = None
) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """The compiled step over threads, with the reference checks' errors (see
    :func:`acrobot_step`); on an error no result is returned."""
    arr, acts = prepare_kernel_input(states, actions, 4, "acrobot")
    B = arr.shape[0]
    keep_freed_memory()  # the next step reuses these outputs' memory (see envs/_threads.py)
    out = np.empty((B, 4))
    terminated = np.empty(B, dtype=np.bool_)
    reward = np.empty(B)

    def kernel(table: np.ndarray, counter: np.ndarray, results: np.ndarray) -> None:
        acrobot_step_slices(arr, acts, 2.0, out, terminated, reward, table, counter, results)

    bounds = slice_bounds(B, THREAD_MIN_ROWS, threads)
    if len(bounds) == 1:  # a small batch: no slicing, no thread
        bad = int(acrobot_step_kernel(arr, acts, 2.0, out, terminated, reward))
    else:
        bad = run_counted_slices(kernel, bounds, threads)
    if bad >= 0:  # the reference checks name the problem
        check_states(arr, 4, "acrobot")
        check_actions(np.asarray(actions), B, 3, "acrobot")
        acrobot_step(arr, acts, backend="numpy")  # names the first row past WRAP_LIMIT
        raise AssertionError(f"acrobot: the kernel refused row {bad} that the checks accept")
    return out, terminated, reward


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
    #: theta1 and theta2 are angles that wrap from pi to -pi; the velocities are clipped.
    periodic: tuple[bool, ...] = (True, True, False, False)
    #: The grid planner's default: 21^4 nodes, the velocity box narrowed to +-8 and +-16 rad/s
    #: (states beyond are clipped to it), which plans better than the full box at that size.
    planner: PlannerSpec = field(
        default=PlannerSpec((21,) * 4, 0.99, low=(-pi, -pi, -8.0, -16.0), high=(pi, pi, 8.0, 16.0))
    )
    #: ``"numba"`` or ``"numpy"`` step (see :func:`acrobot_step`); None: ``$IRLKIT_KERNELS``.
    backend: str | None = None
    #: The most threads of the compiled step (see :func:`acrobot_step`); None:
    #: :func:`irlkit._compiled.thread_count`.
    threads: int | None = None
    #: Mass of each link, kg (Gymnasium's ``LINK_MASS_1``, ``LINK_MASS_2``). Other masses (the
    #: changed dynamics) step by :func:`acrobot_step_masses`, ``backend`` then ``"numpy"``.
    link_mass_1: float = LINK_MASS_1
    link_mass_2: float = LINK_MASS_2

    def __post_init__(self) -> None:
        masses, gym = (self.link_mass_1, self.link_mass_2), (LINK_MASS_1, LINK_MASS_2)
        object.__setattr__(self, "backend", changed_backend(self.name, masses, gym, self.backend))

    @property
    def default_dynamics(self) -> bool:  # the compiled kernel holds Gymnasium's masses
        return (self.link_mass_1, self.link_mass_2) == (LINK_MASS_1, LINK_MASS_2)

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        """Advance every state by its action (``rng`` is ignored: there is no torque noise)."""
        if not self.default_dynamics:  # checks its input itself
            return StepResult(
                *acrobot_step_masses(states, actions, self.link_mass_1, self.link_mass_2)
            )
        if resolve_backend(self.backend) == "numba":  # the kernel checks its input itself
            return StepResult(*_compiled_step(states, actions, self.threads))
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
