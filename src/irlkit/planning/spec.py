"""The planner's settings for one task (:class:`PlannerSpec`, defined with the envs, which carry
one each as ``env.planner``)."""

from __future__ import annotations

from irlkit.envs.spec import PlannerSpec

__all__ = ["PlannerSpec"]
