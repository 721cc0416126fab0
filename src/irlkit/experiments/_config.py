"""The experiment configs' shared parts: the checks, ``quick()``, and the sampled-LP fields.

A config is a frozen dataclass whose docstring's ``Attributes:`` section is also the command
line's help (:func:`irlkit.cli._options.config_command` makes one option per field, in the
fields' order).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Self

__all__ = ["COUNT_FIELDS", "ZERO_ALLOWED", "QuickConfig", "SampledConfig", "check_config"]

#: Count fields of the experiment configs that must be at least 1.
COUNT_FIELDS = (
    "n_states",
    "n_heldout",
    "n_eval",
    "n_improved",
    "n_control",
    "n_demo_episodes",
    "n_cells",
    "n_gaussians",
)


#: Count fields that may be 0: no control starts skips the controls' improved policies.
ZERO_ALLOWED = ("n_control",)


def check_config(config: Any, **choices: tuple[str, ...]) -> None:
    """Validate an experiment config: every count field it has is >= 1 (``n_control`` >= 0),
    and each field named in ``choices`` holds one of its allowed values (``ValueError`` naming
    the field otherwise)."""
    for name in COUNT_FIELDS:
        value = getattr(config, name, None)
        least = 0 if name in ZERO_ALLOWED else 1
        if value is not None and value < least:
            raise ValueError(f"{name} must be >= {least}; got {value}")
    for name, allowed in choices.items():
        value = getattr(config, name)
        if value not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")


@dataclass(frozen=True)
class QuickConfig:
    """A config with a small variant for tests and CI: :meth:`quick` applies :attr:`QUICK`."""

    #: The fields the quick variant changes, and their values.
    QUICK: ClassVar[dict[str, Any]] = {}

    @classmethod
    def quick(cls, **overrides: Any) -> Self:
        """A small variant for tests and CI."""
        return cls(**{**cls.QUICK, **overrides})


@dataclass(frozen=True)
class SampledConfig(QuickConfig):
    """The fields every sampled-LP experiment config (``mountaincar``, ``mountaincar-nr00``,
    ``acrobot``) ends with: the planner's resolution, the start counts of the judged policies,
    the random controls and the seed. Each config's docstring documents them (with its own
    defaults, which it may redeclare), since that docstring is its command line's help.

    A config declares its own fields in a base class listed *after* this one: dataclasses
    collect fields along the reversed method resolution order, so its own fields come first and
    the options keep their order (``class MountainCarConfig(SampledConfig, _MountainCarFields)``).
    """

    planner_grid: int = 150
    n_eval: int = 1000
    n_improved: int = 1000
    n_control: int = 100
    n_random: int = 5
    seed: int = 0
