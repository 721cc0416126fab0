"""A damaged Minari dataset that hangs libhdf5 gives a DatasetError, within a bound."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("minari")

from irlkit.data import DatasetError, Trajectory, save_demonstrations
from irlkit.data._hdf5_probe import PROBE_SECONDS, probe_hdf5

FIXTURE = Path(__file__).parent / "fixtures" / "minari-hang-v0"

# The read runs in its own process under this bound, so a regression (a hang in libhdf5's C
# code, which no signal in the same process can interrupt) fails the test instead of the suite.
BOUND_SECONDS = PROBE_SECONDS + 60

LOAD = """
import sys, warnings
from pathlib import Path
warnings.simplefilter("ignore")
from irlkit.data import DatasetError, load_demonstrations
try:
    load_demonstrations(Path(sys.argv[1]))
except DatasetError as exc:
    print("DatasetError:", exc)
else:
    print("loaded")
"""


def test_hanging_hdf5_gives_dataset_error_within_bound(tmp_path: Path) -> None:
    folder = tmp_path / "minari-hang-v0"
    shutil.copytree(FIXTURE, folder)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", LOAD, str(folder)],
            capture_output=True,
            text=True,
            timeout=BOUND_SECONDS,
            check=False,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"reading the damaged dataset did not end within {BOUND_SECONDS:g} s")
    assert proc.returncode == 0, proc.stderr
    data_file = folder / "data" / "main_data.hdf5"
    assert proc.stdout.strip() == (
        f"DatasetError: reading {data_file} did not finish within {PROBE_SECONDS:g} s: "
        "the HDF5 file is damaged"
    )


def test_probe_passes_a_valid_dataset(tmp_path: Path) -> None:
    traj = Trajectory(np.arange(8.0).reshape(4, 2), np.array([0, 1, 2]), terminated=True)
    folder = save_demonstrations(tmp_path / "good-v0", [traj, traj], env_id=None)
    probe_hdf5(folder / "data" / "main_data.hdf5")  # no error


def test_probe_reports_its_time_limit(tmp_path: Path) -> None:
    path = tmp_path / "x.hdf5"
    path.write_bytes(b"")
    with pytest.raises(DatasetError, match=r"x\.hdf5 did not finish within 0\.001 s: the HDF5"):
        probe_hdf5(path, seconds=0.001)


@pytest.mark.skipif(sys.platform == "win32", reason="a POSIX shell stands in for the child")
def test_probe_reports_a_crashing_reader(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A child killed by a signal (libhdf5 aborting on a damaged file) is a DatasetError too."""
    crash = tmp_path / "crash.sh"
    crash.write_text("#!/bin/sh\necho 'H5 assertion failed' >&2\nkill -SEGV $$\n")
    crash.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(crash))
    path = tmp_path / "x.hdf5"
    path.write_bytes(b"")
    with pytest.raises(DatasetError, match=r"x\.hdf5 crashed the reader \(signal SIGSEGV: H5 "):
        probe_hdf5(path)


def test_probe_ignores_python_errors(tmp_path: Path) -> None:
    """Not HDF5 at all: the child's h5py error is left to the caller's own read."""
    path = tmp_path / "x.hdf5"
    path.write_bytes(b"not hdf5")
    probe_hdf5(path)


def test_an_unchanged_file_that_passed_is_not_probed_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import os

    from irlkit.data import _hdf5_probe

    calls: list[list[str]] = []
    real = subprocess.run

    def counting(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[bytes]:
        calls.append(cmd)
        return real(cmd, **kw)  # type: ignore[call-overload, no-any-return]

    monkeypatch.setattr(_hdf5_probe.subprocess, "run", counting)
    traj = Trajectory(np.arange(8.0).reshape(4, 2), np.array([0, 1, 2]), terminated=True)
    folder = save_demonstrations(tmp_path / "good-v0", [traj], env_id=None)
    path = folder / "data" / "main_data.hdf5"
    probe_hdf5(path)
    probe_hdf5(path)
    assert len(calls) == 1  # the second load of the unchanged file is not probed
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # as a rewrite moves it
    probe_hdf5(path)
    assert len(calls) == 2
    shutil.copy(path, tmp_path / "copy.hdf5")
    probe_hdf5(tmp_path / "copy.hdf5")  # another file: probed
    assert len(calls) == 3
