"""imitation 1.0.1's MCE IRL, AIRL and GAIL on the bench's own demonstrations (``docs/peers.md``).

Run it with the peers' own Python (``make peers`` makes ``.peers-venv``: imitation pins
gymnasium 0.29, so it cannot share irlkit's environment); it never imports irlkit::

    irlkit bench --task gridworld --task seals-cartpole ... --save-demos runs/peers
    .peers-venv/bin/python benchmarks/peers/run_peers.py runs/peers --steps 100000
    irlkit bench --task gridworld --task seals-cartpole ... --peers runs/peers

Each folder ``runs/peers/KEY/`` (written by ``--save-demos``: ``demos.npz``, ``task.npz``,
``cell.json``) gets one file per peer method that runs on its task, read back without pickle:

- a finite task: ``imitation-mce.npz``, imitation's tabular MCE IRL (``MCEIRL`` on a
  ``seals`` ``TabularModelPOMDP`` of the task's transitions, its observation matrix the task's
  features, a linear reward net over them, the task's discount, the demonstrations' length as
  its horizon); ``reward``: the net's reward of each state;
- a fixed-horizon task (seals' MountainCar and CartPole, run in seals' own env):
  ``imitation-airl.npz``, AIRL with a state-only reward net (``BasicShapedRewardNet`` without
  the action: the form its authors show transfers), ``reward``: that net's base reward g(s) on
  the planner grid's nodes (these envs observe their state), and the generator's policy;
  ``imitation-gail.npz``, GAIL, its policy only (no reusable reward). Both train PPO for
  ``--steps`` environment steps with the hyperparameters of imitation's own documentation
  (AIRL's and GAIL's examples on seals' CartPole); a policy is written as its MLP's layers
  (``policy_w0``, ``policy_b0``, ...: tanh between layers, the largest output the action).

``--shard K/N`` takes every N-th folder from the K-th, for N processes at once (as
``benchmarks/peers/side_by_side.py --workers N`` runs it).

torch and BLAS run one thread (``torch.set_num_threads(1)``, ``OMP_NUM_THREADS=1``). Every
file holds ``meta`` (JSON text): the peer, the versions, the settings, the budget, the wall
time of the fit (``fit_seconds``) and the cell's coordinates. The last line printed is one JSON
object: every file written with its peer, cell, budget and fit time.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import zlib  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

FORMAT = "irlkit-peer-1"
#: imitation's documented AIRL example (seals' CartPole): PPO's and the trainer's settings.
AIRL_PPO = dict(
    batch_size=64,
    ent_coef=0.0,
    learning_rate=0.0005,
    gamma=0.95,
    clip_range=0.1,
    vf_coef=0.1,
    n_epochs=5,
)
AIRL_TRAINER = dict(
    demo_batch_size=2048, gen_replay_buffer_capacity=512, n_disc_updates_per_round=16
)
#: imitation's documented GAIL example (seals' CartPole).
GAIL_PPO = dict(batch_size=64, ent_coef=0.0, learning_rate=0.0004, gamma=0.95, n_epochs=5)
GAIL_TRAINER = dict(
    demo_batch_size=1024, gen_replay_buffer_capacity=512, n_disc_updates_per_round=8
)
N_ENVS = 8
#: imitation's MCE IRL: Adam at 0.01 (its default and its tutorial's), at most this many steps.
MCE_LR = 0.01
MCE_MAX_ITER = 1000


def versions() -> dict[str, str]:
    import gymnasium
    import imitation
    import seals
    import stable_baselines3
    import torch

    return {
        "imitation": imitation.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "seals": getattr(seals, "__version__", "0.2.1"),
        "numpy": np.__version__,
    }


def read_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k != "infos"}


def trajectories(path: Path, integer_obs: bool) -> list[Any]:
    """The episodes of an npz in imitation's layout as imitation ``Trajectory`` objects."""
    from imitation.data.types import Trajectory

    z = read_npz(path)
    cuts = np.concatenate([[0], z["indices"], [len(z["acts"])]]).astype(np.int64)
    out = []
    for k in range(len(cuts) - 1):
        a, b = int(cuts[k]), int(cuts[k + 1])
        obs = z["obs"][a + k : b + k + 1]
        obs = obs.astype(np.int64) if integer_obs else obs.astype(np.float32)
        acts = z["acts"][a:b].astype(np.int64)
        out.append(Trajectory(obs=obs, acts=acts, infos=None, terminal=bool(z["terminal"][k])))
    return out


