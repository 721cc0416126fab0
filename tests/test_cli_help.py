"""Help text: on every option, whole sentences, no duplicates, no Sphinx markup; one name per
option across commands, the old names kept as hidden aliases; ``irlkit --version``."""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import pytest
import typer
from typer.main import get_command
from typer.testing import CliRunner

import irlkit
from irlkit.cli import app
from irlkit.cli._options import CANONICAL_FLAGS, HIDDEN_ALIASES, config_command

runner = CliRunner()


def _commands() -> list[tuple[str, Any]]:
    """Every leaf command but ``irlkit activity``'s, with its path."""
    out: list[tuple[str, Any]] = []

    def walk(prefix: str, cmd: Any) -> None:
        subs = getattr(cmd, "commands", None)
        if subs:
            for name, sub in subs.items():
                if name != "activity":
                    walk(f"{prefix} {name}".strip(), sub)
        else:
            out.append((prefix, cmd))

    walk("", get_command(app))
    return out


COMMANDS = _commands()


def test_the_walk_finds_the_commands() -> None:
    names = {name for name, _ in COMMANDS}
    assert {"gridworld", "record", "clone", "evaluate", "demos generate"} <= names
    assert {"run mountaincar", "run mountaincar-nr00", "run acrobot", "run gym"} <= names


@pytest.mark.parametrize(("name", "cmd"), COMMANDS, ids=[n for n, _ in COMMANDS])
def test_every_option_has_its_own_whole_help(name: str, cmd: Any) -> None:
    seen: dict[str, str] = {}
    for param in cmd.params:
        if param.param_type_name != "option" or getattr(param, "hidden", False):
            continue
        text = " ".join((param.help or "").split())
        flag = param.opts[0]
        assert text, f"{name} {flag} has no help"
        assert text.count("(") == text.count(")"), f"{name} {flag}: cut mid-sentence: {text!r}"
        assert not re.search(r"``|:class:|:func:|:mod:|:meth:", text), f"{name} {flag}: {text!r}"
        assert text not in seen, f"{name}: {flag} and {seen.get(text)} share the help {text!r}"
        seen[text] = flag
    doc = " ".join((cmd.help or "").split())
    assert not re.search(r"``|:class:|:func:|:mod:", doc), f"{name}: {doc!r}"


def test_the_cut_duplicated_and_missing_helps_of_the_issue() -> None:
    helps = {
        n: {p.opts[0]: p.help for p in c.params if p.param_type_name == "option"}
        for n, c in COMMANDS
    }
    assert "over position (eq. 14)" in helps["run mountaincar"]["--step-width"]
    nr00 = helps["run mountaincar-nr00"]
    for flag in ("--heldout", "--penalty", "--eval", "--improved", "--controls", "--seed"):
        assert nr00[flag] and "(default" in nr00[flag] and not nr00[flag].startswith("(")
    gym = helps["run gym"]
    assert gym["--states"] != gym["--heldout"] and "the second of --states" in gym["--heldout"]
    evaluate = dict(COMMANDS)["evaluate"]
    policy = next(p for p in evaluate.params if p.name == "policy")
    assert "rollout" in policy.help


def test_one_name_per_option_across_commands() -> None:
    wrong = {alias for aliases in HIDDEN_ALIASES.values() for alias in aliases}
    for name, cmd in COMMANDS:
        shown = {o for p in cmd.params if not getattr(p, "hidden", False) for o in p.opts}
        assert not shown & wrong, f"{name} shows {shown & wrong}"
        fields = {p.name for p in cmd.params}
        for field, flag in CANONICAL_FLAGS.items():
            if field in fields:
                assert flag in shown, f"{name}: {field} is not {flag}"


@dataclasses.dataclass(frozen=True)
class _Toy:
    """Toy.

    Attributes:
        n_eval: starts.
        n_heldout: held out.
    """

    n_eval: int = 3
    n_heldout: int = 1


def test_the_old_names_still_work_hidden() -> None:
    seen: list[Any] = []
    toy = typer.Typer()
    config_command(toy, "toy", _Toy, lambda c, _out, _ow: seen.append(c), doc="Toy.")
    config_command(toy, "other", _Toy, lambda c, _out, _ow: seen.append(c), doc="Toy.")
    assert runner.invoke(toy, ["toy", "--n-eval", "7", "--held-out", "2"]).exit_code == 0
    assert seen[-1] == _Toy(n_eval=7, n_heldout=2)
    assert runner.invoke(toy, ["toy", "--eval", "8", "--heldout", "4"]).exit_code == 0
    assert seen[-1] == _Toy(n_eval=8, n_heldout=4)
    twice = runner.invoke(toy, ["toy", "--eval", "8", "--n-eval", "9"])
    assert twice.exit_code == 2 and "--eval is given twice" in twice.output
    shown = runner.invoke(toy, ["toy", "--help"]).output
    assert "--eval" in shown and "--n-eval" not in shown and "--held-out" not in shown


def test_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"irlkit {irlkit.__version__}"
