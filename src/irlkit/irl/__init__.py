"""IRL algorithms: Ng & Russell's three LPs (finite, sampled-state, trajectory-based), their
solvers, S0 samplers, maximum (causal) entropy IRL, and the methods that start from
demonstrations as they are (the trajectory LP from demonstrated returns, MCE on the planner's
grid model, the likelihood of eq. 13, and maximum-likelihood IRL on the planner's grid model)."""

from __future__ import annotations

from irlkit.irl.demo_methods import DemoTrajectoryLPIRL, GridMCEIRL
from irlkit.irl.eq13 import SampledLPResult, beta_from_successor_values, solve_sampled_lp
from irlkit.irl.likelihood import GridLikelihoodIRL, LikelihoodIRL
from irlkit.irl.lp_finite import FiniteLPIRL, find_phase_transition, solve_finite_lp
from irlkit.irl.lp_sampled import SOLVERS, SampledLPIRL, solve_eq13
from irlkit.irl.lp_trajectories import TrajectoryLPIRL, solve_trajectory_lp
from irlkit.irl.maxent import MaxCausalEntIRL, MaxEntIRL
from irlkit.irl.sampled_solver import SampledLPCertificate, solve_sampled_structured
from irlkit.irl.samplers import demonstration_states, on_policy_states, uniform_states

__all__ = [
    "SOLVERS",
    "DemoTrajectoryLPIRL",
    "FiniteLPIRL",
    "GridLikelihoodIRL",
    "GridMCEIRL",
    "LikelihoodIRL",
    "MaxCausalEntIRL",
    "MaxEntIRL",
    "SampledLPCertificate",
    "SampledLPIRL",
    "SampledLPResult",
    "TrajectoryLPIRL",
    "beta_from_successor_values",
    "demonstration_states",
    "find_phase_transition",
    "on_policy_states",
    "solve_eq13",
    "solve_finite_lp",
    "solve_sampled_lp",
    "solve_sampled_structured",
    "solve_trajectory_lp",
    "uniform_states",
]
