"""The grid-world experiment: NR00 section 3 on the 5x5 grid world, end to end (NR00 Fig. 2)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from irlkit import plots
from irlkit._io import atomic_write_text, check_free
from irlkit._run_folder import run_folder
from irlkit.envs.gridworld import DEFAULT_GAMMA, DEFAULT_NOISE, nr00_gridworld
from irlkit.experiments.report import markdown_table
from irlkit.irl.lp_finite import FiniteLPIRL, solve_finite_lp
from irlkit.mdp import FiniteMDP, value_iteration
from irlkit.metrics import expected_value_difference, maximisers, pearson, policy_agreement

__all__ = [
    "SUMMARY_HEADER",
    "GridworldConfig",
    "GridworldResult",
    "expert_policy",
    "parse_lambda",
    "report_markdown",
    "run",
    "summary_rows",
]


@dataclass(frozen=True)
class GridworldConfig:
    """Settings of ``irlkit gridworld``.

    Attributes:
        lams: the L1 weights to recover with: numbers >= 0 or ``"auto"`` (just below lambda0).
        gamma: discount (not in NR00; 0.9 by default).
        r_max: bound on |R| (not in NR00; 1 by default).
        size: side of the square grid (NR00: 5).
        noise: probability of a uniformly random move instead of the chosen one (NR00: 0.3).
        seed: seeds the expert's choice among tied optimal actions (the grid is symmetric about
            its diagonal, so several states have two optimal moves).
        sweep_points: number of lambdas in the objective/||R||_1 sweep over [0, 1.2 lambda0].
    """

    lams: tuple[str, ...] = ("0", "auto")
    gamma: float = DEFAULT_GAMMA
    r_max: float = 1.0
    size: int = 5
    noise: float = DEFAULT_NOISE
    seed: int = 0
    sweep_points: int = 25

    def __post_init__(self) -> None:
        for lam in self.lams:
            parse_lambda(lam)
        if self.r_max <= 0:
            raise ValueError(f"r_max must be > 0; got {self.r_max}")
        if self.sweep_points < 2:
            raise ValueError(f"sweep_points must be at least 2; got {self.sweep_points}")


def parse_lambda(text: str | float) -> float | str:
    """``"auto"`` or a number >= 0 (as a float); anything else is a ``ValueError``."""
    if isinstance(text, str) and text.strip().lower() == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"lambda must be 'auto' or a number >= 0; got {text!r}") from None
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"lambda must be 'auto' or a number >= 0; got {text!r}")
    return value


def expert_policy(mdp: FiniteMDP, rng: np.random.Generator) -> np.ndarray:
    """An optimal policy for the MDP's true reward, ties among optimal actions drawn by ``rng``."""
    Q = value_iteration(mdp).Q
    best = maximisers(Q)
    scores = np.where(best, rng.random(best.shape), -1.0)
    return np.argmax(scores, axis=1).astype(np.int64)


@dataclass
class GridworldResult:
    """What the run produced: metrics, per-lambda rewards, and the run folder."""

    metrics: dict[str, Any]
    rewards: dict[str, np.ndarray]
    out: Path | None = None
    sweep: dict[str, list[float]] = field(default_factory=dict)


def run(config: GridworldConfig, out: Path | None = None) -> GridworldResult:
    """Solve the grid world, recover its reward for each lambda, and write the run folder."""
    check_free(out)  # before the work, not after it
    mdp = nr00_gridworld(config.size, gamma=config.gamma, noise=config.noise)
    assert mdp.reward is not None
    rng = np.random.default_rng(config.seed)
    pi = expert_policy(mdp, rng)

    results: list[dict[str, Any]] = []
    rewards: dict[str, np.ndarray] = {}
    lambda0: float | None = None
    auto_est: FiniteLPIRL | None = None
    for text in config.lams:
        est = FiniteLPIRL(lam=parse_lambda(text), r_max=config.r_max).fit(mdp, pi)  # type: ignore[arg-type]
        if est.lambda0_ is not None:
            lambda0 = est.lambda0_
            auto_est = est
        R = est.reward_table_
        label = "auto" if est.lambda0_ is not None else f"{est.lam_:g}"
        rewards[label] = R
        goal = mdp.n_states - 1
        results.append(
            {
                "label": label,
                "lam": est.lam_,
                "policy_agreement": policy_agreement(mdp, R, pi),
                "evd": expected_value_difference(mdp, R, pi),
                "evd_worst_tie": expected_value_difference(mdp, R, pi, ties="worst"),
                "pearson_true": pearson(R, mdp.reward),
                "max_violation": est.result_.max_violation,
                "objective": est.result_.objective,
                "first_objective": est.result_.first_objective,  # the first LP's optimum
                "smallest_margin": est.result_.smallest_margin,  # of the expert, over deviations
                "l1_norm": est.result_.l1_norm,
                "goal_is_max": bool(R[goal] >= R.max() - 1e-12 and R[goal] > R.min()),
                "degenerate": est.degenerate_,  # no state prefers the expert's action strictly
            }
        )
    if lambda0 is None:
        lambda0 = FiniteLPIRL(lam="auto", r_max=config.r_max).fit(mdp, pi).lambda0_
    assert lambda0 is not None
    lams = np.linspace(0.0, 1.2 * lambda0, config.sweep_points)
    sweep_obj, sweep_l1 = [], []
    for lam in lams:
        res = solve_finite_lp(mdp, pi, lam=float(lam), r_max=config.r_max)
        sweep_obj.append(res.objective)
        sweep_l1.append(res.l1_norm)
    metrics: dict[str, Any] = {
        "experiment": "gridworld",
        "lambda0": lambda0,
        "lambda_auto": auto_est.lam_ if auto_est is not None else None,
        "n_states": mdp.n_states,
        "results": results,
    }
    sweep = {"lam": lams.tolist(), "objective": sweep_obj, "l1_norm": sweep_l1}
    result = GridworldResult(metrics=metrics, rewards=rewards, sweep=sweep)
    if out is not None:
        result.out = _write_run(out, config, mdp, result)
    return result


