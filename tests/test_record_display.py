"""`irlkit record` without a display that answers, and the recorder's key state, headless."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from irlkit.data import recording_parts
from irlkit.data.recording_parts import (
    NoDisplayError,
    check_display,
    check_driver,
    x_server_answers,
)
from irlkit.data.recording_state import KeyState


def _free_display() -> int:
    """A display number with no X server socket."""
    n = 90
    while Path(f"/tmp/.X11-unix/X{n}").exists():
        n += 1
    return n


def test_display_set_without_an_x_server_is_refused() -> None:
    n = _free_display()
    assert not x_server_answers(f":{n}")
    with pytest.raises(NoDisplayError, match=f"DISPLAY=:{n} is set but no X server answers"):
        check_display({"DISPLAY": f":{n}"}, "linux")
    with pytest.raises(NoDisplayError, match="no X server"):
        check_display({"DISPLAY": "garbage"}, "linux")


def test_an_x_server_socket_that_listens_answers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = tmp_path / "x"
    folder.mkdir()
    monkeypatch.setattr(recording_parts, "X11_DIR", str(folder))
    assert not x_server_answers(":7")
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as server:
        server.bind(str(folder / "X7"))
        server.listen(8)
        assert x_server_answers(":7") and x_server_answers("unix:7.0")
        check_display({"DISPLAY": ":7"}, "linux")
    assert not x_server_answers(":8")


def test_a_tcp_display_answers_only_when_its_port_listens() -> None:
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        port = server.getsockname()[1]
        if port < 6000:
            pytest.skip("the free port is below X's range")
        server.listen(1)
        assert x_server_answers(f"127.0.0.1:{port - 6000}")
    assert not x_server_answers(f"127.0.0.1:{port - 6000}", timeout=0.5)


def test_a_wayland_socket_stands_for_the_display(tmp_path: Path) -> None:
    n = _free_display()
    env = {"DISPLAY": f":{n}", "WAYLAND_DISPLAY": "wl-test", "XDG_RUNTIME_DIR": str(tmp_path)}
    with pytest.raises(NoDisplayError):
        check_display(env, "linux")  # no socket there: the X check decides
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as server:
        server.bind(str(tmp_path / "wl-test"))
        check_display(env, "linux")


def test_sdls_offscreen_fallback_is_refused_unless_chosen() -> None:
    with pytest.raises(NoDisplayError, match="offscreen driver"):
        check_driver("offscreen", {})
    check_driver("x11", {})
    check_driver("dummy", {"SDL_VIDEODRIVER": "dummy"})  # asked for: check_display judged it


def test_cli_record_with_a_dead_display_fails_at_once(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("SDL_", "WAYLAND"))}
    env.update(DISPLAY=f":{_free_display()}", PYTHONPATH=str(Path(__file__).parents[1] / "src"))
    out = tmp_path / "r.npz"
    code = "from irlkit.cli import main; main()"
    proc = subprocess.run(
        [sys.executable, "-c", code, "record", "mountaincar", "--out", str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,  # a hang would wait for keys forever
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: no display: DISPLAY=:"), proc.stderr
    assert not out.exists()


def test_key_state_gives_the_action_of_the_keys_held() -> None:
    left, right, other = 10, 20, 30
    keys = KeyState({(left,): 0, (right,): 2}, noop=1)
    assert keys.action() == 1
    assert keys.press(left) and keys.action() == 0
    assert not keys.press(other) and other not in keys.pressed
    assert keys.press(right) and keys.action() == 2  # both held: the one pressed last
    keys.release(right)
    assert keys.action() == 0
    keys.press(right)
    keys.press(left)  # pressed again while held: last again
    assert keys.action() == 0
    keys.forget()
    assert keys.action() == 1 and not keys.pressed


def test_key_state_takes_a_chord_of_its_own() -> None:
    keys = KeyState({(1,): 0, (2,): 2, (2, 1): 5}, noop=1)
    keys.press(2)
    keys.press(1)
    assert keys.action() == 5
