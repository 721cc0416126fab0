"""Feature maps over batched states: step grids, Gaussian RBF grids, tile coding, Fourier, one-hot.

A feature map is a small frozen dataclass. Calling it on ``states (B, n)`` returns ``(B, d)``
float64 features in array operations (never a Python loop over basis functions, so every basis
function's parameters are bound explicitly in arrays: the seed's lambdas-in-a-loop defect, where
every basis came out as the same function, cannot happen here). Each map also has

- ``n_features``: ``d``;
- ``dims``: the state dimensions it reads (column indices of ``states``);
- ``names``: ``d`` short labels for plots;
- ``max_abs``: an upper bound on ``|phi_i(s)|`` over all states (the ``R_max`` of NR00's horizon).

The same maps serve as reward bases (``phi`` in ``R = sum_i alpha_i phi_i``) and as value features
for the learned estimators in :mod:`irlkit.values`. Binary maps (:class:`TileCoding`,
:class:`Tabular`) also expose ``active(states) -> (B, m)`` indices of their nonzero features.
"""

from irlkit.features.base import FeatureMap, check_states, constant_direction
from irlkit.features.codings import Concat, FourierBasis, Tabular, TileCoding
from irlkit.features.grids import GaussianGrid, StepGrid

__all__ = [
    "Concat",
    "FeatureMap",
    "FourierBasis",
    "GaussianGrid",
    "StepGrid",
    "Tabular",
    "TileCoding",
    "check_states",
    "constant_direction",
]