def _write_run(out: Path, config: GridworldConfig, mdp: FiniteMDP, result: GridworldResult) -> Path:
    size = config.size
    assert mdp.reward is not None
    with run_folder(out, config, experiment="gridworld", metrics=result.metrics) as tmp:
        figs = tmp / "figures"
        panels = [("true reward", mdp.reward.reshape(size, size))]
        panels += [
            (f"recovered, lambda = {k}", r.reshape(size, size)) for k, r in result.rewards.items()
        ]
        plots.save_figure(
            plots.grid_heatmaps(panels, suptitle="NR00 5x5 grid world (goal upper right)"),
            figs / "rewards.png",
        )
        plots.save_figure(
            plots.lambda_sweep(
                np.asarray(result.sweep["lam"]),
                np.asarray(result.sweep["objective"]),
                np.asarray(result.sweep["l1_norm"]),
                lambda0=result.metrics["lambda0"],
            ),
            figs / "lambda_sweep.png",
        )
        atomic_write_text(tmp / "report.md", report_markdown(config, result))
    return out


def summary_rows(metrics: dict[str, Any]) -> list[list[str]]:
    """One row per lambda for the printed summary and the report's table."""
    rows = []
    for r in metrics["results"]:
        pear = "undefined" if r["pearson_true"] is None else f"{r['pearson_true']:.3f}"
        rows.append(
            [
                r["label"] + (" (degenerate)" if r.get("degenerate") else ""),
                f"{r['lam']:.4g}",
                f"{r['policy_agreement']:.3f}",
                f"{r['evd']:.2e}",
                f"{r['evd_worst_tie']:.2e}",
                pear,
                f"{r['max_violation']:.1e}",
                f"{r['objective']:.4f}",
            ]
        )
    return rows


SUMMARY_HEADER = [
    "lambda",
    "value",
    "agreement",
    "EVD",
    "EVD worst tie",
    "Pearson",
    "max viol.",
    "objective",
]


def report_markdown(config: GridworldConfig, result: GridworldResult) -> str:
    """``report.md``: what was run, the figures and the metrics in plain words."""
    m = result.metrics
    lines = [
        "# NR00 grid world: finite-state LP IRL",
        "",
        f"A {config.size}x{config.size} grid world (move succeeds with probability "
        f"{1 - config.noise:.1f}, else a uniformly random direction; upper-right square absorbing "
        f"with reward 1), gamma = {config.gamma}, R_max = {config.r_max}. "
        "The expert is the optimal policy for the true reward; the LP of NR00 section 3 "
        "recovers a reward under which it is optimal.",
        "",
        f"The phase transition is at lambda0 = {m['lambda0']:.4f}: above it the LP returns R = 0.",
        "",
        *markdown_table(SUMMARY_HEADER, summary_rows(m)),
    ]
    lines += [
        "",
        "EVD is the expert's true value minus that of a policy optimal for the recovered reward, "
        "taking the expert's action where it is among the optimal ones; 'worst tie' takes the "
        "least favourable optimal action instead, which shows where a reward leaves the expert "
        "only weakly optimal.",
        "",
        "![rewards](figures/rewards.png)",
        "",
        "![lambda sweep](figures/lambda_sweep.png)",
        "",
    ]
    return "\n".join(lines)
