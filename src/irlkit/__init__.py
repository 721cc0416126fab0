"""irlkit: inverse reinforcement learning toolkit.

Ng & Russell's linear-programming IRL (finite-state, sampled-state, trajectory-based), maximum
(causal) entropy IRL, batched simulators identical to Gymnasium's, value-basis estimation, planners
and behaviour-cloned experts.

Everything in :data:`__all__` is importable from here (``from irlkit import SampledLPIRL``) and
loaded on first use, so ``import irlkit`` stays cheap (it imports none of numpy's users). Every
estimator's ``fit`` takes ``(problem, expert, features)``: a :class:`FiniteMDP` or batched env,
the expert as :class:`Demonstrations` or a policy, and the reward basis.
"""

from __future__ import annotations

TYPE_CHECKING = False  # typing itself is not imported at run time: it would double import time
if TYPE_CHECKING:
    from typing import Any

__version__ = "0.1.0"

#: Where each public name lives (loaded on first attribute access).
_PUBLIC: dict[str, str] = {
    # estimators
    "FiniteLPIRL": "irlkit.irl.lp_finite",
    "SampledLPIRL": "irlkit.irl.lp_sampled",
    "TrajectoryLPIRL": "irlkit.irl.lp_trajectories",
    "MaxEntIRL": "irlkit.irl.maxent",
    "MaxCausalEntIRL": "irlkit.irl.maxent",
    # problems
    "FiniteMDP": "irlkit.mdp",
    "value_iteration": "irlkit.mdp",
    "make": "irlkit.envs",
    "from_gymnasium": "irlkit.envs",
    "run_episodes": "irlkit.envs",
    # reward bases and rewards
    "StepGrid": "irlkit.features",
    "GaussianGrid": "irlkit.features",
    "TileCoding": "irlkit.features",
    "FourierBasis": "irlkit.features",
    "Tabular": "irlkit.features",
    "Concat": "irlkit.features",
    "LinearReward": "irlkit.rewards",
    "task_state_reward": "irlkit.rewards",
    # demonstrations
    "Demonstrations": "irlkit.data",
    "Trajectory": "irlkit.data",
    "load_demonstrations": "irlkit.data",
    "save_demonstrations": "irlkit.data",
    "load_imitation": "irlkit.data",
    # experts
    "planner_expert": "irlkit.experts",
    "rollout_expert": "irlkit.experts",
    "builtin_expert": "irlkit.experts",
    "ClonedPolicy": "irlkit.cloning",
    # planning and judging a reward
    "GridModel": "irlkit.planning",
    "plan": "irlkit.planning",
    "behaviour": "irlkit.evaluation",
    "random_basis_rewards": "irlkit.evaluation",
    "policy_agreement": "irlkit.metrics",
    "expected_value_difference": "irlkit.metrics",
    "epic_distance": "irlkit.metrics",
    "pearson": "irlkit.metrics",
    "spearman": "irlkit.metrics",
}

__all__ = ["__version__", *sorted(_PUBLIC)]


def __getattr__(name: str) -> Any:
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'irlkit' has no attribute {name!r}")
    # __import__ with a fromlist returns the submodule itself; importlib would cost an import
    value = getattr(__import__(module, fromlist=[name]), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
