"""Fuzz tests of the activity readers (a fixed budget, derandomised): only documented errors.

The targets are in tests/activity_fuzz.py; scripts/fuzz_activity_readers.py runs them longer.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from activity_fuzz import DOCUMENTED, TARGETS  # type: ignore[import-not-found]


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_reader_raises_only_documented_errors(name: str) -> None:
    target, strategies = TARGETS[name]

    @settings(
        max_examples=60,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(st.tuples(*strategies))
    def run(args: tuple[object, ...]) -> None:
        try:
            target(*args)
        except DOCUMENTED:
            pass

    run()
