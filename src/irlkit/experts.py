"""irlkit's built-in experts: the planner of each task, the Acrobot expert, the rollout expert,
and :func:`builtin_expert`, which builds any of them by name (as ``irlkit evaluate`` and
``irlkit demos generate`` do); and the human-like demonstrator (``--expert human``, below).
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from irlkit import policies
from irlkit.envs import canonical_name, make
from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray, IntArray
from irlkit.improve import ImprovedPolicy, RolloutExpert
from irlkit.planning import PLANNER_DEFAULTS, GridModel, GridPolicy, plan
from irlkit.policies import AcrobotEnergyPolicy
from irlkit.rewards import pays_unit_cost, task_state_reward

__all__ = [
    "EXPERTS",
    "HUMAN_DEFAULTS",
    "HumanLikeParams",
    "HumanLikePolicy",
    "acrobot_expert",
    "builtin_expert",
    "cloned_expert",
    "human_trajectories",
    "planner_expert",
    "rollout_expert",
]

#: Built-in experts by name (``evaluate`` and ``demos generate``).
EXPERTS = ("planner", "rollout", "heuristic")


def _canonical(env_name: str) -> str:
    try:
        return canonical_name(env_name)
    except ValueError:
        return env_name


def planner_expert(
    env_name: str,
    *,
    env: BatchedEnv | None = None,
    seed: int = 0,
    tol: float = 1e-6,
    **overrides: object,
) -> GridPolicy:
    """The planner's policy for the true task reward of ``env_name``.

    ``env_name`` is "mountaincar", "acrobot" or "continuous-grid", or any alias
    :func:`irlkit.envs.canonical_name` accepts (e.g. "irlkit/ContinuousGrid-v0"); the defaults are
    :data:`PLANNER_DEFAULTS` (``grid_shape``, ``low``, ``high``, ``gamma``, ``n_samples`` can be
    overridden by keyword). Any other env is planned when it is given as ``env``: its defaults
    are ``env.planner_defaults`` where it has them (the Gymnasium adapter's presets), else the
    keywords, which must then include ``grid_shape`` (``gamma`` defaults to 0.99). ``env``
    defaults to ``irlkit.envs.make(env_name)``; ``seed`` drives the successor samples of a
    stochastic env. Nothing is cached, on disk or in memory.
    """
    key = _canonical(env_name)
    if env is None:
        try:
            env = make(key)
        except ValueError:
            raise ValueError(
                f"unknown environment {env_name!r} for the planner; known: "
                f"{sorted(PLANNER_DEFAULTS)}, or pass env= (any BatchedEnv) with grid_shape="
            ) from None
    defaults: dict[str, object] = dict(PLANNER_DEFAULTS.get(key, {}))
    if not defaults:
        defaults = {"gamma": 0.99, **dict(getattr(env, "planner_defaults", None) or {})}
    cfg: dict[str, object] = {**defaults, **overrides}
    unknown = set(cfg) - {"grid_shape", "low", "high", "gamma", "n_samples"}
    if unknown:
        raise ValueError(f"unknown planner settings {sorted(unknown)}")
    if "grid_shape" not in cfg:
        raise ValueError(
            f"no planner defaults for {env_name!r}: pass grid_shape= (nodes per state dimension)"
        )
    model = GridModel.build(
        env,
        cfg["grid_shape"],  # type: ignore[arg-type]
        low=cfg.get("low"),  # type: ignore[arg-type]
        high=cfg.get("high"),  # type: ignore[arg-type]
        n_samples=int(cfg.get("n_samples", 1)),  # type: ignore[call-overload]
        rng=seed,
    )
    return plan(model, "task", gamma=float(cfg["gamma"]), tol=tol).policy  # type: ignore[arg-type]


def acrobot_expert(
    env: BatchedEnv | None = None,
    kind: Literal["planner", "controller", "rollout"] = "planner",
) -> BatchedPolicy:
    """irlkit's Acrobot expert: the planner (21^4 grid, see :data:`PLANNER_DEFAULTS`).

    Measured over 1000 standard starts (seed 0): the planner reaches the goal every time in 78.7
    steps on average; the energy-pumping controller
    :class:`irlkit.policies.AcrobotEnergyPolicy` in 85.6 (rule ``"dtheta1"``) or 89.9 (rule
    ``"dtheta2"``), also every time. So the planner is the default; it takes a few seconds to
    build and plan. ``kind="controller"`` returns the ``"dtheta1"`` controller instead, and
    ``kind="rollout"`` the planner improved by exact rollouts (:func:`rollout_expert`).
    """
    if kind == "controller":
        return AcrobotEnergyPolicy("dtheta1")
    if kind == "rollout":
        if env is None:
            env = make("acrobot")
        return rollout_expert(env, planner_expert("acrobot", env=env))
    if kind != "planner":
        raise ValueError(f"kind must be 'planner', 'controller' or 'rollout'; got {kind!r}")
    return planner_expert("acrobot", env=env)


def rollout_expert(
    env: BatchedEnv,
    base: BatchedPolicy,
    *,
    gamma: float = 0.99,
    horizon: int | None = 500,
) -> BatchedPolicy:
    """The rollout algorithm (Bertsekas): ``base`` improved by one step of exact lookahead.

    At each state it takes the action whose successor has the highest task value under
    ``base``, found by running ``base`` from every successor. Deterministic and batched.

    For a task that pays -1 per step until termination (MountainCar, Acrobot) with a
    deterministic env and ``base``, that is the action after which ``base`` finishes soonest,
    and it is a :class:`RolloutExpert`, which races the successors' rollouts and stops each
    state's race when its first rollout ends. Otherwise (sampled successors, or an env that pays
    its own reward, ``env.state_reward``, such as the Gymnasium adapter's) it is an
    :class:`irlkit.improve.ImprovedPolicy` under
    :func:`irlkit.rewards.task_state_reward`, which values every successor in full. Both
    choose the same actions where both apply.

    Why it exists: IRL's constraints ask that the expert's action be best under its own values.
    On Acrobot the 21^4 planner (78.7 steps) and its clones pass that test under the task's own
    reward in about half of their on-policy states; the rollout expert of that planner
    (about 65 steps) passes it in 92-94% (see ``irlkit run acrobot``'s
    ``expert_true_reward_satisfaction``).
    """
    unit = pays_unit_cost(env)
    if unit and env.deterministic and bool(getattr(base, "deterministic", True)):
        return RolloutExpert(env, base, gamma=gamma, horizon=horizon)
    return ImprovedPolicy(
        env,
        base,
        task_state_reward(env),
        gamma=gamma,
        horizon=horizon,
        bound=1.0 if unit else None,
    )


def builtin_expert(expert: str, env: BatchedEnv) -> BatchedPolicy:
    """The built-in expert ``"planner"``, ``"rollout"`` or ``"heuristic"`` for ``env``.

    ``planner`` is :func:`planner_expert` (for Acrobot, the chosen expert
    :func:`acrobot_expert`); ``heuristic`` is the energy-pumping controller of
    MountainCar (push along the velocity) or Acrobot (the ``"dtheta1"`` rule, which reaches the
    goal from every start), none for the continuous grid. ``rollout`` is the planner improved
    by one step of exact lookahead (:func:`rollout_expert`; MountainCar and
    Acrobot, about three planner episodes per decision).
    """
    if expert == "planner":
        if env.name == "acrobot":
            return acrobot_expert(env)
        return planner_expert(env.name, env=env)
    if expert == "rollout":
        if env.name not in ("mountaincar", "acrobot"):
            raise ValueError(f"no rollout expert for {env.name!r}; use 'planner'")
        return rollout_expert(env, builtin_expert("planner", env))
    if expert == "heuristic":
        if env.name == "mountaincar":
            return policies.MountainCarEnergyPolicy()
        if env.name == "acrobot":
            return policies.AcrobotEnergyPolicy("dtheta1")
        raise ValueError(f"no heuristic expert for {env.name!r}; use 'planner'")
    raise ValueError(f"unknown expert {expert!r}; choose one of {EXPERTS}")


# --------------------------------------------------------------------------------------------
# The human-like demonstrator
# --------------------------------------------------------------------------------------------
#
# A synthetic demonstrator that plays MountainCar and Acrobot the way a person at a keyboard does.
#
# The strategy is the simple one a person finds after a few tries: on MountainCar, push in the
# direction the car is moving; on Acrobot, torque the lower link in the direction it swings
# (``sign(dtheta2)``). It is played the way a keyboard is played:
#
# - **held decisions**: a key, once chosen, is held for a number of frames drawn uniformly from
#   ``hold`` (inclusive; a person holds keys, they do not re-decide every 1/30 s);
# - **reaction delay**: every decision is made from the state ``delay`` frames ago (the first
#   frames of an episode see the start state);
# - **slips**: with probability ``slip`` a decision is "no key" (action 1) instead of the strategy's
#   key, held like any other decision.
#
# The defaults are given in frames of the env's render speed (Gymnasium's ``render_fps``:
# MountainCar 30, Acrobot 15): MountainCar holds 4-10 frames (0.13-0.33 s), reacts 4 frames late
# (0.13 s), slips on 5% of decisions; Acrobot holds 2-4 frames (0.13-0.27 s), reacts 2 frames late
# (0.13 s), slips on 5% of decisions. (A person anticipates a swing they have seen many times, so
# the effective delay is shorter than a reaction time to a surprise. With Acrobot's 3-frame delay
# and 10% slips, only 63% of 500 episodes reach the goal in 500 steps.) Every parameter and the
# seed go into the demonstrations' metadata (:meth:`HumanLikePolicy.metadata`). Every random draw
# comes from a Generator seeded by ``seed``.
#
# The policy is stateful: it assumes it is called once per time step with the same batch of
# episodes (as :func:`irlkit.cloning.expert_trajectories` does), and :meth:`reset` starts a new
# batch. :func:`human_trajectories` does both.

#: The no-key action of both tasks (MountainCar: no push; Acrobot: zero torque).
NO_KEY = 1


@dataclass(frozen=True)
class HumanLikeParams:
    """How the demonstrator plays (see the comment above).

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


#: The defaults per task (the comment above).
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
    """The keyboard player described in the comment above, batched over episodes.

    Args:
        env_name: ``"mountaincar"`` or ``"acrobot"``.
        params: how it plays; default :data:`HUMAN_DEFAULTS` for the task.
        seed: seeds the hold lengths and the slips.
        strategy: the key it means to press at a (delayed) batch of states, ``(B, n) -> (B,)``;
            default :func:`strategy_keys` of the task (push with the motion, torque along the
            swing). A planner's policy here steers it by that planner's reward.
        strategy_name: how the metadata names ``strategy`` (default: the task's name, as
            :func:`strategy_keys` is named by it).
    """

    deterministic = False

    def __init__(
        self,
        env_name: str,
        params: HumanLikeParams | None = None,
        seed: int = 0,
        strategy: BatchedPolicy | None = None,
        strategy_name: str | None = None,
    ) -> None:
        if env_name not in HUMAN_DEFAULTS:
            raise ValueError(
                f"no human-like demonstrator for {env_name!r}; choose one of "
                f"{', '.join(HUMAN_DEFAULTS)}"
            )
        if strategy is not None and not callable(strategy):
            raise ValueError(f"strategy must be a batched policy (callable); got {strategy!r}")
        self.env_name = env_name
        self.params = HUMAN_DEFAULTS[env_name] if params is None else params
        self.seed = int(seed)
        self.strategy = strategy
        if strategy_name is None:
            strategy_name = env_name if strategy is None else type(strategy).__name__
        self.strategy_name = strategy_name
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
        return {
            "demonstrator": "human-like",
            "strategy": self.strategy_name,
            **p,
            "seed": self.seed,
        }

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
            if self.strategy is None:
                keys = strategy_keys(self.env_name, seen[decide])
            else:
                keys = np.asarray(self.strategy(seen[decide]), dtype=np.int64)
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
    strategy: BatchedPolicy | None = None,
    strategy_name: str | None = None,
) -> tuple[list[Any], dict[str, Any]]:
    """``n_episodes`` of the human-like demonstrator on ``env`` and their metadata.

    The start states come from ``seed``; the demonstrator's own draws from ``seed + 1``.
    ``strategy`` and ``strategy_name`` go to :class:`HumanLikePolicy` (default: the task's own
    strategy). The rewards recorded are the env's; :func:`irlkit.tasks.demonstrate` records a
    task's true reward instead.
    """
    from irlkit.cloning import expert_trajectories

    policy = HumanLikePolicy(
        env.name, params, seed=seed + 1, strategy=strategy, strategy_name=strategy_name
    )
    trajs = expert_trajectories(env, policy, n_episodes, rng=seed, max_steps=max_steps)
    return trajs, policy.metadata()


