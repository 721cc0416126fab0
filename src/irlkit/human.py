"""A synthetic demonstrator that plays MountainCar and Acrobot the way a person at a keyboard does.

The strategy is the simple one a person finds after a few tries: on MountainCar, push in the
direction the car is moving; on Acrobot, torque the lower link in the direction it swings
(``sign(dtheta2)``). It is played the way a keyboard is played:

- **held decisions**: a key, once chosen, is held for a number of frames drawn uniformly from
  ``hold`` (inclusive; a person holds keys, they do not re-decide every 1/30 s);
- **reaction delay**: every decision is made from the state ``delay`` frames ago (the first
  frames of an episode see the start state);
- **slips**: with probability ``slip`` a decision is "no key" (action 1) instead of the strategy's
  key, held like any other decision.

The defaults are given in frames of the env's render speed (Gymnasium's ``render_fps``:
MountainCar 30, Acrobot 15): MountainCar holds 4-10 frames (0.13-0.33 s), reacts 4 frames late
(0.13 s), slips on 5% of decisions; Acrobot holds 2-4 frames (0.13-0.27 s), reacts 2 frames late
(0.13 s), slips on 5% of decisions. (A person anticipates a swing they have seen many times, so
the effective delay is shorter than a reaction time to a surprise. With Acrobot's 3-frame delay
and 10% slips, only 63% of 500 episodes reach the goal in 500 steps.) Every parameter and the
seed go into the demonstrations' metadata (:meth:`HumanLikePolicy.metadata`). Every random draw
comes from a Generator seeded by ``seed``.

The policy is stateful: it assumes it is called once per time step with the same batch of
episodes (as :func:`irlkit.cloning.expert_trajectories` does), and :meth:`reset` starts a new
batch. :func:`human_trajectories` does both.
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, FloatArray, IntArray

__all__ = ["HUMAN_DEFAULTS", "HumanLikeParams", "HumanLikePolicy", "human_trajectories"]

#: The no-key action of both tasks (MountainCar: no push; Acrobot: zero torque).
NO_KEY = 1


@dataclass(frozen=True)
class HumanLikeParams:
    """How the demonstrator plays (see the module docstring).

    Attributes:
        hold: ``(low, high)`` frames a decision is held, drawn uniformly (inclusive).
        delay: reaction delay in frames: decisions see the state this many frames old.
        slip: probability that a decision is "no key" instead of the strategy's key.
        fps: the render speed the frames are counted at (for the documentation in seconds).
    """

    hold: tuple[int, int]
    delay: int
    slip: float
    fps: int

    def __post_init__(self) -> None:
        lo, hi = self.hold
        if int(lo) != lo or int(hi) != hi or lo < 1 or hi < lo:
            raise ValueError(
                f"hold must be (low, high) integers with 1 <= low <= high; got {self.hold}"
            )
        if int(self.delay) != self.delay or self.delay < 0:
            raise ValueError(f"delay must be a non-negative integer; got {self.delay}")
        if not 0.0 <= self.slip <= 1.0:
            raise ValueError(f"slip must be in [0, 1]; got {self.slip}")
        if int(self.fps) != self.fps or self.fps < 1:
            raise ValueError(f"fps must be a positive integer; got {self.fps}")


#: The defaults per task (module docstring).
HUMAN_DEFAULTS: dict[str, HumanLikeParams] = {
    "mountaincar": HumanLikeParams(hold=(4, 10), delay=4, slip=0.05, fps=30),
    "acrobot": HumanLikeParams(hold=(2, 4), delay=2, slip=0.05, fps=15),
}


def strategy_keys(env_name: str, states: FloatArray) -> IntArray:
    """The key the simple strategy presses at ``states``: push with the motion (MountainCar,
    ``v >= 0`` pushes right) or torque the lower link along its swing (Acrobot,
    ``dtheta2 > 0`` gives +1)."""
    x = np.asarray(states, dtype=np.float64)
    if env_name == "mountaincar":
        return np.where(x[:, 1] >= 0.0, 2, 0).astype(np.int64)
    if env_name == "acrobot":
        return np.where(x[:, 3] > 0.0, 2, 0).astype(np.int64)
    raise ValueError(f"no human-like strategy for {env_name!r}; use mountaincar or acrobot")


class HumanLikePolicy:
    """The keyboard player of the module docstring, batched over episodes.

    Args:
        env_name: ``"mountaincar"`` or ``"acrobot"``.
        params: how it plays; default :data:`HUMAN_DEFAULTS` for the task.
        seed: seeds the hold lengths and the slips.
    """

    deterministic = False

    def __init__(self, env_name: str, params: HumanLikeParams | None = None, seed: int = 0) -> None:
        if env_name not in HUMAN_DEFAULTS:
            raise ValueError(
                f"no human-like demonstrator for {env_name!r}; choose one of "
                f"{', '.join(HUMAN_DEFAULTS)}"
            )
        self.env_name = env_name
        self.params = HUMAN_DEFAULTS[env_name] if params is None else params
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.reset()

    def reset(self) -> None:
        """Forget the batch in play: the next call starts new episodes."""
        self._history: deque[FloatArray] = deque(maxlen=self.params.delay + 1)
        self._key: IntArray | None = None
        self._left: IntArray | None = None

    def metadata(self) -> dict[str, Any]:
        """Everything that defines the demonstrations, for their metadata."""
        p = asdict(self.params)
        p["hold"] = list(self.params.hold)
        return {"demonstrator": "human-like", "strategy": self.env_name, **p, "seed": self.seed}

    def __call__(self, states: FloatArray) -> IntArray:
        x = np.asarray(states, dtype=np.float64)
        B = x.shape[0]
        if self._key is None or self._key.shape[0] != B:
            self.reset()
            self._key = np.full(B, NO_KEY, dtype=np.int64)
            self._left = np.zeros(B, dtype=np.int64)
        assert self._left is not None
        self._history.append(x.copy())
        seen = self._history[0]  # the state ``delay`` frames ago (or the oldest kept)
        decide = self._left <= 0
        n = int(np.count_nonzero(decide))
        if n:
            keys = strategy_keys(self.env_name, seen[decide])
            slipped = self.rng.random(n) < self.params.slip
            self._key[decide] = np.where(slipped, NO_KEY, keys)
            lo, hi = self.params.hold
            self._left[decide] = self.rng.integers(lo, hi + 1, size=n)
        self._left -= 1
        return self._key.copy()


def human_trajectories(
    env: BatchedEnv,
    n_episodes: int,
    *,
    seed: int = 0,
    params: HumanLikeParams | None = None,
    max_steps: int | None = None,
) -> tuple[list[Any], dict[str, Any]]:
    """``n_episodes`` of the human-like demonstrator on ``env`` and their metadata.

    The start states come from ``seed``; the demonstrator's own draws from ``seed + 1``.
    """
    from irlkit.cloning import expert_trajectories

    policy = HumanLikePolicy(env.name, params, seed=seed + 1)
    trajs = expert_trajectories(env, policy, n_episodes, rng=seed, max_steps=max_steps)
    return trajs, policy.metadata()
