"""The example of a user's own task in irlkit.tasks' docstring runs as a doctest."""

from __future__ import annotations

import doctest

import irlkit.tasks


def test_the_own_task_example_runs() -> None:
    result = doctest.testmod(irlkit.tasks, optionflags=doctest.ELLIPSIS, verbose=False)
    assert result.attempted >= 10
    assert result.failed == 0
