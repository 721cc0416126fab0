"""Fuzz the ``irlkit`` command line: random values and types for every option of every command.

Each case is one command of ``irlkit --help``'s tree (``irlkit activity``'s too) with one to
four of its options (and its arguments) given random values: numbers of every size and sign,
``nan``/``inf``, text where a number is wanted, lists, paths to nothing, to a damaged file, to
a folder of the user's, to a person's recording, to a plain file of the user's, with and
without ``--overwrite``; now and then an unknown option or a missing argument. ``--quick`` is
added to most runs that take it, so that a case is about the input, not about a long run.
Every case runs in its own process (``python -c 'from irlkit.cli import main; main()'``) in a
scratch folder, with ``DISPLAY`` set to a display where no X server answers, and a timeout.

An outcome is one of: ``ok`` (exit 0), ``refused`` (exit 2, one ``error: ...`` line, no box, no
traceback), ``internal`` (exit 1, "internal error"), ``box`` (Typer's framed error or a usage
block), ``traceback``, ``hang`` (the timeout, with nothing printed), ``slow`` (the timeout while
it was still printing progress), ``other`` (any other exit status or shape). After every case
the user's files of the scratch folder are checked: one changed or gone counts as ``lost``.

    python scripts/fuzz_cli.py --cases 200 --budget 900       # at most 200 cases or 900 s
    python scripts/fuzz_cli.py --cases 50 --seed 3 --timeout 20

Prints one JSON object: the counts overall and per command, and the argv of every case that is
not ``ok``/``refused``/``slow``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
INTS = ["0", "-1", "1", "2", "3", "7", "1000000000", "99999999999999999999", "abc", "1.5", ""]
FLOATS = ["0", "-1", "0.5", "1", "1.5", "nan", "inf", "-inf", "1e308", "abc", "", "2"]
TEXTS = [
    "", "abc", "nonexist.npz", "garbage.npz", "notes.txt", "userrun", "myplay.npz", "d.npz",
    "cp.npz", "/", "x/y/z.npz", "ns/name-v0", "1,2,x", "-5", "mountaincar", "auto", "0,1",
    "garbage.json", "userrun/config.json",
]  # fmt: skip
ARGUMENTS = [
    "mountaincar", "acrobot", "continuous-grid", "CartPole-v1", "Pendulum-v1", "NoSuchEnv-v0",
    "FrozenLake-v1", "Taxi-v3", "d.npz", "garbage.npz", "planner", "nonexist", "", "notes.txt",
    "garbage.json", "MountainCar-v0",
]  # fmt: skip
#: The outcomes counted, and "lost" (a case after which a file of the user's changed).
KINDS = ("ok", "refused", "internal", "box", "traceback", "hang", "slow", "other", "lost")
#: The files of the user's the scratch folder holds; none may change.
USER_FILES = ("notes.txt", "userrun/my_notes.txt", "userrun/config.json", "myplay.npz")


def _commands() -> list[tuple[list[str], Any]]:
    sys.path.insert(0, str(ROOT / "src"))
    from typer.main import get_command

    from irlkit.cli import app

    out: list[tuple[list[str], Any]] = []

    def walk(path: list[str], cmd: Any) -> None:
        subs = getattr(cmd, "commands", None)
        if subs:
            for name, sub in subs.items():
                walk([*path, name], sub)
        else:
            out.append((path, cmd))

    walk([], get_command(app))
    return out


def _kind(param: Any) -> str:
    """The option's value type as text ("<class 'int'>", "int | None"), from Typer's records."""
    descriptor = getattr(param, "type_descriptor", None)
    if descriptor is not None:
        return str(descriptor.annotation).lower()
    try:
        return str(param.bare_type()).lower()
    except Exception:  # a parameter Typer describes otherwise: take it as text
        return "str"


def _value(param: Any, rng: np.random.Generator) -> str:
    kind = _kind(param)
    pool = INTS if "int" in kind else FLOATS if "float" in kind else TEXTS
    if rng.random() < 0.15:  # any type at all
        pool = INTS + FLOATS + TEXTS
    return pool[int(rng.integers(len(pool)))]


def _case(path: list[str], cmd: Any, rng: np.random.Generator) -> list[str]:
    argv = list(path)
    options = [p for p in cmd.params if p.param_type_name == "option" and p.name != "help"]
    arguments = [p for p in cmd.params if p.param_type_name == "argument"]
    for _ in arguments:
        if rng.random() < 0.9:
            argv.append(ARGUMENTS[int(rng.integers(len(ARGUMENTS)))])
    names = {o for p in options for o in p.opts}
    if "--quick" in names and rng.random() < 0.85:
        argv.append("--quick")
    picked = rng.choice(
        len(options), size=min(len(options), int(rng.integers(1, 5))), replace=False
    )
    for i in picked:
        param = options[int(i)]
        flag = param.opts[0]
        if flag in ("--quick", "--debug", "--help"):
            continue
        if getattr(param, "is_flag", False):
            argv.append(flag if rng.random() < 0.7 else (param.secondary_opts or [flag])[0])
        else:
            argv += [flag, _value(param, rng)]
    if rng.random() < 0.05:
        argv.append("--no-such-option")
    return argv


def _digest(folder: Path) -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in USER_FILES:
        p = folder / name
        out[name] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
    return out


def _seed_folder(folder: Path, env: dict[str, str]) -> None:
    """The scratch folder: demonstrations, a recording, damaged files, the user's files."""
    sys.path.insert(0, str(ROOT / "src"))
    from irlkit.data import Trajectory, save_demonstrations

    (folder / "garbage.npz").write_bytes(np.random.default_rng(0).bytes(3000))
    (folder / "garbage.json").write_bytes(b"\x99\x00{not json")
    (folder / "notes.txt").write_text("my notes")
    run = folder / "userrun"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"experiment": "gridworld", "irlkit_version": "0"}))
    (run / "my_notes.txt").write_text("mine")
    traj = Trajectory(
        observations=np.zeros((3, 2), dtype=np.float32),
        actions=np.array([0, 2]),
        rewards=np.array([-1.0, -1.0]),
        truncated=True,
    )
    save_demonstrations(
        folder / "myplay.npz",
        [traj],
        env_id="MountainCar-v0",
        metadata={"synthetic": False, "source": "keyboard"},
    )
    for env_name, name in (("mountaincar", "d.npz"), ("CartPole-v1", "cp.npz")):
        subprocess.run(
            [sys.executable, "-c", "from irlkit.cli import main; main()", "demos", "generate",
             env_name, "--episodes", "3", "--out", name],
            cwd=folder, env=env, capture_output=True, check=True, timeout=300,
        )  # fmt: skip


