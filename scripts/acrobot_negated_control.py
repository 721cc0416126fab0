"""Why the negated reward's improved policy sometimes still reaches the Acrobot goal.

The recovered reward of ``irlkit run acrobot`` is the task's own in the step basis (alpha = 1 in
every cell of the 12x12 grid), so its negation pays +1 for every step before the goal. One step
of improvement over the rollout expert under it takes, at each state, the action after which the
expert needs longest (ties to the lowest action index, as the experiment's improved policies).
This runs that policy from standard starts and records at every step how many actions tie for
the best and whether the action taken is the expert's. An episode that reaches the goal through
a stretch where all three actions tie was carried there by the dynamics: from such states every
action reaches the goal in the same number of steps. It prints JSON (progress goes to standard
error), with the 95% Wilson interval of the share of episodes that reach the goal.

    python scripts/acrobot_negated_control.py [--starts 20] [--seed 1]   # about 27 min
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from irlkit.envs.acrobot import Acrobot
from irlkit.evaluation import improved_behaviours
from irlkit.experts import acrobot_expert
from irlkit.features import StepGrid
from irlkit.improve import tied_for_best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=20, help="episodes (20)")
    parser.add_argument("--seed", type=int, default=1, help="seeds the starts (1)")
    parser.add_argument("--max-steps", type=int, default=500, help="time limit (500)")
    args = parser.parse_args()
    env = Acrobot()
    expert = acrobot_expert(env, kind="rollout")
    basis = StepGrid.from_bounds((-np.pi, -np.pi), (np.pi, np.pi), 12, dims=(0, 1))
    negated = -np.ones((1, basis.n_features))
    starts = env.reset(np.random.default_rng(args.seed), args.starts)
    N, H = args.starts, args.max_steps
    length = np.zeros(N, dtype=np.int64)
    reached = np.zeros(N, dtype=bool)
    n_tied = np.full((N, H), -1)  # actions tied for the best at each step (-1: episode over)
    is_expert = np.full((N, H), -1)

    def record(
        idx: np.ndarray,
        states: np.ndarray,
        q: np.ndarray,
        actions: np.ndarray,
        terminated: np.ndarray,
    ) -> None:
        t = length[idx[0]]  # every live episode has run the same number of steps
        n_tied[idx, t] = tied_for_best(q).sum(axis=1)
        is_expert[idx, t] = actions == expert(states)
        length[idx] += 1
        reached[idx[terminated]] = True
        if t % 50 == 0:
            print(f"step {t}: {idx.size} of {N} episodes running", file=sys.stderr, flush=True)

    (result,) = improved_behaviours(
        env, expert, basis, negated, [starts], gamma=0.99, horizon=500, max_steps=H, on_step=record
    )
    out = {
        "starts": N,
        "seed": args.seed,
        "reached_goal": result.n_successes,
        "success_interval_95": list(result.success_interval(0.95)),
        "episodes": [],
    }
    for i in range(N):
        seen = n_tied[i] >= 0
        ties, same = n_tied[i][seen], is_expert[i][seen]
        run_in = 0  # steps at the end where all three actions tie
        while run_in < ties.size and ties[ties.size - 1 - run_in] == 3:
            run_in += 1
        out["episodes"].append(
            {
                "reached_goal": bool(reached[i]),
                "length": int(length[i]),
                "share_tied": float(np.mean(ties > 1)),
                "share_all_three_tied": float(np.mean(ties == 3)),
                "share_expert_action": float(np.mean(same == 1)),
                "final_all_three_tied_steps": run_in,
            }
        )
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
