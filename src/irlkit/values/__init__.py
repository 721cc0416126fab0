"""Value-basis estimation: ``V_i^pi`` for every reward basis ``phi_i`` at once (rollouts, MC, TD).

``V_i^pi`` is the value of policy ``pi`` when the reward is ``phi_i`` alone (NR00 section 4); by
linearity ``V^pi = sum_i alpha_i V_i^pi`` for ``R = sum_i alpha_i phi_i``. Every estimator here is
vector-valued: one pass gives all ``d`` of them, as ``(B, d)`` arrays.

**Convention.** The reward ``phi(s_t)`` is paid for the state occupied at step ``t``::

    V(s_0) = E[ sum_{t=0}^{T-1} gamma^t phi(s_t) ]

where the episode terminates on *entering* ``s_T``: the terminal state itself earns nothing
(Gymnasium pays nothing after termination). MountainCar's -1 on every step, the terminating one
included, is this sum with ``phi = -1`` over its ``T`` steps. A queried state that is itself
terminal has value 0. Time limits are not part of ``V``: a rollout is cut only by the horizon
``H`` (NR00's ``H_eps``, see :func:`horizon_for`), and the learned estimators bootstrap from the
next state when an episode was truncated.

The rollouts (:func:`rollout_values`, :func:`successor_values`) step every live trajectory of a
batch at once with the batched simulator and drop trajectories as they terminate, so the cost
falls as episodes end; a planner's policy on MountainCar or Acrobot with Gaussian or step-grid
bases (and the rollout expert) runs compiled to termination instead, over threads, with the same
sums (:mod:`irlkit._rollout_kernels`). The learned estimators (:class:`GradientMC`, :class:`TD0`,
:class:`TDLambda`) are the textbook online algorithms with linear function approximation, run
over recorded :class:`Transitions`; their updates are sequential, so they
loop over transitions with vector operations over the ``d`` bases (and over the active value
features).
"""

from irlkit.values.learned import TD0, GradientMC, TDLambda, Transitions, collect_transitions
from irlkit.values.rollouts import (
    DEFAULT_MAX_BATCH,
    discounted_feature_sums,
    horizon_for,
    rollout_values,
    successor_values,
)

__all__ = [
    "DEFAULT_MAX_BATCH",
    "TD0",
    "GradientMC",
    "TDLambda",
    "Transitions",
    "collect_transitions",
    "discounted_feature_sums",
    "horizon_for",
    "rollout_values",
    "successor_values",
]
