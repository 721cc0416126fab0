"""The settings of a demonstration run (:class:`DemoRunConfig`) and the task defaults."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from irlkit.experiments.demos.methods import METHODS, MethodSettings

__all__ = ["DEFAULT_METHOD", "MLIRL_MAX_GRID", "DemoRunConfig"]

#: The method ``--demos`` uses when none is named, per task: ``mlirl`` on both. ``mce`` closes
#: more of the gap to the truth on the bench's MountainCar tasks judged on its own 60x60 grid,
#: but its reward does not carry to the 150x150 planner ``irlkit run mountaincar --demos``
#: re-plans on (README, "the default method"), and on the terminating Acrobot its reward level
#: pays every state more than the goal.
DEFAULT_METHOD = {"mountaincar": "mlirl", "acrobot": "mlirl"}


#: The largest grid (nodes per dimension) ``mlirl`` fits on, per task; the recovered reward is
#: judged on the planner's grid as every other. On Acrobot the value basis is solved
#: iteratively on the 4-D grid, whose cost grows with its nodes: on 9^4 the fit is several times
#: faster, but the reward recovered from the planner's demonstrations no longer swings the arm
#: up, and on the planner's own 21^4 it recovers the seed 15^4 misses, at many times the time (the
#: results' records bench-fit-grid-9, bench-default-fit-9 and bench-fit-grid-21).
MLIRL_MAX_GRID: dict[str, int] = {"acrobot": 15}


@dataclass(frozen=True)
class DemoRunConfig:
    """Settings of ``irlkit run mountaincar|acrobot --demos D --method M``.

    Attributes:
        env: ``mountaincar`` or ``acrobot``.
        demos: the demonstrations (npz or Minari).
        method: one of :data:`METHODS`, ``all``, or ``default`` (:data:`DEFAULT_METHOD`).
        heldout_episodes: episodes held out of fitting for held-out satisfaction (0: none;
            at most a fifth of them, and at least one episode stays for fitting).
        gamma: discount of the value bases, the planner and the methods.
        planner_grid: nodes per dimension of the planner (re-optimisation, trajectory-LP);
            default 150 (MountainCar) or 21 (Acrobot, the 21^4 planner).
        mce_grid: nodes per dimension of MCE's grid model; default 60 or 9.
        n_cells: step bases per dimension (MountainCar: cells of width 0.2 over position, 9;
            Acrobot: 12 per angle).
        n_states: demonstrated states used by lp and likelihood (all when fewer).
        trajectory_iterations: iterations of the trajectory LP.
        n_eval: start states of every re-optimised policy.
        n_random: centred random rewards in the control.
        mlirl_first_key: how mlirl counts each episode's first key
            (:class:`~irlkit.irl.GridLikelihoodIRL`'s ``first_key``: ``bias``, the default,
            ``choice``, ``free`` or ``lapse``).
        mlirl_goal: mlirl's ``goal``: ``prefer`` (default) or ``ignore`` (the held-out score
            alone).
        alpha_resamples: refits on halves of the episodes that give the intervals on
            alpha (:mod:`~irlkit.experiments.demos.intervals`; 0: none).
        seed: seeds everything.
    """

    env: str
    demos: str
    method: str = "default"
    heldout_episodes: int = 4
    gamma: float = 0.99
    planner_grid: int | None = None
    mce_grid: int | None = None
    n_cells: int | None = None
    n_states: int = 3000
    trajectory_iterations: int = 10
    n_eval: int = 1000
    n_random: int = 5
    mlirl_first_key: str = "bias"
    mlirl_goal: str = "prefer"
    alpha_resamples: int = 3
    seed: int = 0

    def __post_init__(self) -> None:
        self._check_names()
        for name in ("n_states", "trajectory_iterations", "n_eval"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        if self.n_random < 0 or self.heldout_episodes < 0:
            raise ValueError("n_random and heldout_episodes must be >= 0")

    def _check_names(self) -> None:
        """The fields that name a choice: the env, the method, mlirl's options."""
        if self.env not in DEFAULT_METHOD:
            raise ValueError(f"env must be one of {', '.join(DEFAULT_METHOD)}; got {self.env!r}")
        allowed = (*METHODS, "all", "default")
        if self.method not in allowed:
            raise ValueError(f"method must be one of {', '.join(allowed)}; got {self.method!r}")
        from irlkit.irl.likelihood import FIRST_KEYS, GOALS

        if self.mlirl_first_key not in FIRST_KEYS:
            raise ValueError(
                f"mlirl_first_key must be one of {', '.join(FIRST_KEYS)}; "
                f"got {self.mlirl_first_key!r}"
            )
        if self.mlirl_goal not in GOALS:
            raise ValueError(
                f"mlirl_goal must be one of {', '.join(GOALS)}; got {self.mlirl_goal!r}"
            )

    @classmethod
    def quick(cls, **overrides: Any) -> DemoRunConfig:
        """A small variant for tests and CI."""
        base: dict[str, Any] = {
            "n_eval": 100,
            "n_random": 2,
            "n_states": 800,
            "trajectory_iterations": 4,
        }
        env = overrides.get("env")
        if env == "mountaincar":
            base.update(planner_grid=80, mce_grid=40)
        elif env == "acrobot":
            base.update(planner_grid=15, mce_grid=7, n_cells=6)
        return cls(**{**base, **overrides})

    def settings(self) -> MethodSettings:
        """The methods' settings (:class:`~irlkit.experiments.demos.methods.MethodSettings`)."""
        return MethodSettings(
            gamma=self.gamma,
            trajectory_iterations=self.trajectory_iterations,
            first_key=self.mlirl_first_key,
            goal=self.mlirl_goal,
        )

    def resolved(self) -> DemoRunConfig:
        """The config with every default filled in."""
        mc = self.env == "mountaincar"
        return replace(
            self,
            planner_grid=self.planner_grid or (150 if mc else 21),
            mce_grid=self.mce_grid or (60 if mc else 9),
            n_cells=self.n_cells or (9 if mc else 12),
        )

    @property
    def methods(self) -> tuple[str, ...]:
        """The methods the run fits, in order."""
        if self.method == "all":
            return tuple(METHODS)
        if self.method == "default":
            return (DEFAULT_METHOD[self.env],)
        return (self.method,)
