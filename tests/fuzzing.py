"""Shared hypothesis settings for the readers' fuzz tests: a fixed budget, derandomised.

``derandomize=True`` makes every run draw the same inputs (CI never flakes on a new one); the
longer, random search is ``scripts/fuzz_readers.py``.
"""

from __future__ import annotations

from hypothesis import HealthCheck, settings

settings.register_profile(
    "irlkit-fuzz",
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
FUZZ = settings.get_profile("irlkit-fuzz")
