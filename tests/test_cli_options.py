"""The run commands' options come from the experiments' config dataclasses (one source)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.cli._options import config_command, field_docs, option_help
from irlkit.experiments.acrobot import AcrobotConfig
from irlkit.experiments.continuous_grid import ContinuousGridConfig
from irlkit.experiments.gridworld import GridworldConfig
from irlkit.experiments.gym import GymConfig
from irlkit.experiments.mountaincar import MountainCarConfig, MountainCarNR00Config

runner = CliRunner()


@dataclass(frozen=True)
class _Toy:
    """A config.

    Attributes:
        n_things: how many things. More words that are not shown.
        rate, other: two fields, one entry,
            continued here.
        flag: a switch.
    """

    n_things: int = 3
    rate: float = 0.5
    other: tuple[int, ...] = (1, 2)
    flag: bool = False

    @classmethod
    def quick(cls, **overrides: Any) -> _Toy:
        return cls(**{"n_things": 1, **overrides})


def test_help_is_the_docstring_entry_and_the_dataclass_default() -> None:
    docs = field_docs(_Toy)
    assert docs["rate"] == docs["other"] == "two fields, one entry, continued here."
    assert option_help(_Toy, "n_things") == "how many things (default 3; --quick: 1)"
    assert option_help(_Toy, "other").endswith("(default 1,2)")


def test_a_command_from_a_dataclass_builds_the_config_it_is_given() -> None:
    seen: list[Any] = []
    toy = typer.Typer()
    config_command(toy, "toy", _Toy, lambda c, out, _overwrite: seen.append((c, out)), doc="Toy.")
    config_command(toy, "toy2", _Toy, lambda c, out, _overwrite: seen.append((c, out)), doc="Toy.")
    result = runner.invoke(toy, ["toy", "--rate", "0.25", "--other", "4,5,6", "--flag"])
    assert result.exit_code == 0, result.output
    assert seen[-1] == (_Toy(rate=0.25, other=(4, 5, 6), flag=True), None)
    result = runner.invoke(toy, ["toy", "--quick"])
    assert seen[-1][0] == _Toy(n_things=1)
    result = runner.invoke(toy, ["toy", "--other", "4,x"])
    assert result.exit_code != 0 and "comma-separated list of integers" in result.output


@pytest.mark.parametrize(
    ("args", "cls"),
    [
        (["run", "mountaincar"], MountainCarConfig),
        (["run", "mountaincar-nr00"], MountainCarNR00Config),
        (["run", "acrobot"], AcrobotConfig),
        (["run", "continuous-grid"], ContinuousGridConfig),
        (["run", "gym"], GymConfig),
        (["gridworld"], GridworldConfig),
    ],
)
def test_every_config_field_is_an_option_with_its_default(args: list[str], cls: type) -> None:
    result = runner.invoke(app, [*args, "--help"], env={"COLUMNS": "400", "NO_COLOR": "1"})
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    for f in dataclasses.fields(cls):
        if f.name == "env_id":
            continue
        assert option_help(cls, f.name).split(" (default")[-1] in text, f.name
    assert f"(default {cls().gamma}" in text
