"""irlkit: inverse reinforcement learning toolkit.

Ng & Russell's linear-programming IRL (finite-state, sampled-state, trajectory-based), maximum
(causal) entropy IRL, batched simulators identical to Gymnasium's, value-basis estimation, planners
and behaviour-cloned experts.

Everything in :data:`__all__` is importable from here (``from irlkit import SampledLPIRL``) and
loaded on first use, so ``import irlkit`` stays cheap (it imports none of numpy's users);
:data:`GROUPS` lists the names by concept. Every estimator's ``fit`` takes ``(problem, expert,
features)``: a :class:`FiniteMDP` or batched env, the expert as :class:`Demonstrations` or a
policy, and the reward basis; it returns the estimator, with the weights in ``alpha_`` and a
:class:`LinearReward` in ``reward_``.
"""

from __future__ import annotations

TYPE_CHECKING = False  # typing itself is not imported at run time: it would double import time
if TYPE_CHECKING:
    from typing import Any

__version__ = "0.1.0"

#: The public names by concept: ``{group: {name: the module it lives in}}``.
GROUPS: dict[str, dict[str, str]] = {
    # estimators: fit(problem, expert, features) -> self, with alpha_ and reward_
    "estimators": {
        "FiniteLPIRL": "irlkit.irl.lp_finite",  # NR00 s. 3, a finite MDP
        "SampledLPIRL": "irlkit.irl.lp_sampled",  # NR00 s. 4, sampled states
        "TrajectoryLPIRL": "irlkit.irl.lp_trajectories",  # NR00 s. 5, sampled trajectories
        "MaxEntIRL": "irlkit.irl.maxent",  # Ziebart 2008, a finite MDP
        "MaxCausalEntIRL": "irlkit.irl.maxent",  # Ziebart 2010, a finite MDP
        "LikelihoodIRL": "irlkit.irl.likelihood",  # the Boltzmann likelihood of eq. 13
        "GridLikelihoodIRL": "irlkit.irl.likelihood",  # the likelihood on the planner's grid
        "GridMCEIRL": "irlkit.irl.demo_methods",  # MCE on the planner's grid model
        "DemoTrajectoryLPIRL": "irlkit.irl.demo_methods",  # NR00 s. 5 from demonstrations
    },
    # problems: finite MDPs, batched simulators, the benchmark's tasks
    "problems": {
        "FiniteMDP": "irlkit.mdp",
        "value_iteration": "irlkit.mdp",
        "make": "irlkit.envs",
        "from_gymnasium": "irlkit.envs",
        "run_episodes": "irlkit.envs",
        "ContinuousTask": "irlkit.tasks",
        "FiniteTask": "irlkit.tasks",
    },
    # reward bases and rewards
    "rewards": {
        "StepGrid": "irlkit.features",
        "GaussianGrid": "irlkit.features",
        "TileCoding": "irlkit.features",
        "FourierBasis": "irlkit.features",
        "Tabular": "irlkit.features",
        "Concat": "irlkit.features",
        "LinearReward": "irlkit.rewards",
        "task_state_reward": "irlkit.rewards",
    },
    # the value basis: every basis function's value under a policy
    "values": {
        "successor_values": "irlkit.values",  # exact rollouts from every successor
        "rollout_values": "irlkit.values",  # exact rollouts from given states
        "GradientMC": "irlkit.values",
        "TD0": "irlkit.values",
        "TDLambda": "irlkit.values",
    },
    # demonstrations
    "demonstrations": {
        "Demonstrations": "irlkit.data",
        "Trajectory": "irlkit.data",
        "load_demonstrations": "irlkit.data",
        "save_demonstrations": "irlkit.data",
        "load_imitation": "irlkit.data",
    },
    # experts
    "experts": {
        "planner_expert": "irlkit.experts",
        "rollout_expert": "irlkit.experts",
        "builtin_expert": "irlkit.experts",
        "ClonedPolicy": "irlkit.cloning",
    },
    # planning a reward
    "planning": {
        "GridModel": "irlkit.planning",
        "PlannerSpec": "irlkit.planning.spec",
        "plan": "irlkit.planning",
    },
    # judging a reward: behaviour on the true task, the random control, the metrics
    "judging": {
        "behaviour": "irlkit.evaluation",
        "centred_random_rewards": "irlkit.evaluation",
        "policy_agreement": "irlkit.metrics",
        "expected_value_difference": "irlkit.metrics",
        "epic_distance": "irlkit.metrics",
        "pearson": "irlkit.metrics",
        "spearman": "irlkit.metrics",
    },
}

#: Where each public name lives (loaded on first attribute access).
_PUBLIC: dict[str, str] = {
    name: module for group in GROUPS.values() for name, module in group.items()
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
