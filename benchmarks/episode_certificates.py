"""How often an experiment's episodes could be stopped early by an exact certificate.

Runs ``irlkit run ARGS...`` (e.g. ``mountaincar``, ``acrobot --quick``) with an observer on every
episode loop (:func:`irlkit.envs.run_episodes`: the re-optimised and expert policies' episodes,
and the improved policies' of the recovered, negated and random rewards) and counts, per loop,
the episode steps (rows) that end in

- ``fixed``: a state bit-identical to the one stepped from, not terminal. With a deterministic
  policy on a deterministic env the episode then repeats that step to the time limit, so its
  success (False), length (the limit) and return (the same reward every step) are known;
- ``repeat``: a state bit-identical to any earlier state of the same episode (an exact cycle,
  the same certificate with a longer period; ``fixed`` steps are counted here too);
- ``unreachable`` (MountainCar only): a state from which no sequence of actions reaches the
  flag within the steps left, by the kinematic bound ``v' <= min(v + 0.0035, 0.07)``,
  ``x' <= x + v'`` (with a 1e-9 margin). Every remaining step then pays -1 and the episode is
  cut at the limit.

A certified step spares the policy calls of the rest of its episode; the improved policies'
calls are the expensive ones (rollouts of the expert from every successor). The counts are
printed as one JSON object; the run folder goes to a temporary directory.

    python benchmarks/episode_certificates.py mountaincar
    python benchmarks/episode_certificates.py acrobot --quick
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

import irlkit.evaluation as evaluation
from irlkit.envs import MountainCar


def _unreachable(states: np.ndarray, steps_left: int) -> np.ndarray:
    """True where the flag (position 0.5) is out of reach within ``steps_left`` steps."""
    x, v = states[:, 0].copy(), states[:, 1].copy()
    for _ in range(steps_left):
        v = np.minimum(0.07, v + 0.0035)
        x = x + v
    return x < 0.5 - 1e-9


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    inner = evaluation.run_episodes

    def run_episodes(env: Any, policy: Any, starts: Any, **kw: Any) -> Any:
        loop = "improved" if isinstance(policy, evaluation._ImprovedPolicies) else "behaviour"
        user = kw.get("on_step")
        limit = kw.get("max_steps") or env.max_episode_steps
        seen: dict[int, set[bytes]] = defaultdict(set)
        step = [0]
        c = counts[loop]
        keys = ("rows", "fixed", "repeat") + (
            ("unreachable",) if isinstance(env, MountainCar) else ()
        )
        for key in keys:
            c[key] += 0  # every count present, zeros included

        def observe(live: Any, states: Any, actions: Any, res: Any) -> None:
            step[0] += 1
            term = np.asarray(res.terminated, dtype=bool)
            nxt = np.asarray(res.next_states)
            c["rows"] += len(live)
            c["fixed"] += int(np.sum(np.all(nxt == states, axis=1) & ~term))
            for i, s, n, t in zip(live, states, nxt, term, strict=True):
                seen[int(i)].add(s.tobytes())
                if not t and n.tobytes() in seen[int(i)]:
                    c["repeat"] += 1
            if isinstance(env, MountainCar) and limit is not None:
                c["unreachable"] += int(np.sum(_unreachable(nxt[~term], limit - step[0])))
            if user is not None:
                user(live, states, actions, res)

        kw["on_step"] = observe
        return inner(env, policy, starts, **kw)

    evaluation.run_episodes = run_episodes  # type: ignore[assignment]
    from irlkit.cli import app

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        app([*(["run"] if argv[0] != "run" else []), *argv, "--out", str(Path(tmp) / "run")],
            standalone_mode=False)  # fmt: skip
    out = {loop: dict(c) for loop, c in counts.items()}
    print(json.dumps({"run": " ".join(argv), "counts": out, "seconds": time.perf_counter() - t0}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