def write(path: Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    """``path`` written under a temporary name and renamed: never half-written."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        np.savez_compressed(fh, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
    os.replace(tmp, path)


def cell_seed(cell: dict[str, Any], method: str) -> int:
    text = json.dumps([cell["seed"], cell["cell"], method], sort_keys=True)
    return zlib.crc32(text.encode()) & 0x7FFFFFFF


def run_mce(
    folder: Path, cell: dict[str, Any], max_iter: int = MCE_MAX_ITER
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    import torch as th
    from imitation.algorithms.mce_irl import MCEIRL
    from imitation.rewards.reward_nets import BasicRewardNet
    from seals.base_envs import TabularModelPOMDP

    task = read_npz(folder / "task.npz")
    seed = cell_seed(cell, "mce")
    th.manual_seed(seed)
    P = task["P"]  # (A, S, S); imitation's is (S, A, S)
    features = task["features"].astype(np.float32)
    horizon, gamma = int(task["horizon"]), float(task["gamma"])
    demos = trajectories(folder / "demos.npz", integer_obs=True)
    t0 = time.perf_counter()
    env = TabularModelPOMDP(
        transition_matrix=np.transpose(P, (1, 0, 2)),
        observation_matrix=features,
        reward_matrix=np.zeros(P.shape[1]),
        horizon=horizon,
        initial_state_dist=task["initial"],
    )
    net = BasicRewardNet(env.observation_space, env.action_space, hid_sizes=[], use_action=False)
    mce = MCEIRL(
        demos,
        env,
        net,
        rng=np.random.default_rng(seed),
        discount=gamma,
        optimizer_kwargs={"lr": MCE_LR},
        log_interval=None,
    )
    mce.train(max_iter=max_iter)
    with th.no_grad():
        reward = net(th.as_tensor(features), None, None, None).numpy().astype(np.float64)
    seconds = time.perf_counter() - t0
    settings = {
        "reward_net": "BasicRewardNet, linear (hid_sizes=[]), state only",
        "observation_matrix": "the task's features",
        "horizon": horizon,
        "discount": gamma,
        "optimizer": f"Adam, lr {MCE_LR}",
        "max_iter": max_iter,
        "linf_eps": mce.linf_eps,
        "grad_l2_eps": mce.grad_l2_eps,
        "seed": seed,
    }
    meta = {"peer": "imitation-mce", "settings": settings}
    meta["budget"] = f"at most {max_iter:,} iterations"
    meta["fit_seconds"] = seconds
    return meta, {"reward": reward}


def _policy_arrays(policy: Any) -> dict[str, np.ndarray]:
    """PPO's actor as layers: ``mlp_extractor.policy_net`` (Linear, Tanh, ...) then
    ``action_net``; refused if it is not that shape (a Flatten extractor, tanh between)."""
    import torch as th

    mods = [*policy.mlp_extractor.policy_net, policy.action_net]
    linears = [m for m in mods if isinstance(m, th.nn.Linear)]
    acts = [m for m in mods if not isinstance(m, th.nn.Linear)]
    if not all(isinstance(m, th.nn.Tanh) for m in acts) or len(acts) != len(linears) - 1:
        raise SystemExit(f"error: PPO's actor is not a tanh MLP: {mods}")
    if type(policy.features_extractor).__name__ != "FlattenExtractor":
        raise SystemExit("error: PPO's features extractor is not a Flatten one")
    out = {}
    for i, lin in enumerate(linears):
        out[f"policy_w{i}"] = lin.weight.detach().numpy().astype(np.float32)
        out[f"policy_b{i}"] = lin.bias.detach().numpy().astype(np.float32)
    return out


def run_adversarial(
    folder: Path, cell: dict[str, Any], method: str, steps: int, n_envs: int = N_ENVS
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """AIRL (state-only shaped reward net) or GAIL with PPO in seals' own env."""
    import torch as th
    from imitation.algorithms.adversarial.airl import AIRL
    from imitation.algorithms.adversarial.gail import GAIL
    from imitation.data.wrappers import RolloutInfoWrapper
    from imitation.rewards.reward_nets import BasicRewardNet, BasicShapedRewardNet
    from imitation.util import logger as imit_logger
    from imitation.util.networks import RunningNorm
    from imitation.util.util import make_vec_env
    from stable_baselines3 import PPO
    from stable_baselines3.ppo import MlpPolicy

    seed = cell_seed(cell, method)
    th.manual_seed(seed)
    rng = np.random.default_rng(seed)
    demos = trajectories(folder / "demos.npz", integer_obs=False)
    t0 = time.perf_counter()
    venv = make_vec_env(
        cell["gym_id"],
        rng=rng,
        n_envs=n_envs,
        post_wrappers=[lambda env, _: RolloutInfoWrapper(env)],
    )
    ppo_kw, trainer_kw = (AIRL_PPO, AIRL_TRAINER) if method == "airl" else (GAIL_PPO, GAIL_TRAINER)
    learner = PPO(env=venv, policy=MlpPolicy, seed=seed, device="cpu", **ppo_kw)
    if method == "airl":
        net: Any = BasicShapedRewardNet(
            venv.observation_space,
            venv.action_space,
            use_action=False,
            discount_factor=ppo_kw["gamma"],
            normalize_input_layer=RunningNorm,
        )
        cls: Any = AIRL
    else:
        net = BasicRewardNet(
            venv.observation_space, venv.action_space, normalize_input_layer=RunningNorm
        )
        cls = GAIL
    log = imit_logger.configure(tempfile.mkdtemp(prefix="peers-log-"), format_strs=[])
    trainer = cls(
        demonstrations=demos,
        venv=venv,
        gen_algo=learner,
        reward_net=net,
        custom_logger=log,
        **trainer_kw,
    )
    trainer.train(steps)
    seconds = time.perf_counter() - t0
    arrays = _policy_arrays(learner.policy)
    if method == "airl":
        nodes = read_npz(folder / "task.npz")["nodes"].astype(np.float32)
        base = net.base
        base.eval()
        with th.no_grad():
            g = base(th.as_tensor(nodes), None, None, None).numpy().astype(np.float64)
        arrays["reward"] = g
    settings = {
        "ppo": {**ppo_kw, "n_steps": learner.n_steps, "policy": "MlpPolicy (64, 64, tanh)"},
        "trainer": trainer_kw,
        "n_envs": n_envs,
        "gen_train_timesteps": trainer.gen_train_timesteps,
        "reward_net": (
            "BasicShapedRewardNet, state only (use_action=False), RunningNorm input"
            if method == "airl"
            else "BasicRewardNet (state and action), RunningNorm input"
        ),
        "judged": "reward g(s) on the planner's nodes, and the policy"
        if method == "airl"
        else "the policy (greedy: its most probable action)",
        "seed": seed,
    }
    meta = {
        "peer": f"imitation-{method}",
        "settings": settings,
        "budget": f"{steps:,} env steps",
        "budget_steps": steps,
        "env_steps": int(learner.num_timesteps),
        "fit_seconds": seconds,
    }
    venv.close()
    return meta, arrays


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folder", type=Path, help="what irlkit bench --save-demos wrote")
    parser.add_argument("--steps", type=int, default=100_000, help="AIRL's and GAIL's env steps")
    parser.add_argument("--methods", default="mce,airl,gail", help="comma list of mce,airl,gail")
    parser.add_argument("--mce-iter", type=int, default=MCE_MAX_ITER, help="MCE's steps at most")
    parser.add_argument("--n-envs", type=int, default=N_ENVS, help="seals envs PPO steps at once")
    parser.add_argument("--only", default="", help="only the folders whose name holds this")
    parser.add_argument(
        "--shard", default="0/1", help="K/N: every N-th folder from the K-th (N processes at once)"
    )
    args = parser.parse_args(argv)
    try:
        k, n = (int(x) for x in args.shard.split("/"))
        if not 0 <= k < n:
            raise ValueError
    except ValueError:
        parser.error(f"--shard must be K/N with 0 <= K < N; got {args.shard!r}")
    methods = [m for m in args.methods.split(",") if m]
    bad = [m for m in methods if m not in ("mce", "airl", "gail")]
    if bad or not methods:
        parser.error(f"--methods: unknown {bad}; known: mce, airl, gail")
    if args.steps < 1:
        parser.error(f"--steps must be >= 1; got {args.steps}")
    import torch

    torch.set_num_threads(1)
    folders = sorted(
        p.parent for p in args.folder.glob("*/cell.json") if args.only in p.parent.name
    )[k::n]
    if not folders:
        parser.error(f"{args.folder}: no KEY/cell.json (write them with irlkit bench --save-demos)")
    made = []
    info = versions()
    for folder in folders:
        cell = json.loads((folder / "cell.json").read_text())
        if cell.get("format") != FORMAT:
            raise SystemExit(f"error: {folder / 'cell.json'}: format is not {FORMAT!r}")
        todo = ["mce"] if cell["kind"] == "finite" else ["airl", "gail"]
        if cell["kind"] != "finite" and not cell.get("fixed_horizon"):
            todo = []
        for method in [m for m in todo if m in methods]:
            if method == "mce":
                meta, arrays = run_mce(folder, cell, args.mce_iter)
            else:
                meta, arrays = run_adversarial(folder, cell, method, args.steps, args.n_envs)
            meta.update(format=FORMAT, version=info, cell=cell["cell"], gym_id=cell.get("gym_id"))
            out = folder / f"{meta['peer']}.npz"
            write(out, meta, arrays)
            made.append(
                {
                    "file": str(out),
                    "peer": meta["peer"],
                    **cell["cell"],
                    "budget": meta["budget"],
                    "fit_seconds": meta["fit_seconds"],
                }
            )
            print(f"{out}: {meta['budget']}, fit {meta['fit_seconds']:.1f} s", file=sys.stderr)
    print(json.dumps({"written": made, "versions": info}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
