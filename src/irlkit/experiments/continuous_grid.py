"""The continuous-grid experiment: NR00 section 5, trajectory-based LP IRL end to end (Fig. 5)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp
from matplotlib.figure import Figure

from irlkit import plots
from irlkit._io import atomic_write_text, check_free
from irlkit._run_folder import run_folder
from irlkit.envs.base import BatchedPolicy, FloatArray, IntArray
from irlkit.envs.continuous_grid import (
    MOVES,
    NOISE,
    STEP_SIZE,
    ContinuousGrid,
    continuous_grid_reward,
)
from irlkit.experiments._config import QuickConfig
from irlkit.experiments.report import markdown_table
from irlkit.features import GaussianGrid
from irlkit.irl.lp_trajectories import TrajectoryLPIRL
from irlkit.planning import Grid, GridModel, GridPolicy, plan
from irlkit.rewards import LinearReward

__all__ = [
    "STRICT_TOLERANCE",
    "SUMMARY_HEADER",
    "TARGET",
    "ContinuousGridConfig",
    "ContinuousGridResult",
    "disagreement",
    "disagreement_figure",
    "expected_model",
    "mean_regret",
    "noise_quadrature",
    "report_markdown",
    "reward_figure",
    "run",
    "step_with_noise",
    "summary_rows",
]

#: An action counts as optimal when its true Q is within this of the best (see ``disagreement``).
STRICT_TOLERANCE = 1e-9
#: NR00's target as the tracker states it: disagreement <= 0.10 by iteration 15.
TARGET = (15, 0.10)


def noise_quadrature(k: int) -> FloatArray:
    """``(k*k, 2)`` noise offsets: the midpoints of a ``k x k`` grid of cells of the noise square.

    Averaging successors over them is the midpoint rule for the expectation over the uniform
    noise ``U[-NOISE, NOISE]^2`` (deterministic, unlike sampled noise).
    """
    if k < 1:
        raise ValueError(f"quadrature must be >= 1 points per dimension; got {k}")
    mids = -NOISE + 2.0 * NOISE * (np.arange(k) + 0.5) / k
    return np.stack(np.meshgrid(mids, mids, indexing="ij"), axis=-1).reshape(-1, 2)


def step_with_noise(states: FloatArray, actions: IntArray, noise: FloatArray) -> FloatArray:
    """``(B, 2)``: the continuous grid's step with the noise given ``(B, 2)`` or ``(2,)``.

    The same formula as :func:`irlkit.envs.continuous_grid.continuous_grid_step`, which draws the
    noise itself: ``clip(s + STEP_SIZE * move + noise, 0, 1)``.
    """
    nxt = np.asarray(states, dtype=np.float64) + STEP_SIZE * MOVES[actions]
    nxt += noise
    np.clip(nxt, 0.0, 1.0, out=nxt)
    return nxt


def expected_model(grid_size: int, quadrature: int) -> GridModel:
    """The planner's ``grid_size x grid_size`` model with the noise integrated by quadrature.

    Each node's successor under each action is interpolated over the grid at every offset of
    :func:`noise_quadrature` and averaged: the transition rows are the expectation over the
    noise (to the quadrature's accuracy), the same for every seed.
    """
    env = ContinuousGrid()
    if grid_size < 2:
        raise ValueError(f"grid_size must be >= 2; got {grid_size}")
    grid = Grid(env.state_low, env.state_high, (grid_size, grid_size), np.zeros(2, dtype=bool))
    nodes = grid.nodes()
    N, A = grid.n_nodes, env.n_actions
    offsets = noise_quadrature(quadrature)
    rows, cols, vals = [], [], []
    for a in range(A):  # loop over actions and offsets; every node is stepped at once
        actions = np.full(N, a, dtype=np.int64)
        for off in offsets:
            idx, w = grid.weights(step_with_noise(nodes, actions, off))
            rows.append(np.repeat(a * N + np.arange(N), idx.shape[1]))
            cols.append(idx.reshape(-1))
            vals.append(w.reshape(-1) / len(offsets))
    T = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(A * N, N)
    ).tocsr()
    reward = np.tile(continuous_grid_reward(nodes), (A, 1))
    return GridModel(
        env=env, grid=grid, transitions=T, terminal_prob=np.zeros((A, N)), step_reward=reward
    )


def disagreement(q_true: FloatArray, actions: IntArray, tol: float) -> float:
    """Fraction of states where ``actions`` ``(B,)`` is not among the true optimal actions.

    ``q_true`` ``(B, A)`` holds the true optimal action values; an action is optimal at a state
    when its value is within ``tol`` of the best there (so ties count as agreement).
    """
    q = np.asarray(q_true, dtype=np.float64)
    a = np.asarray(actions, dtype=np.int64)
    if q.ndim != 2 or a.shape != (q.shape[0],):
        raise ValueError(f"q_true {q.shape} and actions {a.shape} must be (B, A) and (B,)")
    if q.shape[0] == 0:
        raise ValueError("disagreement needs at least one state")
    chosen = q[np.arange(q.shape[0]), a]
    return float(np.mean(chosen < q.max(axis=1) - tol))


def mean_regret(q_true: FloatArray, actions: IntArray) -> float:
    """Mean over states of ``max_a Q(s, a) - Q(s, actions[s])`` for ``q_true`` ``(B, A)``.

    The one-step loss of acting as ``actions`` then optimally: small where a disagreement is
    only among near-tied actions.
    """
    q = np.asarray(q_true, dtype=np.float64)
    a = np.asarray(actions, dtype=np.int64)
    if q.ndim != 2 or a.shape != (q.shape[0],) or q.shape[0] == 0:
        raise ValueError(f"q_true {q.shape} and actions {a.shape} must be (B, A) and (B,), B > 0")
    return float(np.mean(q.max(axis=1) - q[np.arange(q.shape[0]), a]))


@dataclass(frozen=True)
class ContinuousGridConfig(QuickConfig):
    """Settings of ``irlkit run continuous-grid`` (NR00 section 5 unless noted).

    Attributes:
        iterations: LP solves per run, each adding the planner's policy (NR00 Fig. 5: 25).
        trajectories: m, Monte Carlo trajectories per policy evaluation (NR00: 5000).
        horizon: steps per trajectory (NR00: 30).
        runs: independent runs (seeds ``seed``, ``seed + 1``, ...); NR00 Fig. 5 shows 5.
        gamma: discount (NR00: 0.9).
        n_centers: Gaussians per dimension of the reward basis (NR00: 15, so 225).
        sigma: the Gaussians' width, not given in NR00: the centre spacing 1/14, chosen by
            measurement (5 runs x 25 iterations: mean disagreement over the last 10 iterations
            0.016 at 1/14 against 0.027 at 0.035; 0.0167 (``GaussianGrid``'s default rule) is
            narrower than the spacing and did worse in a 12-iteration trial).
        grid_size: the planner's discretisation per dimension (NR00: 50).
        quadrature: noise points per dimension averaged in the planner's model (not in NR00;
            the midpoint rule on a ``k x k`` grid; 8 agrees with a 200x200 reference on every
            held-out state's optimal actions within ``tolerance``).
        noise_samples: if > 0, build the planner's model from this many sampled noise draws
            per node and action (:meth:`GridModel.build`, the planner's own default is 16)
            instead of the quadrature: the ablation showing why the quadrature is used.
        penalty: ``c`` of ``p(x) = min(x, c x)`` (NR00: 2).
        tolerance: an action is "optimal" when its true Q is within this of the best (ties and
            near-ties below the model's accuracy count as agreement).
        held_out: states, uniform on the unit square, where disagreement is measured.
        seed: seeds runs, held-out states and random first policies.
        common_random_numbers: evaluate every policy on the same starts and noise (variance
            reduction of ``V(pi*) - V(pi_j)``).
    """

    #: A few-second variant for CI: 2 runs of 3 iterations, 300 trajectories, 20x20 model.
    QUICK: ClassVar[dict[str, Any]] = {
        "iterations": 3,
        "trajectories": 300,
        "runs": 2,
        "grid_size": 20,
        "quadrature": 4,
        "held_out": 1000,
    }

    iterations: int = 25
    trajectories: int = 5000
    horizon: int = 30
    runs: int = 5
    gamma: float = 0.9
    n_centers: int = 15
    sigma: float = 1.0 / 14.0
    grid_size: int = 50
    quadrature: int = 8
    noise_samples: int = 0
    penalty: float = 2.0
    tolerance: float = 1e-3
    held_out: int = 5000
    seed: int = 0
    common_random_numbers: bool = True

    def __post_init__(self) -> None:
        for name in ("iterations", "trajectories", "horizon", "runs", "n_centers", "held_out"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        if self.grid_size < 2 or self.quadrature < 1:
            raise ValueError(
                f"grid_size must be >= 2 and quadrature >= 1; got {self.grid_size}, "
                f"{self.quadrature}"
            )
        if self.noise_samples < 0:
            raise ValueError(f"noise_samples must be >= 0; got {self.noise_samples}")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"gamma must be in (0, 1); got {self.gamma}")
        if not self.sigma > 0:
            raise ValueError(f"sigma must be > 0; got {self.sigma}")
        if not self.tolerance >= 0:
            raise ValueError(f"tolerance must be >= 0; got {self.tolerance}")
        if not self.penalty >= 1:
            raise ValueError(f"penalty must be >= 1; got {self.penalty}")


@dataclass
class ContinuousGridResult:
    """What the run produced: metrics, the last run's reward weights, and the run folder."""

    metrics: dict[str, Any]
    alpha: FloatArray
    out: Path | None = None
    runs: list[dict[str, Any]] = field(default_factory=list)


def run(
    config: ContinuousGridConfig, out: Path | None = None, *, progress: bool = False
) -> ContinuousGridResult:
    """Plan the true policy, run the trajectory LP ``config.runs`` times, write the run folder."""
    check_free(out)  # before the work, not after it
    t0 = time.perf_counter()
    env = ContinuousGrid()
    if config.noise_samples > 0:
        size = (config.grid_size, config.grid_size)
        model = GridModel.build(env, size, n_samples=config.noise_samples, rng=config.seed)
    else:
        model = expected_model(config.grid_size, config.quadrature)
    true = plan(model, continuous_grid_reward, gamma=config.gamma)
    feats = GaussianGrid.from_bounds(
        (0.0, 0.0), (1.0, 1.0), config.n_centers, dims=(0, 1), sigma=config.sigma
    )
    held = np.random.default_rng([config.seed, 2]).uniform(0.0, 1.0, (config.held_out, 2))
    q_true = true.policy.q_values(held)

    def planner(reward: LinearReward) -> GridPolicy:
        return plan(model, reward, gamma=config.gamma).policy

    def score(policy: BatchedPolicy) -> dict[str, float]:
        a = policy(held)
        return {
            "disagreement": disagreement(q_true, a, config.tolerance),
            "disagreement_strict": disagreement(q_true, a, STRICT_TOLERANCE),
            "regret": mean_regret(q_true, a),
        }

    # The basis's floor: the planner's policy for the least-squares projection of the true reward.
    nodes = model.grid.nodes()
    w = np.asarray(
        np.linalg.lstsq(feats(nodes), continuous_grid_reward(nodes), rcond=None)[0],
        dtype=np.float64,
    )
    floor = score(planner(LinearReward(feats, w)))

    runs: list[dict[str, Any]] = []
    est: TrajectoryLPIRL | None = None
    for r in range(config.runs):
        est = TrajectoryLPIRL(
            gamma=config.gamma,
            horizon=config.horizon,
            n_trajectories=config.trajectories,
            n_iterations=config.iterations,
            penalty=config.penalty,
            common_random_numbers=config.common_random_numbers,
            seed=config.seed + r,
        ).fit(
            env,
            true.policy,
            feats,
            planner=planner,
            callback=lambda it, reward, pol: score(pol),
            progress=progress,
        )
        h = est.history_
        runs.append(
            {
                "seed": config.seed + r,
                "disagreement": [x["disagreement"] for x in h],
                "disagreement_strict": [x["disagreement_strict"] for x in h],
                "regret": [x["regret"] for x in h],
                "lp_objective": [x["objective"] for x in h],
                "new_policy_margin": [x["new_policy_margin"] for x in h],
                "max_violation": max(x["max_violation"] for x in h),
                "alphas_at_bound": [int(np.sum(np.abs(x["alpha"]) >= 1 - 1e-9)) for x in h],
                "alpha_sign_flips": _sign_flips(np.array([x["alpha"] for x in h])),
            }
        )
    assert est is not None
    metrics = _metrics(config, runs, floor, n_features=feats.n_features)
    metrics["seconds"] = time.perf_counter() - t0
    metrics["planner_bellman_residual"] = true.bellman_residual
    result = ContinuousGridResult(metrics=metrics, alpha=est.alpha_, runs=runs)
    if out is not None:
        result.out = _write_run(out, config, result, feats)
    return result


def _sign_flips(alphas: FloatArray) -> list[int]:
    """Per iteration ``(n_iter, d)``: basis functions whose weight changed sign since the last.

    The first entry is 0. Weights within 1e-9 of 0 count as sign 0.
    """
    signs = np.sign(np.where(np.abs(alphas) <= 1e-9, 0.0, alphas))
    return [0, *np.sum(signs[1:] != signs[:-1], axis=1).astype(int).tolist()]


def _metrics(
    config: ContinuousGridConfig,
    runs: list[dict[str, Any]],
    floor: dict[str, float],
    *,
    n_features: int,
) -> dict[str, Any]:
    dis = np.array([r["disagreement"] for r in runs])  # (runs, iterations)
    strict = np.array([r["disagreement_strict"] for r in runs])
    it, threshold = TARGET
    at = float(dis[:, it - 1].mean()) if config.iterations >= it else None
    return {
        "experiment": "continuous-grid",
        "n_states": config.held_out,
        "n_states_is": "held-out states (uniform on [0,1]^2) where disagreement is measured",
        "n_policies": config.iterations,
        "n_policies_is": "policies compared with the expert in the last LP (random + planned)",
        "n_features": n_features,
        "lp_objective": float(np.mean([r["lp_objective"][-1] for r in runs])),
        "disagreement": dis.mean(axis=0).tolist(),
        "disagreement_strict": strict.mean(axis=0).tolist(),
        "regret": np.mean([r["regret"] for r in runs], axis=0).tolist(),
        "final_disagreement": float(dis[:, -1].mean()),
        "final_disagreement_strict": float(strict[:, -1].mean()),
        "mean_disagreement_last_10": float(dis[:, -10:].mean()),
        "projected_reward_disagreement": floor["disagreement"],
        "projected_reward_disagreement_strict": floor["disagreement_strict"],
        "projected_reward_regret": floor["regret"],
        "target": {
            "iteration": it,
            "threshold": threshold,
            "mean_at_iteration": at,
            "met": None if at is None else bool(at <= threshold),
        },
        "max_violation": float(max(r["max_violation"] for r in runs)),
        "tolerance": config.tolerance,
        "strict_tolerance": STRICT_TOLERANCE,
        "runs": runs,
    }


def _write_run(
    out: Path,
    config: ContinuousGridConfig,
    result: ContinuousGridResult,
    feats: GaussianGrid,
) -> Path:
    with run_folder(out, config, experiment="continuous-grid", metrics=result.metrics) as tmp:
        figs = tmp / "figures"
        plots.save_figure(disagreement_figure(result.metrics, config), figs / "disagreement.png")
        plots.save_figure(reward_figure(feats, result.alpha), figs / "reward.png")
        atomic_write_text(tmp / "report.md", report_markdown(config, result))
    return out


def disagreement_figure(metrics: dict[str, Any], config: ContinuousGridConfig) -> Figure:
    """NR00 Fig. 5: disagreement with the true optimal policy per iteration, runs and mean."""
    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    ax = fig.subplots()
    x = np.arange(1, config.iterations + 1)
    for r in metrics["runs"]:
        ax.plot(x, r["disagreement"], color="0.6", lw=0.8)
    ax.plot(x, metrics["disagreement"], color="C0", lw=2, marker="o", ms=3, label="mean")
    ax.plot(
        x,
        metrics["disagreement_strict"],
        color="C1",
        lw=1.2,
        ls="--",
        label="mean, numerical ties only",
    )
    ax.axhline(TARGET[1], color="C3", lw=0.8, ls=":", label=f"target {TARGET[1]:.2f}")
    ax.set_xlabel("iteration")
    ax.set_ylabel("fraction of states")
    ax.set_ylim(bottom=0)
    ax.set_title(f"Disagreement with the true optimal policy ({config.runs} runs, grey)")
    ax.legend(fontsize=8)
    return fig


def reward_figure(feats: GaussianGrid, alpha: FloatArray, n: int = 100) -> Figure:
    """The true reward beside the last run's recovered reward on an ``n x n`` image."""
    u = (np.arange(n) + 0.5) / n
    xx, yy = np.meshgrid(u, u, indexing="xy")
    pts = np.stack([xx.reshape(-1), yy.reshape(-1)], axis=1)
    panels = [
        ("true reward", continuous_grid_reward(pts).reshape(n, n)),
        ("recovered reward (last run)", LinearReward(feats, alpha)(pts).reshape(n, n)),
    ]
    fig = Figure(figsize=(7.6, 3.4), layout="constrained")
    for ax, (title, img) in zip(fig.subplots(1, 2), panels, strict=True):
        im = ax.imshow(img, origin="lower", extent=(0, 1, 0, 1), cmap="viridis")
        ax.set_title(title, fontsize=10)
        fig.colorbar(im, ax=ax, shrink=0.8)
    return fig


SUMMARY_HEADER = ["iteration", "disagreement (mean)", "min", "max", "strict (mean)", "regret"]


def summary_rows(metrics: dict[str, Any]) -> list[list[str]]:
    """Rows of the printed summary: iterations 1, 5, 10, ..., and the last."""
    dis = np.array([r["disagreement"] for r in metrics["runs"]])
    n = dis.shape[1]
    shown = sorted({1, n, *range(5, n + 1, 5)})
    return [
        [
            str(i),
            f"{dis[:, i - 1].mean():.4f}",
            f"{dis[:, i - 1].min():.4f}",
            f"{dis[:, i - 1].max():.4f}",
            f"{metrics['disagreement_strict'][i - 1]:.4f}",
            f"{metrics['regret'][i - 1]:.2e}",
        ]
        for i in shown
    ]


def report_markdown(config: ContinuousGridConfig, result: ContinuousGridResult) -> str:
    """``report.md``: what was run, the figures and the metrics in plain words."""
    m = result.metrics
    tgt = m["target"]
    if tgt["met"] is None:
        verdict = f"The run has fewer than {tgt['iteration']} iterations; the target is not tested."
    else:
        verdict = (
            f"Mean disagreement at iteration {tgt['iteration']}: {tgt['mean_at_iteration']:.4f} "
            f"(target <= {tgt['threshold']:.2f}: {'met' if tgt['met'] else 'NOT met'})."
        )
    worst = int(np.argmax(m["disagreement"]))
    lines = [
        "# NR00 continuous grid world: trajectory-based LP IRL (section 5)",
        "",
        f"State in [0,1]^2, moves of {STEP_SIZE} plus U[-{NOISE}, {NOISE}]^2 noise, reward 1 in "
        f"[0.8,1]^2; gamma = {config.gamma}. Reward basis: {config.n_centers}x{config.n_centers} "
        f"Gaussians of width {config.sigma:.4g}. Each policy is evaluated by {config.trajectories} "
        f"trajectories of {config.horizon} steps from uniform starts"
        + (" (common random numbers)" if config.common_random_numbers else "")
        + f"; {config.iterations} iterations, {config.runs} runs. Planner: value iteration on a "
        f"{config.grid_size}x{config.grid_size} grid with the noise "
        + (
            f"averaged over {config.noise_samples} sampled draws per node and action"
            if config.noise_samples
            else f"integrated by a {config.quadrature}x{config.quadrature} midpoint rule"
        )
        + "; the expert and the true optimal policy are its policy for the true reward.",
        "",
        f"Disagreement: the fraction of {m['n_states']} held-out uniform states where the "
        "planner's policy for the iteration's LP reward takes an action whose true Q is more than "
        f"{config.tolerance:g} below the best ('strict': more than {STRICT_TOLERANCE:g}, so only "
        "exact ties count as agreement). Regret: the mean over those states of the true "
        "optimal Q minus the true Q of the action taken.",
        "",
        verdict,
        f"Worst mean iteration: {worst + 1} ({m['disagreement'][worst]:.4f}).",
        f"Final (iteration {config.iterations}): {m['final_disagreement']:.4f} "
        f"(strict {m['final_disagreement_strict']:.4f}). The basis's floor, the planner's policy "
        "for the least-squares projection of the true reward onto the Gaussians: "
        f"{m['projected_reward_disagreement']:.4f} "
        f"(strict {m['projected_reward_disagreement_strict']:.4f}).",
        f"Final LP objective (mean over runs): {m['lp_objective']:.4f}; largest LP violation "
        f"{m['max_violation']:.1e}. Time: {m['seconds']:.1f} s.",
        "",
        *markdown_table(SUMMARY_HEADER, summary_rows(m)),
    ]
    lines += [
        "",
        "![disagreement](figures/disagreement.png)",
        "",
        "![reward](figures/reward.png)",
        "",
    ]
    return "\n".join(lines)
