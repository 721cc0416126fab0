"""Each command's bad inputs: one `error:` line naming the flag as typed, exit 2, no box, no
traceback, nothing written. The table holds the issue's cases and the option lists of
`irlkit --help` (``irlkit activity``'s errors go through the same path: two cases here)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit import _memory
from irlkit.cli import app

#: (argv, what the one error line must hold). ``{d}`` is a MountainCar demonstrations file,
#: ``{cp}`` a CartPole one, ``{bad}`` a file of random bytes.
CASES: list[tuple[list[str], list[str]]] = [
    # internal errors before: Gymnasium's refusals and the sizes
    (["run", "gym", "NoSuchEnv-v0", "--quick"], ["NoSuchEnv-v0", "registered Gymnasium id"]),
    (["run", "gym", "CarRacing-v3", "--quick"], ["CarRacing-v3"]),
    (["run", "gym", "LunarLander-v3", "--quick"], ["LunarLander-v3"]),
    (["run", "gym", "Taxi-v3", "--quick"], ["Taxi-v3"]),
    (["run", "gym", "FrozenLake-v1", "--quick"], ["FrozenLake-v1", "cannot read and set"]),
    (["run", "mountaincar", "--states", "1000000000"], ["--states 1000000000", "needs about"]),
    (["gridworld", "--size", "100000"], ["--size 100000", "needs about"]),
    (
        ["demos", "generate", "mountaincar", "--episodes", "1000000000", "--out", "x.npz"],
        ["--episodes 1000000000", "needs about"],
    ),
    # files named once, the right cause first
    (["run", "--config", "{bad}"], ["--config", "bad.npz is not a config.json"]),
    (["run", "mountaincar", "--demos", "nonexist.npz"], ["--demos", "nonexist.npz"]),
    (["run", "mountaincar", "--demos", "{cp}"], ["these are CartPole-v1 demonstrations, not"]),
    # Typer's own errors: one line, the flag as typed
    (["gridworld", "--foo"], ["No such option: --foo"]),
    (["--no-such"], ["--no-such"]),
    (["run", "nosuch"], ["No such command 'nosuch'"]),
    (["run", "mountaincar", "--states", "abc"], ["--states", "valid integer"]),
    (["run", "continuous-grid", "--heldout", "x"], ["--heldout"]),
    (["demos", "generate", "mountaincar"], ["Missing option '--out'"]),
    (["demos", "generate", "mountaincar", "--out", "x.npz", "--episodes", "0"], ["--episodes"]),
    (["demos", "generate", "mountaincar", "--out", "x.npz", "--epsilon", "2"], ["--epsilon"]),
    (["evaluate", "planner"], ["Missing option '--env'"]),
    (["evaluate", "planner", "--env", "mountaincar", "--episodes", "0"], ["--episodes"]),
    (["record", "mountaincar", "--episodes", "0"], ["--episodes"]),
    (["record", "pong"], ["TASK", "'pong'"]),
    (["run", "gym"], ["Missing argument", "ENV_ID"]),
    # config fields named by their flags
    (["run", "mountaincar", "--states", "0"], ["--states must be >= 1"]),
    (["run", "mountaincar", "--heldout", "0"], ["--heldout must be >= 1"]),
    (["run", "acrobot", "--controls", "-1"], ["--controls must be >= 0"]),
    (["run", "acrobot", "--n-control", "-1"], ["--controls must be >= 0"]),  # the old name
    (["run", "gym", "CartPole-v1", "--eval", "0"], ["--eval must be >= 1"]),
    (["run", "mountaincar", "--values", "nope"], ["--values must be one of"]),
    (["run", "mountaincar", "--sampler", "nope"], ["--sampler must be one of"]),
    (["run", "mountaincar", "--step-width", "0"], ["--step-width"]),
    (["run", "mountaincar", "--planner-grid", "0"], ["--planner-grid needs at least 2"]),
    (["run", "mountaincar", "--method", "lp"], ["--method needs --demos"]),
    (["run", "mountaincar-nr00", "--task", "nope"], ["--task must be one of"]),
    (["run", "mountaincar-nr00", "--sigma", "0"], ["--sigma"]),
    (["run", "acrobot", "--expert", "nope"], ["--expert must be one of"]),
    (["run", "acrobot", "--horizon", "0"], ["--horizon"]),
    (["run", "acrobot", "--n-cells", "0"], ["--n-cells must be >= 1"]),
    (["run", "gym", "CartPole-v1", "--planner-grid", "1,x"], ["--planner-grid"]),
    (["run", "gym", "CartPole-v1", "--feature-dims", "9,9", "--quick"], ["--feature-dims"]),
    (["run", "gym", "CartPole-v1", "--epsilon", "2"], ["--epsilon must be in [0, 1]"]),
    (["run", "gym", "CartPole-v1", "--n-levels", "0"], ["--n-levels must be >= 1"]),
    (["run", "continuous-grid", "--runs", "0"], ["--runs must be >= 1"]),
    (["gridworld", "--lam", "x"], ["--lam 'x'"]),
    (["gridworld", "--noise", "2"], ["--noise"]),
    (["gridworld", "--sweep-points", "1"], ["--sweep-points"]),
    (["gridworld", "--size", "0"], ["--size must be at least 2"]),
    # the other commands' checks
    (["demos", "generate", "nosuchenv", "--out", "x.npz"], ["ENV", "unknown environment"]),
    (["demos", "generate", "mountaincar", "--out", "x.npz", "--expert", "nobody"], ["--expert"]),
    (["demos", "generate", "mountaincar", "--out", ""], ["--out ''"]),
    (["evaluate", "planner", "--env", "nosuch"], ["ENV", "unknown environment"]),
    (["evaluate", "nosuch", "--env", "mountaincar"], ["POLICY", "nosuch"]),
    (["clone", "{cp}", "--out", "p", "--hidden", "a,b"], ["--hidden"]),
    (["clone", "{cp}", "--out", "p", "--hidden", "0"], ["--hidden"]),
    (["clone", "nonexist.npz", "--out", "p"], ["nonexist.npz"]),
    (["record", "mountaincar", "--countdown", "inf"], ["--countdown"]),
    # irlkit activity: the same one-line path, without its module
    (["activity", "simulate", "--days", "abc"], ["--days"]),
    (["activity", "nonexist.json"], ["nonexist.json"]),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("inputs")
    out = {}
    for key, env in (("d", "mountaincar"), ("cp", "CartPole-v1")):
        path = folder / f"{key}.npz"
        result = CliRunner().invoke(
            app,
            ["demos", "generate", env, "--expert", "heuristic" if key == "d" else "planner",
             "--episodes", "2", "--out", str(path)],
        )  # fmt: skip
        assert result.exit_code == 0, result.output
        out[key] = str(path)
    bad = folder / "bad.npz"
    bad.write_bytes(np.random.default_rng(0).bytes(3000))
    out["bad"] = str(bad)
    return out


@pytest.mark.parametrize(("argv", "needles"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_a_bad_input_is_one_line_naming_the_flag(
    argv: list[str],
    needles: list[str],
    files: dict[str, str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(_memory.ENV_VAR, "4G")  # the size refusals do not hang on the machine
    args = [a.format(**files) for a in argv]
    result = CliRunner().invoke(app, args)
    output = result.output
    assert result.exit_code == 2, output
    assert "Traceback" not in output and "╭" not in output and "Usage:" not in output, output
    assert "internal error" not in output, output
    lines = [line for line in output.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, output
    for needle in needles:
        assert needle.format(**files) in lines[0], lines[0]
    if "nonexist.npz" in argv:
        assert lines[0].count("nonexist.npz") == 1, lines[0]  # the path once
    assert not any(tmp_path.iterdir()), sorted(p.name for p in tmp_path.iterdir())


def test_the_traceback_is_shown_only_with_debug(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["--debug", "run", "mountaincar", "--states", "0"])
    assert result.exit_code != 0 and result.exception is not None


def test_a_field_named_in_any_commands_error_becomes_its_flag() -> None:
    """The mapping is central: a command of any module (as `irlkit activity`'s) gets it."""
    import typer

    from irlkit.cli._errors import ErrorPathGroup, name_flags

    root = typer.Typer(cls=ErrorPathGroup)

    @root.callback()
    def _root() -> None:
        """Root."""

    @root.command()
    def simulate(step_minutes: int = 5, days: int = 1) -> None:
        """A command raising errors that name its fields."""
        if step_minutes < 1:
            raise ValueError(f"step_minutes must be >= 1; got {step_minutes}")
        if days < 1:
            raise ValueError(f"days must be >= 1 (with step_minutes {step_minutes})")

    result = CliRunner().invoke(root, ["simulate", "--step-minutes", "0"])
    assert result.exit_code == 2
    assert result.output.strip() == "error: --step-minutes must be >= 1; got 0"
    result = CliRunner().invoke(root, ["simulate", "--days", "0"])
    assert result.output.strip() == "error: --days must be >= 1 (with --step-minutes 5)"
    flags = {"n_states": "--states", "seed": "--seed"}
    assert name_flags("the seed of n_states", flags) == "the seed of --states"  # prose stays
    assert name_flags("seed must be >= 0", flags) == "--seed must be >= 0"


def test_a_field_inside_a_path_is_left_alone() -> None:
    from irlkit.cli._errors import name_flags

    flags = {"n_states": "--states"}
    assert name_flags("runs/n_states/x.json: n_states must be >= 1.", flags) == (
        "runs/n_states/x.json: --states must be >= 1."
    )
    assert name_flags("my_n_states.json and n_states.json", flags) == (
        "my_n_states.json and n_states.json"
    )
