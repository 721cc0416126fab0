"""irlkit's built-in experts: the planner of each task, the Acrobot expert, the rollout expert,
and :func:`builtin_expert`, which builds any of them by name (as ``irlkit evaluate`` and
``irlkit demos generate`` do).
"""

from __future__ import annotations

from typing import Literal

from irlkit import policies
from irlkit.envs import canonical_name, make
from irlkit.envs.base import BatchedEnv, BatchedPolicy
from irlkit.improve import ImprovedPolicy, RolloutExpert
from irlkit.planning import PLANNER_DEFAULTS, GridModel, GridPolicy, plan
from irlkit.policies import AcrobotEnergyPolicy
from irlkit.rewards import task_state_reward

__all__ = [
    "EXPERTS",
    "acrobot_expert",
    "builtin_expert",
    "planner_expert",
    "rollout_expert",
]

#: Built-in experts by name (``evaluate`` and ``demos generate``).
EXPERTS = ("planner", "rollout", "heuristic")


def _canonical(env_name: str) -> str:
    try:
        key = canonical_name(env_name)
    except ValueError:
        key = env_name
    if key not in PLANNER_DEFAULTS:
        raise ValueError(
            f"unknown environment {env_name!r} for the planner; known: {sorted(PLANNER_DEFAULTS)}"
        )
    return key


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
    overridden by keyword). ``env`` defaults to ``irlkit.envs.make(env_name)``; ``seed`` drives
    the successor samples of a stochastic env. Nothing is cached, on disk or in memory.
    """
    key = _canonical(env_name)
    if env is None:
        env = make(key)
    cfg: dict[str, object] = {**PLANNER_DEFAULTS[key], **overrides}
    unknown = set(cfg) - {"grid_shape", "low", "high", "gamma", "n_samples"}
    if unknown:
        raise ValueError(f"unknown planner settings {sorted(unknown)}")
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

    For tasks that pay -1 per step until termination (MountainCar, Acrobot). At each state it
    takes the action whose successor has the highest task value under ``base``, found by running
    ``base`` from every successor: the action after which ``base`` finishes soonest, ``base``'s
    own action on ties. Deterministic and batched.

    With a deterministic env and ``base`` it is a :class:`RolloutExpert`, which races the
    successors' rollouts and stops each state's race when its first rollout ends. Otherwise
    (sampled successors) it is an :class:`irlkit.improve.ImprovedPolicy` under the task's
    state reward, which values every successor in full. Both choose the same actions.

    Why it exists: IRL's constraints ask that the expert's action be best under its own values.
    On Acrobot the 21^4 planner (78.7 steps) and its clones pass that test under the task's own
    reward in about half of their on-policy states; the rollout expert of that planner
    (about 65 steps) passes it in 92-94% (see ``irlkit run acrobot``'s
    ``expert_true_reward_satisfaction``).
    """
    if env.deterministic and bool(getattr(base, "deterministic", True)):
        return RolloutExpert(env, base, gamma=gamma, horizon=horizon)

    return ImprovedPolicy(
        env, base, task_state_reward(env), gamma=gamma, horizon=horizon, bound=1.0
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
