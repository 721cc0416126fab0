"""`demos generate --overwrite` never replaces a person's `irlkit record` recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.data import Trajectory, save_demonstrations
from irlkit.data.npz import is_recording


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.output


def _recording(path: Path, *, source: str = "keyboard", synthetic: bool = False) -> Path:
    """A file as `irlkit record` writes it: its metadata says keyboard, not synthetic."""
    traj = Trajectory(
        observations=np.zeros((3, 2), dtype=np.float32),
        actions=np.array([0, 2], dtype=np.int64),
        rewards=np.array([-1.0, -1.0]),
        terminated=False,
        truncated=True,
    )
    save_demonstrations(
        path,
        [traj],
        env_id="MountainCar-v0",
        metadata={"synthetic": synthetic, "source": source, "fps": 16},
    )
    return path


def test_is_recording_reads_the_recorders_metadata(tmp_path: Path) -> None:
    assert is_recording(_recording(tmp_path / "mine.npz"))
    assert not is_recording(_recording(tmp_path / "synth.npz", synthetic=True))
    assert not is_recording(_recording(tmp_path / "other.npz", source="planner"))
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    assert not is_recording(tmp_path / "junk.npz")
    assert not is_recording(tmp_path / "none.npz")


def test_overwrite_never_replaces_a_recording(tmp_path: Path) -> None:
    mine = _recording(tmp_path / "myplay.npz")
    before = mine.read_bytes()
    code, output = _run(
        "demos", "generate", "mountaincar", "--expert", "heuristic", "--episodes", "2",
        "--out", str(mine), "--overwrite",
    )  # fmt: skip
    assert code == 2, output
    lines = [line for line in output.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1 and "recording made with irlkit record" in lines[0], output
    assert "--replace-recording" in lines[0]
    assert mine.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["myplay.npz"]


def test_replace_recording_is_the_explicit_way(tmp_path: Path) -> None:
    mine = _recording(tmp_path / "myplay.npz")
    args = [
        "demos", "generate", "mountaincar", "--expert", "heuristic", "--episodes", "2",
        "--out", str(mine),
    ]  # fmt: skip
    code, output = _run(*args, "--replace-recording")
    assert code == 2 and "--replace-recording needs --overwrite" in output, output
    assert is_recording(mine)
    code, output = _run(*args, "--overwrite", "--replace-recording")
    assert code == 0, output
    assert not is_recording(mine)


@pytest.mark.parametrize("synthetic", [True])
def test_overwrite_still_replaces_synthetic_demonstrations(synthetic: bool, tmp_path: Path) -> None:
    out = _recording(tmp_path / "d.npz", source="planner", synthetic=synthetic)
    code, output = _run(
        "demos", "generate", "mountaincar", "--expert", "heuristic", "--episodes", "2",
        "--out", str(out), "--overwrite",
    )  # fmt: skip
    assert code == 0, output
