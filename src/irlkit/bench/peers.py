"""Peers in the bench: another library's methods fitted on the bench's own demonstrations and
judged exactly as irlkit's (``irlkit bench --save-demos DIR``, then ``--peers DIR``).

``irlkit bench --save-demos DIR`` (:func:`irlkit.bench.peer_demos.save_demonstrations`)
writes, for every ``(task, demonstrator, size, seed)`` of a config whose task a peer supports
(:func:`peer_supported`: the finite tasks and the fixed-horizon tasks of :data:`PEER_ENVS`), a
folder ``DIR/KEY/`` (:func:`demos_key`) holding

- ``demos.npz``: the very demonstrations the bench's cells fit on (the same derived seed), in
  imitation's npz layout (:func:`irlkit.data.save_demonstrations`);
- ``task.npz``: what a peer needs of the task without irlkit: a finite task's transitions
  ``P`` ``(A, S, S)``, ``features``, ``initial``, ``gamma`` and ``horizon`` (the episodes'
  length); a continuous task's planner grid (``nodes`` ``(N, n)``, ``low``, ``high``,
  ``shape``) on which a peer writes its reward;
- ``cell.json``: the coordinates, the task's kind, discount, horizon and the Gymnasium id of
  the peer's own env (seals').

A peer writes ``DIR/KEY/PEER.npz`` (``benchmarks/peers/run_peers.py`` writes imitation 1.0.1's
``imitation-mce``, ``imitation-airl``, ``imitation-gail``), read without pickle: ``meta`` (JSON
text: :data:`FORMAT`, the peer, its version and settings, its budget, its fit's wall time and
the cell's coordinates) and either ``reward`` (values on the finite states ``(S,)``, or on the
planner grid's nodes ``(N,)``, interpolated between them as the planner interpolates) or a
policy (``policy_w0``, ``policy_b0``, ...: a tanh MLP whose largest output is the action, its
input the observation in float32), or both. With ``--peers DIR`` every such file whose
coordinates are the config's becomes a cell ``peer-PEER`` (:func:`peer_cells`), judged by the
cell's judge from the same starts beside the same nulls and clone: a reward as any method's
(planner, true return, gap closed with its interval, EPIC, transfer), a policy by its own true
return here and under the changed dynamics (:func:`judge_policy`).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from irlkit.bench.config import BenchConfig, Cell
from irlkit.envs.base import FloatArray, IntArray
from irlkit.tasks import ContinuousTask, FiniteTask

__all__ = [
    "FORMAT",
    "PEER_ENVS",
    "PeerFile",
    "demos_key",
    "judge_policy",
    "load_peer",
    "mlp_policy",
    "peer_cells",
    "peer_supported",
    "planner_grid",
    "run_peer_cell",
    "task_arrays",
]

FORMAT = "irlkit-peer-1"
#: The fixed-horizon tasks a peer runs in its own env, and that env's Gymnasium id (seals').
PEER_ENVS = {"seals-mountaincar": "seals/MountainCar-v0", "seals-cartpole": "seals/CartPole-v0"}
#: A peer cell's method: this prefix and the peer's name.
PREFIX = "peer-"
_NAME = re.compile(r"^[a-z0-9][a-z0-9-]*$")

Task = ContinuousTask | FiniteTask


def peer_supported(task: Task) -> bool:
    """Whether a peer runs on ``task``: a finite task, or a task of :data:`PEER_ENVS`."""
    return isinstance(task, FiniteTask) or task.name in PEER_ENVS


def demos_key(cell: Cell) -> str:
    """The folder of a cell's demonstrations: its key without the method."""
    return cell.key.rsplit("--", 1)[0]


def planner_grid(task: ContinuousTask) -> Any:
    """The grid of the task's planner (:class:`irlkit.planning.grid.Grid`): the nodes the judge
    plans on, with the box and wrap :meth:`~irlkit.planning.GridModel.build` gives them."""
    from irlkit.envs.base import periodic_dims
    from irlkit.planning.grid import Grid

    spec, env = task.planner, task.env
    lo = np.asarray(env.state_low if spec.low is None else spec.low, dtype=np.float64)
    hi = np.asarray(env.state_high if spec.high is None else spec.high, dtype=np.float64)
    return Grid(lo, hi, tuple(spec.grid_shape), np.asarray(periodic_dims(env), dtype=bool))


def task_arrays(task: Task, demos: Any) -> dict[str, Any]:
    """``task.npz``'s arrays (module docstring) for ``task`` and its ``demos``."""
    if isinstance(task, FiniteTask):
        mdp = task.mdp
        initial = mdp.initial if mdp.initial is not None else np.full(mdp.n_states, 1.0)
        return {
            "P": np.asarray(mdp.P, dtype=np.float64),
            "features": task.features,
            "initial": np.asarray(initial, dtype=np.float64) / float(np.sum(initial)),
            "gamma": np.float64(mdp.gamma),
            "horizon": np.int64(len(demos[0])),
        }
    grid = planner_grid(task)
    return {
        "nodes": grid.nodes(),
        "low": grid.low,
        "high": grid.high,
        "shape": np.asarray(grid.shape, dtype=np.int64),
    }