def _classify(code: int | None, out: str, err: str, timed_out: bool) -> str:
    text = out + err
    if timed_out:
        return "slow" if text.strip() else "hang"
    if "Traceback (most recent call last)" in text:
        return "traceback"
    if "╭" in text or ("Usage: " in text and code != 0):
        return "box"
    if code == 0:
        return "ok"
    if code == 1 and "internal error" in text:
        return "internal"
    lines = [line for line in err.splitlines() if line.startswith("error: ")]
    if code == 2 and len(lines) == 1:
        return "refused"
    return "other"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--budget", type=float, default=900.0, help="seconds in all")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per case")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    commands = _commands()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("SDL_", "WAYLAND"))}
    env.update(PYTHONPATH=str(ROOT / "src"), DISPLAY=":87", COLUMNS="100")
    counts: Counter[str] = Counter()
    per_command: dict[str, Counter[str]] = {}
    bad: list[dict[str, Any]] = []
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="irlkit-fuzz-") as tmp:
        folder = Path(tmp)
        _seed_folder(folder, env)
        before = _digest(folder)
        for _ in range(args.cases):
            if time.monotonic() - t0 > args.budget:
                break
            path, cmd = commands[int(rng.integers(len(commands)))]
            argv = _case(path, cmd, rng)
            timed_out = False
            try:
                proc = subprocess.run(
                    [sys.executable, "-c", "from irlkit.cli import main; main()", *argv],
                    cwd=folder, env=env, capture_output=True, text=True,
                    timeout=args.timeout, stdin=subprocess.DEVNULL,
                )  # fmt: skip
                code, out, err = proc.returncode, proc.stdout, proc.stderr
            except subprocess.TimeoutExpired as exc:
                timed_out, code = True, None
                out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else exc.stdout or ""
                err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else exc.stderr or ""
            kind = _classify(code, out, err, timed_out)
            after = _digest(folder)
            lost = [k for k in USER_FILES if after[k] != before[k]]
            counts[kind] += 1
            per_command.setdefault(" ".join(path), Counter())[kind] += 1
            if lost:
                counts["lost"] += 1
            if kind not in ("ok", "refused", "slow") or lost:
                tail = (err or out).strip().splitlines()[-3:]
                bad.append({"argv": argv, "kind": kind, "lost": lost, "tail": tail})
    report = {
        "cases": sum(v for k, v in counts.items() if k != "lost"),
        "seconds": round(time.monotonic() - t0, 1),
        "counts": {k: counts.get(k, 0) for k in KINDS},
        "per_command": {k: dict(v) for k, v in sorted(per_command.items())},
        "not_ok": bad,
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