def cloned_expert(
    env: BatchedEnv,
    teacher: BatchedPolicy | None,
    *,
    demos: str | None,
    n_episodes: int,
    rng: np.random.Generator,
    hidden: tuple[int, ...] = (64, 64),
    teacher_name: str = "planner",
) -> tuple[BatchedPolicy, dict[str, Any], list[Any]]:
    """A behaviour-cloned expert: from a user's demonstrations (``demos``), else from
    ``n_episodes`` synthetic episodes of ``teacher``. Returns the policy, a description, and the
    trajectories it was cloned from."""
    from irlkit.cloning import ClonedPolicy, expert_trajectories, trajectory_arrays

    if demos is not None:
        from irlkit.data import load_demonstrations

        loaded = load_demonstrations(demos)
        if loaded.env_id is not None and env.gym_id is not None and loaded.env_id != env.gym_id:
            raise ValueError(f"{demos} holds {loaded.env_id} demonstrations, not {env.gym_id}")
        from irlkit.envs.gymnasium_adapter import with_action_indices

        trajectories = with_action_indices(env, loaded.trajectories)
        source = f"demonstrations from {demos}"
    else:
        if teacher is None:
            raise ValueError("no demonstrations and no teacher to make synthetic ones")
        trajectories = expert_trajectories(env, teacher, n_episodes, rng=rng)
        source = f"{n_episodes} synthetic {teacher_name} episodes"
    obs, acts = trajectory_arrays(trajectories)
    cloned = ClonedPolicy(hidden, seed=int(rng.integers(2**31))).fit(obs, acts)
    info = {
        "expert": "cloned",
        "expert_source": source,
        "clone_test_accuracy": float(cloned.test_accuracy_),
        "n_demo_steps": int(obs.shape[0]),
    }
    return cloned.as_policy(env), info, trajectories
