"""Files between irlkit and the real `imitation` 1.0.1, checked with imitation's own code.

Run it with a Python that has ``imitation==1.0.1`` installed (it needs torch, and pins
gymnasium 0.29, so it lives in its own virtual environment, never irlkit's)::

    python -m venv /tmp/imitation-venv
    /tmp/imitation-venv/bin/pip install torch==2.13.0 imitation==1.0.1

    # (1) the fixture irlkit's tests load: CartPole episodes saved by imitation.data.serialize.save
    /tmp/imitation-venv/bin/python scripts/imitation_interop.py write-fixture \
        tests/fixtures/imitation-1.0.1-cartpole

    # (2) a file irlkit wrote, loaded by imitation.data.serialize.load; prints one JSON object
    .venv/bin/irlkit demos generate mountaincar --out /tmp/irlkit-demos.npz --episodes 3
    /tmp/imitation-venv/bin/python scripts/imitation_interop.py load /tmp/irlkit-demos.npz

(1) writes imitation's own format (a HuggingFace ``datasets`` folder) and, beside it,
``FOLDER.json``: what the episodes hold (lengths, actions, sums), computed here from the
trajectories handed to imitation, for the test to compare with what irlkit reads back.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np


def write_fixture(folder: Path, episodes: int = 3, seed: int = 0) -> None:
    """CartPole-v1 episodes of a fixed pole-angle rule, saved with imitation 1.0.1."""
    import gymnasium as gym
    import imitation
    from imitation.data import serialize
    from imitation.data.types import TrajectoryWithRew

    env = gym.make("CartPole-v1")
    trajs = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        observations, actions, rewards, infos = [obs], [], [], []
        terminated = truncated = False
        while not (terminated or truncated):
            action = int(obs[2] > 0)  # push towards the side the pole leans to
            obs, reward, terminated, truncated, info = env.step(action)
            observations.append(obs)
            actions.append(action)
            rewards.append(float(reward))
            infos.append(dict(info))
        trajs.append(
            TrajectoryWithRew(
                obs=np.array(observations),
                acts=np.array(actions, dtype=np.int64),
                infos=np.array(infos, dtype=object),
                terminal=bool(terminated),
                rews=np.array(rewards, dtype=np.float32),
            )
        )
    if folder.exists():
        shutil.rmtree(folder)
    serialize.save(folder, trajs)
    summary = {
        "written_by": f"imitation {imitation.__version__}",
        "env_id": "CartPole-v1",
        "episodes": len(trajs),
        "lengths": [len(t) for t in trajs],
        "terminal": [bool(t.terminal) for t in trajs],
        "actions": [t.acts.tolist() for t in trajs],
        "obs_sum": [float(np.asarray(t.obs, dtype=np.float64).sum()) for t in trajs],
        "first_obs": [np.asarray(t.obs[0], dtype=np.float64).tolist() for t in trajs],
        "rews_sum": [float(t.rews.sum()) for t in trajs],
    }
    # Reload with imitation itself: the folder must round-trip before it is a fixture.
    back = serialize.load(folder)
    assert [len(t) for t in back] == summary["lengths"]
    (folder.parent / f"{folder.name}.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps({k: summary[k] for k in ("written_by", "episodes", "lengths")}))


def load(path: Path) -> None:
    """Load ``path`` with imitation 1.0.1's ``serialize.load`` and describe what it returned."""
    import warnings

    import imitation
    from imitation.data import rollout, serialize

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trajs = serialize.load(path)
    transitions = rollout.flatten_trajectories(list(trajs))
    print(
        json.dumps(
            {
                "loaded_by": f"imitation {imitation.__version__}",
                "file": str(path),
                "type": type(trajs[0]).__name__,
                "episodes": len(trajs),
                "lengths": [len(t) for t in trajs],
                "terminal": [bool(t.terminal) for t in trajs],
                "obs_shape": list(np.asarray(trajs[0].obs).shape),
                "acts_dtype": str(trajs[0].acts.dtype),
                "first_info": repr(trajs[0].infos[0]) if trajs[0].infos is not None else None,
                "flattened_transitions": len(transitions),
                "warnings": sorted({str(w.message) for w in caught}),
            }
        )
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    w = sub.add_parser("write-fixture", help="save CartPole episodes with imitation")
    w.add_argument("folder", type=Path)
    w.add_argument("--episodes", type=int, default=3)
    w.add_argument("--seed", type=int, default=0)
    ld = sub.add_parser("load", help="load an npz irlkit wrote with imitation")
    ld.add_argument("path", type=Path)
    args = parser.parse_args(argv)
    if args.command == "write-fixture":
        write_fixture(args.folder, args.episodes, args.seed)
    else:
        load(args.path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
