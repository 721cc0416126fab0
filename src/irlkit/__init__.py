"""irlkit: inverse reinforcement learning toolkit.

Ng & Russell's linear-programming IRL (finite-state, sampled-state, trajectory-based), maximum
(causal) entropy IRL, batched simulators identical to Gymnasium's, value-basis estimation, planners
and behaviour-cloned experts.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
