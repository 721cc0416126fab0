"""How fast a person must press keys in `irlkit record`, at Gymnasium's render fps and at the
recorder's default speed (irlkit.data.recording.PLAY_FPS).

The strategy a person finds (push with the motion on MountainCar, torque along the lower link's
swing on Acrobot) is played without noise from 100 seeded starts; printed per task: the mean
episode length, the median number of steps one key is held before the next change, and what
that is in seconds at each speed, beside the frames a 0.25 s reaction takes.

    python scripts/record_speed.py
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from irlkit.data.recording import PLAY_FPS

POLICIES = {
    "MountainCar-v0": lambda obs: 2 if obs[1] >= 0 else 0,
    "Acrobot-v1": lambda obs: 2 if obs[5] >= 0 else 0,
}


def main(starts: int = 100, reaction: float = 0.25) -> None:
    for env_id, policy in POLICIES.items():
        env = gym.make(env_id)
        lengths, holds = [], []
        for seed in range(starts):
            obs, _ = env.reset(seed=seed)
            acts = []
            while True:
                acts.append(policy(obs))
                obs, _, term, trunc, _ = env.step(acts[-1])
                if term or trunc:
                    break
            lengths.append(len(acts))
            a = np.asarray(acts)
            change = np.flatnonzero(np.diff(a) != 0) + 1
            holds += list(np.diff(np.r_[0, change, len(a)]))
        hold = float(np.median(holds))
        print(f"{env_id}: mean episode {np.mean(lengths):.1f} steps, a key held {hold:g} steps")
        render = int(env.metadata["render_fps"])
        for name, fps in (("render fps", render), ("irlkit record default", PLAY_FPS[env_id])):
            print(
                f"  {name} {fps}: a key change every {hold / fps:.2f} s, a {reaction} s "
                f"reaction is {reaction * fps:g} frames, the time limit "
                f"{env.spec.max_episode_steps / fps:.1f} s"  # type: ignore[union-attr]
            )


if __name__ == "__main__":
    main()
