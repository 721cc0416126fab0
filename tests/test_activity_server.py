"""`irlkit activity --server`: a real aw-server started on a free port, filled through aw-client."""

from __future__ import annotations

import importlib.util
import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.activity.files import load_export
from irlkit.activity.personas import get_persona, simulate_export
from irlkit.activity.server import ActivityServerError, read_server
from irlkit.cli import app

# aw-server runs in its own process; importing it here would write its config file into the
# user's own ActivityWatch folder, so only its presence is checked
if importlib.util.find_spec("aw_server") is None:
    pytest.skip("aw-server is not installed (the dev extra has it)", allow_module_level=True)
aw_client = pytest.importorskip("aw_client")
from aw_core.models import Event  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    home = tmp_path_factory.mktemp("aw-home")
    dirs = {
        "XDG_DATA_HOME": str(home / "data"),
        "XDG_CONFIG_HOME": str(home / "config"),
        "XDG_CACHE_HOME": str(home / "cache"),
    }
    # the server and this process's aw-client keep their config, queue and locks there, not
    # in the user's own ActivityWatch folders
    with pytest.MonkeyPatch.context() as mp:
        for name, value in dirs.items():
            mp.setenv(name, value)
        yield from _serve({**os.environ, **dirs})


def _serve(env: dict[str, str]) -> Iterator[str]:
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "aw_server",
            "--testing",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                urllib.request.urlopen(f"{url}/api/0/info", timeout=2).read()
                break
            except OSError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError("aw-server did not start") from None
                time.sleep(0.3)
        fill(port)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def fill(port: int) -> None:
    """Three days of a persona's export, written bucket by bucket through aw-client."""
    export = simulate_export(get_persona("fading-focus"), 3, 4)
    client = aw_client.ActivityWatchClient("irlkit-test", testing=True, host="127.0.0.1", port=port)
    for bid, b in export["buckets"].items():
        client.create_bucket(bid, b["type"], queued=False)
        events = [
            Event(
                timestamp=datetime.fromisoformat(e["timestamp"]),
                duration=timedelta(seconds=e["duration"]),
                data=e["data"],
            )
            for e in b["events"]
        ]
        client.insert_events(bid, events)


def save_export(url: str, path: Path) -> Path:
    with urllib.request.urlopen(f"{url}/api/0/export", timeout=30) as resp:
        path.write_bytes(resp.read())
    return path


def test_windows_never_cut_an_event(server: str, tmp_path: Path) -> None:
    """Windows of 30 minutes cut through many events; the columns still equal the export's."""
    want = {b.id: b for b in load_export(save_export(server, tmp_path / "export.json"))}
    for days in (30 / 1440, 7.0):
        got = {b.id: b for b in read_server(server, window_days=days)}
        assert set(got) == set(want)
        # events longer than 0.9 windows are cut (the AFK bucket's nights, at 30 minutes)
        short = [bid for bid, b in want.items() if b.duration.max() < 0.9 * days * 86400]
        assert len(short) >= (2 if days < 1 else 3)
        for bid in short:
            b, g = want[bid], got[bid]
            assert g.type == b.type and g.n_events == b.n_events > 0
            np.testing.assert_array_equal(g.start, b.start)
            np.testing.assert_array_equal(g.duration, b.duration)
            for key, col in b.data.items():
                assert g.data[key].tolist() == col.tolist()


def test_server_gives_the_metrics_of_its_export(server: str, tmp_path: Path) -> None:
    runner = CliRunner()
    export = save_export(server, tmp_path / "export.json")
    opts = ["--bootstrap", "0", "--intervals", "bootstrap", "--timezone", "UTC", "--no-progress"]
    res = runner.invoke(app, ["activity", str(export), *opts, "--out", str(tmp_path / "file")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app, ["activity", "--server", server, *opts, "--out", str(tmp_path / "srv")]
    )
    assert res.exit_code == 0, res.output
    a = (tmp_path / "file" / "metrics.json").read_bytes()
    b = (tmp_path / "srv" / "metrics.json").read_bytes()
    assert a == b
    assert json.loads(a)["n_events"] > 1000


def test_server_errors_are_named() -> None:
    with pytest.raises(ActivityServerError, match="no ActivityWatch server answers"):
        read_server(f"http://127.0.0.1:{free_port()}", timeout=2)
    with pytest.raises(ActivityServerError, match="not an http"):
        read_server("file:///etc/passwd")
    res = CliRunner().invoke(app, ["activity", "--server", f"http://127.0.0.1:{free_port()}"])
    assert res.exit_code == 2 and "no ActivityWatch server answers" in res.output
    res = CliRunner().invoke(app, ["activity", "x.json", "--server", "http://127.0.0.1:1"])
    assert res.exit_code == 2 and "one of them" in res.output