def coordinates(cell: Cell) -> dict[str, Any]:
    return {
        "task": cell.task,
        "demonstrator": cell.demonstrator,
        "n_episodes": cell.n_episodes,
        "seed": cell.seed,
    }


@dataclass(frozen=True)
class PeerFile:
    """One peer's output for one cell: its ``meta`` and its arrays (``reward``, ``policy_*``)."""

    path: Path
    meta: dict[str, Any]
    arrays: dict[str, Any]

    @property
    def name(self) -> str:
        return str(self.meta["peer"])

    @property
    def cell(self) -> Cell:
        c = self.meta["cell"]
        return Cell(c["task"], c["demonstrator"], int(c["n_episodes"]), int(c["seed"]), "")

    def policy_layers(self) -> list[tuple[FloatArray, FloatArray]]:
        n = sum(1 for k in self.arrays if k.startswith("policy_w"))
        return [(self.arrays[f"policy_w{i}"], self.arrays[f"policy_b{i}"]) for i in range(n)]


def _fail(path: Path, what: str) -> ValueError:
    return ValueError(f"{path}: {what}")


def load_peer(path: str | Path, task: Task | None = None) -> PeerFile:
    """Read and check a peer file (module docstring); with ``task``, check its arrays against
    the task's states or planner nodes. ``ValueError`` naming the file and the field."""
    from irlkit._io import read_npz

    path = Path(path)
    arrays = read_npz(path)
    if "meta" not in arrays:
        raise _fail(path, "no 'meta' array (not a peer file)")
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except ValueError as exc:
        raise _fail(path, f"'meta' is not JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise _fail(path, f"meta.format must be {FORMAT!r}")
    for name in ("peer", "version", "settings", "budget", "fit_seconds", "cell"):
        if name not in meta:
            raise _fail(path, f"meta has no {name!r}")
    if not isinstance(meta["peer"], str) or not _NAME.match(meta["peer"]):
        raise _fail(
            path, f"meta.peer must be lower-case letters, digits and '-'; got {meta['peer']!r}"
        )
    cell = meta["cell"]
    if not isinstance(cell, dict):
        raise _fail(path, f"meta.cell must be an object; got {type(cell).__name__}")
    missing = [k for k in ("task", "demonstrator", "n_episodes", "seed") if k not in cell]
    if missing:
        raise _fail(path, f"meta.cell has no {missing}")
    peer = PeerFile(path, meta, arrays)
    if "reward" not in arrays and "policy_w0" not in arrays:
        raise _fail(path, "holds neither 'reward' nor a policy ('policy_w0', ...)")
    for k, v in arrays.items():
        if not np.all(np.isfinite(np.asarray(v, dtype=np.float64))):
            raise _fail(path, f"{k!r} has values that are not finite")
    if task is not None:
        _check_shapes(peer, task)
    return peer


def _check_shapes(peer: PeerFile, task: Task) -> None:
    path, a = peer.path, peer.arrays
    if isinstance(task, FiniteTask):
        want = (task.mdp.n_states,)
        if "reward" not in a:
            raise _fail(path, "a finite task's peer file needs 'reward' (one value per state)")
    else:
        want = (planner_grid(task).n_nodes,)
    if "reward" in a and a["reward"].shape != want:
        raise _fail(
            path,
            f"'reward' has shape {a['reward'].shape}; task {task.name!r} needs {want} (its "
            f"{'states' if isinstance(task, FiniteTask) else 'planner nodes'})",
        )
    if "policy_w0" in a:
        if isinstance(task, FiniteTask):
            raise _fail(path, "a policy is judged on a continuous task only")
        layers = peer.policy_layers()
        n_obs = task.env.state_to_obs(task.env.state_low.reshape(1, -1)).shape[1]
        shapes = [w.shape for w, _ in layers] + [b.shape for _, b in layers]
        if any(len(s) != 2 for s in shapes[: len(layers)]) or any(
            layers[i][1].shape != (layers[i][0].shape[0],) for i in range(len(layers))
        ):
            raise _fail(path, f"the policy's layers have shapes {shapes}: not an MLP")
        if layers[0][0].shape[1] != n_obs or layers[-1][0].shape[0] != task.env.n_actions:
            raise _fail(
                path,
                f"the policy maps {layers[0][0].shape[1]} inputs to {layers[-1][0].shape[0]} "
                f"actions; task {task.name!r} has {n_obs} and {task.env.n_actions}",
            )


def peer_cells(
    config: BenchConfig, cells: list[Cell], load_task: Callable[[str], Task]
) -> list[Cell]:
    """The cells of the peer files under ``config.peers`` whose coordinates are among ``cells``
    (each checked against its task, ``load_task(name)``: :func:`load_peer`), one per file, in
    the order of ``cells``. ``ValueError`` when the folder is missing or no file matches."""
    root = Path(str(config.peers))
    if not root.is_dir():
        raise ValueError(f"--peers {root}: no such folder")
    wanted = {demos_key(c) for c in cells}
    out: list[Cell] = []
    for path in sorted(root.glob("*/*.npz")):
        if path.name in ("demos.npz", "task.npz"):
            continue
        head = load_peer(path)
        c = head.cell
        if demos_key(c) not in wanted:
            continue
        load_peer(path, load_task(c.task))
        out.append(Cell(c.task, c.demonstrator, c.n_episodes, c.seed, PREFIX + head.name))
    if not out:
        raise ValueError(f"--peers {root}: no peer file is of a cell of this bench")
    order = {demos_key(c): i for i, c in enumerate(cells)}
    return sorted(out, key=lambda c: (order[demos_key(c)], c.method))


def grid_reward(grid: Any, values: FloatArray) -> Callable[[FloatArray], FloatArray]:
    """A state reward from values on the grid's nodes, interpolated as the planner does."""
    v = np.asarray(values, dtype=np.float64)
    return lambda states: grid.interpolate(v, np.asarray(states, dtype=np.float64))


def mlp_policy(
    layers: list[tuple[FloatArray, FloatArray]], obs: Callable[[FloatArray], FloatArray]
) -> Callable[[FloatArray], IntArray]:
    """A batched greedy policy from a tanh MLP's ``(weight (out, in), bias (out,))`` layers,
    evaluated in float32 on ``obs(states)``: the action of the largest output."""
    w = [(np.asarray(a, np.float32), np.asarray(b, np.float32)) for a, b in layers]

    def act(states: FloatArray) -> IntArray:
        h = np.asarray(obs(np.asarray(states)), dtype=np.float32)
        for i, (a, b) in enumerate(w):
            h = h @ a.T + b
            if i < len(w) - 1:
                h = np.tanh(h)
        return np.argmax(h, axis=1).astype(np.int64)

    return act


def judge_policy(judge: Any, policy: Callable[[FloatArray], IntArray], clone: Any = None) -> Any:
    """A continuous judge's :class:`~irlkit.bench.judge.Judgement` of a policy (a peer that
    yields no reusable reward): its own true return from the judge's starts, here and under the
    changed dynamics, beside the judge's nulls; no EPIC."""
    from irlkit.bench.judge import BOOTSTRAP_INTERVAL, Judgement

    scores = {
        "method": judge.score(judge.here.run(policy)),
        "optimum": judge.score(judge.optimum),
        "constant": judge.score(judge.constant),
    }
    scores.update({k: judge.score(v) for k, v in judge.nulls.items()})
    if clone is not None:
        scores["clone"] = judge.score(judge.here.run(clone))
    transfer = {}
    if judge.there is not None:
        transfer["method"] = judge.score(judge.there.run(policy), True)
        transfer["optimum"] = judge.score(judge.there_optimum, True)
        transfer["constant"] = judge.score(judge.there_constant, True)
        if clone is not None:
            transfer["clone"] = judge.score(judge.there.run(clone), True)
    rnd = [scores[k].gap.estimate for k in scores if k.startswith("random_")]
    return Judgement(
        task=judge.task.name,
        kind="continuous",
        interval=BOOTSTRAP_INTERVAL,
        level=judge.level,
        scores=scores,
        transfer=transfer,
        random_gap_mean=float(np.mean(rnd)) if rnd else None,
    )


def _peer_path(root: str, cell: Cell) -> Path:
    return Path(root) / demos_key(cell) / f"{cell.method[len(PREFIX) :]}.npz"


def run_peer_cell(job: Any, task: Task, judge: Any, cloned: Any) -> dict[str, Any]:
    """The judged part of a peer cell's metrics (``status``, ``judgement``, ``peer``: the file's
    meta; ``policy_judgement`` too where a reward file also holds the peer's policy)."""
    peer = load_peer(_peer_path(str(job.peers), job.cell), task)
    out: dict[str, Any] = {"status": "ok", "error": None, "peer": peer.meta}
    a = peer.arrays
    policy = None
    if "policy_w0" in a and isinstance(task, ContinuousTask):
        policy = mlp_policy(peer.policy_layers(), task.env.state_to_obs)
    if "reward" in a:
        reward: Any = a["reward"]
        if isinstance(task, ContinuousTask):
            reward = grid_reward(planner_grid(task), a["reward"])
        out["judgement"] = judge.judge(reward, cloned).to_dict()
        if policy is not None:
            out["policy_judgement"] = judge_policy(judge, policy).to_dict()
    else:
        assert policy is not None
        out["judgement"] = judge_policy(judge, policy, cloned).to_dict()
    return out
