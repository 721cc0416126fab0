"""Tests of atomic file output: files and folders appear whole or not at all."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from irlkit import _io
from irlkit._io import atomic_dir, atomic_path, atomic_write_text, to_json, write_json


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _old_run(out: Path) -> None:
    """A run folder as irlkit writes one (its config.json marks it), with an old file."""
    out.mkdir()
    (out / "config.json").write_text(json.dumps({"irlkit_version": "0.1.0"}))
    (out / "old.txt").write_text("old")


def _fail_replace(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(src: object, dst: object) -> None:
        raise OSError("simulated crash at the rename")

    monkeypatch.setattr(_io.os, "replace", boom)


# ------------------------------------------------------------------ files


def test_atomic_write_text_writes_and_leaves_no_temporary(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "a.txt"
    assert atomic_write_text(out, "héllo\n") == out
    assert out.read_bytes() == "héllo\n".encode()
    atomic_write_text(out, "second")
    assert out.read_text(encoding="utf-8") == "second"
    assert _listing(out.parent) == ["a.txt"]


def test_atomic_write_text_failure_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "a.txt"
    out.write_text("old")
    _fail_replace(monkeypatch)
    with pytest.raises(OSError, match="simulated"):
        atomic_write_text(out, "new")
    assert out.read_text() == "old"
    assert _listing(tmp_path) == ["a.txt"]


def test_write_json_is_deterministic_and_writes_nan_as_null(tmp_path: Path) -> None:
    a = {"b": [1.0, math.nan, np.float64(np.inf)], "a": np.int64(3), "c": np.array([1, 2])}
    b = {"c": np.array([1, 2]), "a": 3, "b": (1.0, None, None)}
    write_json(tmp_path / "a.json", a)
    write_json(tmp_path / "b.json", b)
    text = (tmp_path / "a.json").read_text()
    assert text == (tmp_path / "b.json").read_text() == to_json(a)
    assert json.loads(text) == {"a": 3, "b": [1.0, None, None], "c": [1, 2]}
    assert "NaN" not in text and "Infinity" not in text
    assert list(json.loads(text)) == ["a", "b", "c"]
    with pytest.raises(TypeError, match="object"):
        to_json({"x": object()})


def test_atomic_path_success_and_failure(tmp_path: Path) -> None:
    out = tmp_path / "arr.npz"
    with atomic_path(out) as tmp:
        assert tmp.suffix == ".npz" and tmp.parent == tmp_path
        np.savez(tmp, x=np.arange(3))
    with np.load(out, allow_pickle=False) as z:
        np.testing.assert_array_equal(z["x"], np.arange(3))
    bad = tmp_path / "bad.npz"
    with pytest.raises(RuntimeError, match="writer failed"), atomic_path(bad) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("writer failed")
    assert not bad.exists()
    assert _listing(tmp_path) == ["arr.npz"]


# ------------------------------------------------------------------ folders


def test_atomic_dir_success_and_failure(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with atomic_dir(out) as tmp:
        assert tmp != out and not out.exists()
        (tmp / "x.txt").write_text("1")
    assert _listing(out) == ["x.txt"]
    assert _listing(tmp_path) == ["run"]
    with pytest.raises(FileExistsError, match="exists"), atomic_dir(out):
        pass  # pragma: no cover - never entered
    other = tmp_path / "other"
    with pytest.raises(ValueError, match="block failed"), atomic_dir(other) as tmp:
        (tmp / "half.txt").write_text("x")
        raise ValueError("block failed")
    assert not other.exists()
    assert _listing(tmp_path) == ["run"]


def test_atomic_dir_overwrite_replaces_and_cleans_up(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _old_run(out)
    with atomic_dir(out, overwrite=True) as tmp:
        assert (out / "old.txt").exists()  # the old folder stays until the new one is done
        (tmp / "new.txt").write_text("new")
    assert _listing(out) == ["new.txt"]
    assert _listing(tmp_path) == ["run"]  # no .old or .tmp left behind


def test_atomic_dir_overwrite_failed_rename_keeps_the_old_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "run"
    _old_run(out)
    _fail_replace(monkeypatch)
    with pytest.raises(OSError, match="simulated"), atomic_dir(out, overwrite=True) as tmp:
        (tmp / "new.txt").write_text("new")
    assert (out / "old.txt").read_text() == "old"
    assert _listing(tmp_path) == ["run"]


def test_atomic_dir_overwrite_keeps_the_old_folder_on_disk_until_the_new_one_is_in_place(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "run"
    _old_run(out)
    seen: dict[str, str] = {}

    def snapshot_then_fail(src: object, dst: object) -> None:
        # the moment a hard crash would hit: the old content must be somewhere on disk
        for p in tmp_path.rglob("old.txt"):
            seen[p.parent.name] = p.read_text()
        raise OSError("simulated crash at the rename")

    monkeypatch.setattr(_io.os, "replace", snapshot_then_fail)
    with pytest.raises(OSError, match="simulated"), atomic_dir(out, overwrite=True) as tmp:
        (tmp / "new.txt").write_text("new")
    assert list(seen.values()) == ["old"]
    (aside,) = seen
    assert aside.startswith(".run.") and aside.endswith(".old")
    assert (out / "old.txt").read_text() == "old"  # and it is put back after the failure
    assert _listing(tmp_path) == ["run"]


def test_atomic_dir_without_overwrite_never_deletes_what_appeared(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with pytest.raises(FileExistsError, match="appeared"), atomic_dir(out) as tmp:
        (tmp / "mine.txt").write_text("mine")
        out.mkdir()  # someone else created it meanwhile (empty: rename would replace it)
        (out / "theirs.txt").write_text("theirs")
    assert _listing(out) == ["theirs.txt"]
    assert _listing(tmp_path) == ["run"]
    empty = tmp_path / "empty"
    with pytest.raises(FileExistsError, match="appeared"), atomic_dir(empty) as tmp:
        (tmp / "mine.txt").write_text("mine")
        empty.mkdir()
    assert _listing(empty) == []


# ------------------------------------------------------------------ what --overwrite may replace


def test_overwrite_never_replaces_a_plain_file(tmp_path: Path) -> None:
    # `irlkit clone d.npz --out d.npz --force` turned the demonstrations into a folder
    target = tmp_path / "d.npz"
    target.write_bytes(b"the user's data")
    with pytest.raises(FileExistsError, match="not a run folder irlkit wrote"):
        with atomic_dir(target, overwrite=True) as tmp:
            (tmp / "y").write_text("y")  # pragma: no cover - never entered
    assert target.read_bytes() == b"the user's data"
    assert _listing(tmp_path) == ["d.npz"]


def test_overwrite_never_replaces_a_folder_irlkit_did_not_write(tmp_path: Path) -> None:
    theirs = tmp_path / "thesis"
    theirs.mkdir()
    (theirs / "chapter1.tex").write_text("...")
    (theirs / "config.json").write_text('{"not": "irlkit"}')
    with (
        pytest.raises(FileExistsError, match="not a run folder"),
        atomic_dir(theirs, overwrite=True),
    ):
        pass  # pragma: no cover - never entered
    assert (theirs / "chapter1.tex").exists()
    link = tmp_path / "link"
    _old_run(tmp_path / "real")
    link.symlink_to(tmp_path / "real")
    with pytest.raises(FileExistsError, match="not a run folder"), atomic_dir(link, overwrite=True):
        pass  # pragma: no cover - never entered
    assert link.is_symlink()


def test_overwrite_replaces_the_run_folders_irlkit_writes(tmp_path: Path) -> None:
    configs = [
        {"irlkit_version": "0.1.0", "experiment": "gridworld"},
        {"command": "activity", "version": "0.1.0"},
        {"format": "irlkit.cloned-policy/1"},
    ]
    for i, cfg in enumerate(configs):
        out = tmp_path / f"run{i}"
        out.mkdir()
        (out / "config.json").write_text(json.dumps(cfg))
        assert _io.is_irlkit_folder(out)
        with atomic_dir(out, overwrite=True) as tmp:
            (tmp / "new.txt").write_text("new")
        assert _listing(out) == ["new.txt"]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert _io.is_irlkit_folder(empty)


def test_check_free_names_the_users_unwritable_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    if _io.os.access(ro, _io.os.W_OK):  # root writes anywhere: pretend the folder is read-only
        real_access = _io.os.access
        monkeypatch.setattr(
            _io.os, "access", lambda p, mode: Path(p) != ro and real_access(p, mode)
        )
    try:
        with pytest.raises(PermissionError, match=r"--out .*ro/run: cannot write in .*ro\b"):
            _io.check_free(ro / "run")
        with pytest.raises(PermissionError) as info, atomic_dir(ro / "run"):
            pass  # pragma: no cover - never entered
        assert ".tmp" not in str(info.value)
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o002])
def test_files_and_folders_get_the_umasks_permissions(tmp_path: Path, umask: int) -> None:
    old = _io.os.umask(umask)
    try:
        f = write_json(tmp_path / f"a{umask}.json", {"a": 1})
        with atomic_path(tmp_path / f"b{umask}.npz") as tmp:
            np.savez(tmp, x=np.arange(2))
        with atomic_dir(tmp_path / f"run{umask}") as tmp:
            write_json(tmp / "config.json", {})
    finally:
        _io.os.umask(old)
    assert f.stat().st_mode & 0o777 == 0o666 & ~umask
    assert (tmp_path / f"b{umask}.npz").stat().st_mode & 0o777 == 0o666 & ~umask
    assert (tmp_path / f"run{umask}").stat().st_mode & 0o777 == 0o777 & ~umask
    assert (tmp_path / f"run{umask}" / "config.json").stat().st_mode & 0o777 == 0o666 & ~umask


def test_file_contents_are_fsynced_before_the_rename(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    events: list[str] = []
    real_fsync, real_replace = _io.os.fsync, _io.os.replace

    def fsync(fd: int) -> None:
        events.append("fsync")
        real_fsync(fd)

    def replace(src: object, dst: object) -> None:
        events.append("replace")
        real_replace(src, dst)  # type: ignore[arg-type]

    monkeypatch.setattr(_io.os, "fsync", fsync)
    monkeypatch.setattr(_io.os, "replace", replace)
    atomic_write_text(tmp_path / "a.txt", "x")
    assert events[:2] == ["fsync", "replace"]
    events.clear()
    with atomic_path(tmp_path / "b.bin") as tmp:
        tmp.write_bytes(b"x")
    assert events[:2] == ["fsync", "replace"]


def test_check_free_refuses_an_out_below_a_file(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(NotADirectoryError, match=r"--out .*file/run: .*file is not a folder"):
        _io.check_free(tmp_path / "file" / "run")


def test_replacing_dir_swaps_in_what_the_writer_built_and_leaves_nothing_on_failure(
    tmp_path: Path,
) -> None:
    from irlkit._io import replacing_dir

    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text('{"irlkit_version": "0"}')
    with pytest.raises(FileExistsError, match="pass --overwrite"), replacing_dir(out):
        pass
    with pytest.raises(ValueError, match="writer failed"), replacing_dir(out, overwrite=True) as s:
        with atomic_dir(s) as tmp:
            write_json(tmp / "config.json", {"irlkit_version": "1"})
        raise ValueError("writer failed")
    assert (out / "config.json").read_text() == '{"irlkit_version": "0"}'
    with pytest.raises(FileNotFoundError, match="wrote no folder"):
        with replacing_dir(out, overwrite=True):
            pass
    with replacing_dir(out, overwrite=True) as stage:
        assert stage.name == "run" and not stage.exists() and stage.parent.parent == tmp_path
        with atomic_dir(stage) as tmp:
            write_json(tmp / "config.json", {"irlkit_version": "2"})
    assert '"2"' in (out / "config.json").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
