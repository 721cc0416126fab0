"""Sizes checked before allocating: irlkit._memory and the commands that use it."""

from __future__ import annotations

from pathlib import Path

import pytest

from irlkit import _memory


def test_available_memory_reads_the_override(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(_memory.ENV_VAR, "512M")
    assert _memory.available_memory() == 512 << 20
    monkeypatch.setenv(_memory.ENV_VAR, "3000")
    assert _memory.available_memory() == 3000


def test_a_bad_override_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(_memory.ENV_VAR, "lots")
    with pytest.raises(ValueError, match=_memory.ENV_VAR):
        _memory.available_memory()


def test_available_memory_without_override_is_the_kernels(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv(_memory.ENV_VAR, raising=False)
    info = tmp_path / "meminfo"
    info.write_text("MemTotal:  100 kB\nMemAvailable:    2048 kB\n")
    assert _memory._meminfo_available(info) == 2048 * 1024
    assert _memory._meminfo_available(tmp_path / "none") is None
    assert _memory.available_memory() > 0


def test_check_memory_refuses_above_available_with_both_numbers(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(_memory.ENV_VAR, "1G")
    _memory.check_memory(1 << 29, "--states 10")  # half: passes
    _memory.check_memory(1 << 30, "--states 10")  # exactly: passes
    with pytest.raises(ValueError) as info:
        _memory.check_memory(3 << 30, "--states 1000000000")
    text = str(info.value)
    assert text.startswith("--states 1000000000 needs about 3.0 GiB")
    assert "1.0 GiB available" in text


def test_format_bytes() -> None:
    assert _memory.format_bytes(12) == "12 B"
    assert _memory.format_bytes(1536) == "1.5 KiB"
    assert _memory.format_bytes(29.8 * (1 << 30)) == "29.8 GiB"


def _invoke(*args: str) -> tuple[int, str]:
    from typer.testing import CliRunner

    from irlkit.cli import app

    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.output


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "mountaincar", "--quick", "--states", "1000000000"], "--states 1000000000"),
        (["run", "mountaincar-nr00", "--states", "1000000000"], "--states 1000000000"),
        (["run", "acrobot", "--states", "1000000000"], "--states 1000000000"),
        (["run", "gym", "CartPole-v1", "--states", "1000000000"], "--states 1000000000"),
        (["gridworld", "--size", "100000"], "--size 100000 (10000000000 states)"),
        (
            ["demos", "generate", "mountaincar", "--episodes", "1000000000", "--out", "d.npz"],
            "--episodes 1000000000",
        ),
    ],
)
def test_sizes_above_the_machine_are_refused_before_any_work(
    args: list[str], needle: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(_memory.ENV_VAR, "1G")
    code, output = _invoke(*args)
    assert code == 2, output
    lines = [line for line in output.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1 and needle in lines[0] and "needs about" in lines[0], output
    assert "1.0 GiB available" in lines[0]
    assert "Traceback" not in output and "MemoryError" not in output
    assert not any(tmp_path.iterdir())  # no run folder, no file


def test_the_default_sizes_pass_a_small_machine(monkeypatch: pytest.MonkeyPatch) -> None:
    from irlkit.cli import _sizes
    from irlkit.experiments.acrobot import AcrobotConfig
    from irlkit.experiments.gym import GymConfig
    from irlkit.experiments.mountaincar import MountainCarConfig, MountainCarNR00Config

    monkeypatch.setenv(_memory.ENV_VAR, "1G")
    for config, kind in [
        (MountainCarConfig(), "mountaincar"),
        (MountainCarNR00Config(), "mountaincar-nr00"),
        (AcrobotConfig(), "acrobot"),
        (GymConfig(), "gym"),
    ]:
        _sizes.check_sampled(config, kind)
        bigger = type(config)(n_states=10 * config.n_states)  # type: ignore[call-arg]
        assert _sizes.sampled_bytes(bigger, kind) > _sizes.sampled_bytes(config, kind)
    _sizes.check_gridworld(5)
    _sizes.check_demos(20, 200, 2)
    assert _sizes.gridworld_bytes(10) == 4 * 100 * 100 * 8 * 3
