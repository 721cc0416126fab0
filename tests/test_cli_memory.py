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
