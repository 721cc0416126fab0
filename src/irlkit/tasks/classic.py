"""seals' fixed-horizon CartPole and a fixed-horizon Acrobot swing-up, as tasks.

- ``seals-cartpole``: seals' ``seals/CartPole-v0`` (:class:`~irlkit.envs.FixedHorizonCartPole`):
  reward 1 while upright, no termination, 500 steps. seals pays the reward of the state a step
  *enters*; a task pays the state occupied (:mod:`irlkit.tasks.base`), so a task's return is
  seals' with the first state's reward in place of the last one's. Its changed dynamics: a pole
  four times as long (:data:`CHANGED_POLE_LENGTH`).
- ``acrobot-swingup``: Acrobot without termination (:class:`~irlkit.tasks.wrappers.Unterminated`)
  for 200 steps, paid the tip's height above its lowest point, ``2 - cos(t1) - cos(t1 + t2)``
  in ``[0, 4]``, taken at the centre of the 12x12 cell of ``(t1, t2)`` the state is in: the
  reward is in the step basis ``irlkit run --demos`` fits on Acrobot. With no episode end to
  reach, the constant reward's policy is the planner's tie rule (the lowest action, torque -1,
  everywhere), which hangs the arm: it earns 14.7 against the optimum's 344.8 (4%;
  ``scripts/task_separation.py``). Its changed dynamics: both links half as heavy
  (:data:`CHANGED_LINK_MASSES`).
"""

from __future__ import annotations

import numpy as np

from irlkit.envs import Acrobot, FixedHorizonCartPole
from irlkit.envs.cartpole import THETA_THRESHOLD, X_THRESHOLD
from irlkit.features import StepGrid
from irlkit.planning.spec import PlannerSpec
from irlkit.rewards import LinearReward
from irlkit.tasks.base import ContinuousTask
from irlkit.tasks.wrappers import Unterminated

__all__ = [
    "CHANGED_LINK_MASSES",
    "CHANGED_POLE_LENGTH",
    "acrobot_cells",
    "acrobot_swingup",
    "seals_cartpole",
    "swingup_reward",
]

#: seals' CartPole's changed dynamics: a pole four times as long (half length 2.0 m, not
#: 0.5 m). Measured (500 starts, three clones of the planner's 20 episodes): the truth
#: re-planned there returns 459.4, the constant null 17.7, the clones 19.5 (they balance the
#: original pole for all 500 steps and lose 96% there). A pole twice as long (the first
#: variant), a half length of 0.1 or 0.2 m, a pole of 0.5 kg or of 1 kg at 0.25 m do not test a
#: reward over a policy: the clones lose at most 3% there, the re-planned truth returns 500.
CHANGED_POLE_LENGTH = 2.0
#: The swing-up's changed dynamics: both links half as heavy (0.5 kg, not 1 kg). Measured (500
#: starts, three clones of the planner's 20 episodes): the truth re-planned there returns
#: 416.6, the constant null 34.5 (92% less), the clones 344.6, 17% below the re-planned truth
#: (each of the three 14-22%): a reward re-planned there can beat the clone. A lower link 50%
#: heavier (the first variant) leaves the clones within 2% of the re-planned truth; heavier
#: links (the upper or the lower one at 2 kg, both at 2 kg, the lower at 3 kg) within 4-8%;
#: the upper link alone at 0.5 kg within 8%; the lower one alone at 0.5 kg 12% below, at 0.25 kg
#: 26% below but with the constant null only 35% below the optimum (the light arm swings up by
#: itself).
CHANGED_LINK_MASSES = (0.5, 0.5)


def _cartpole_cells() -> StepGrid:
    """Step bases over ``(x, theta)``: cells split at the failure bounds and at 0."""
    return StepGrid.from_edges(
        [
            (-2 * X_THRESHOLD, -X_THRESHOLD, 0.0, X_THRESHOLD, 2 * X_THRESHOLD),
            (-np.pi, -THETA_THRESHOLD, 0.0, THETA_THRESHOLD, np.pi),
        ],
        dims=(0, 2),
    )


def seals_cartpole() -> ContinuousTask:
    """seals' ``CartPole-v0``: reward 1 while ``|x| < 2.4`` and ``|theta| < 12 degrees``, no
    termination, 500 steps; planned on the Gymnasium adapter's CartPole grid (9x9x21x21). The
    basis is 16 step cells over ``(x, theta)`` split at the bounds; the truth is in it except on
    the cells' edges (seals' bounds are strict) and beyond ``|x| = 4.8``, so it is not counted
    as in the basis."""
    env = FixedHorizonCartPole()
    return ContinuousTask(
        name="seals-cartpole",
        env=env,
        true_reward=FixedHorizonCartPole.upright,
        features=_cartpole_cells(),
        planner=PlannerSpec(grid_shape=(9, 9, 21, 21), gamma=0.99),
        horizon=500,
        fixed_horizon=True,
        changed_env=FixedHorizonCartPole(length=CHANGED_POLE_LENGTH),
        truth_in_basis=False,
        description="seals/CartPole-v0: reward 1 while upright, no termination, 500 steps",
    )


def acrobot_cells() -> StepGrid:
    """The 12x12 step bases over the two angles that ``irlkit run --demos`` fits on Acrobot."""
    return StepGrid.from_bounds((-np.pi, -np.pi), (np.pi, np.pi), 12, dims=(0, 1))


def swingup_reward(features: StepGrid | None = None) -> LinearReward:
    """The tip's height above its lowest point, ``2 - cos(t1) - cos(t1 + t2)``, at the centre of
    each cell of ``features`` (default :func:`acrobot_cells`), as a reward in that basis.

    With ``phi_k = 0`` in cell ``k`` and -1 outside, ``1[cell k] = phi_k + 1`` and
    ``sum_k phi_k = -(K - 1)`` on the box, so ``sum_k h_k 1[cell k]`` has
    ``alpha_k = h_k - sum_j h_j / (K - 1)``.
    """
    phi = acrobot_cells() if features is None else features
    e1, e2 = (np.asarray(e) for e in phi.edges)
    c1, c2 = np.meshgrid((e1[:-1] + e1[1:]) / 2, (e2[:-1] + e2[1:]) / 2, indexing="ij")
    h = (2.0 - np.cos(c1) - np.cos(c1 + c2)).reshape(-1)
    return LinearReward(phi, h - h.sum() / (h.size - 1))


def acrobot_swingup() -> ContinuousTask:
    """Acrobot without termination for 200 steps, paid the tip's height (see the module)."""
    return ContinuousTask(
        name="acrobot-swingup",
        env=Unterminated(Acrobot()),
        true_reward=swingup_reward(),
        features=acrobot_cells(),
        planner=PlannerSpec(
            grid_shape=(21, 21, 21, 21),
            low=(-np.pi, -np.pi, -8.0, -16.0),
            high=(np.pi, np.pi, 8.0, 16.0),
            gamma=0.99,
        ),
        horizon=200,
        fixed_horizon=True,
        changed_env=Unterminated(
            Acrobot(link_mass_1=CHANGED_LINK_MASSES[0], link_mass_2=CHANGED_LINK_MASSES[1])
        ),
        truth_in_basis=True,
        description="Acrobot, no termination, 200 steps, paid the tip's height per cell",
    )
