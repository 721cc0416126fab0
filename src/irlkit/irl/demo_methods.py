"""What the IRL methods that start from demonstrations share: the demonstrated (state, action)
pairs as internal states, and the expert cloned from them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray, IntArray
from irlkit.irl._estimator import Estimator, learned

if TYPE_CHECKING:
    from irlkit.rewards import LinearReward

__all__ = [
    "DemoPairs",
    "DemoTrajectoryLPIRL",
    "GridMCEIRL",
    "TrajectoryLPIterate",
    "check_demonstrations",
    "check_grid_model",
    "clone_expert",
    "demonstrated_pairs",
    "demonstrated_starts",
    "demonstrated_values",
    "demonstrated_visitation",
]


@dataclass(frozen=True, eq=False)
class DemoPairs:
    """The demonstrated steps as internal states.

    Attributes:
        states: ``(N, n)`` the state each action was taken in (terminal states left out).
        actions: ``(N,)`` the demonstrated actions.
        episode: ``(N,)`` the index of the episode each step comes from.
        t: ``(N,)`` the step's time index within its episode.
    """

    states: FloatArray
    actions: IntArray
    episode: IntArray
    t: IntArray

    def __len__(self) -> int:
        return int(self.actions.shape[0])


def check_grid_model(problem: Any) -> Any:
    """``problem`` when it is a ``GridModel`` (TypeError naming what it is otherwise): the
    problem of the estimators fitted on the planner's grid model."""
    if not hasattr(problem, "grid") or not hasattr(problem, "env"):
        raise TypeError(
            f"fit(problem, expert, features): problem must be a GridModel; got "
            f"{type(problem).__name__} (the demonstrations are the expert, second)"
        )
    return problem


def check_demonstrations(demos: Any, env: BatchedEnv) -> Any:
    """``demos`` as a :class:`~irlkit.data.Demonstrations` of ``env`` (ValueError otherwise)."""
    from irlkit.data import Demonstrations

    if not isinstance(demos, Demonstrations):
        raise ValueError(f"fit needs a Demonstrations object; got {type(demos).__name__}")
    if len(demos) == 0:
        raise ValueError("the demonstrations hold no episode")
    if demos.env_id is not None and env.gym_id is not None and demos.env_id != env.gym_id:
        raise ValueError(f"the demonstrations are of {demos.env_id}, not {env.gym_id}")
    return demos


def demonstrated_starts(demos: Any, env: BatchedEnv) -> FloatArray:
    """``(E, n)``: the first state of every demonstrated episode that has a step (internal
    states); ValueError when none has one."""
    first = [np.asarray(t.observations[0], dtype=np.float64) for t in demos if len(t) > 0]
    if not first:
        raise ValueError("the demonstrations hold no step")
    return np.asarray(env.obs_to_state(np.stack(first)), dtype=np.float64)


def demonstrated_pairs(demos: Any, env: BatchedEnv) -> DemoPairs:
    """Every demonstrated step whose state is not terminal, as internal states (Gymnasium
    observations through ``env.obs_to_state``)."""
    check_demonstrations(demos, env)
    S, A, E, T = [], [], [], []
    for i, traj in enumerate(demos.trajectories):
        if len(traj) == 0:
            continue
        s = env.obs_to_state(np.asarray(traj.obs_t, dtype=np.float64))
        a = np.asarray(traj.actions, dtype=np.int64)
        if a.ndim != 1:
            raise ValueError(f"trajectories[{i}]: actions must be discrete (T,); got {a.shape}")
        bad = (a < 0) | (a >= env.n_actions)
        if bad.any():
            j = int(np.argmax(bad))
            raise ValueError(
                f"trajectories[{i}].actions[{j}] = {a[j]} is not an action of {env.name} "
                f"(0..{env.n_actions - 1})"
            )
        S.append(s)
        A.append(a)
        E.append(np.full(a.size, i, dtype=np.int64))
        T.append(np.arange(a.size, dtype=np.int64))
    if not S:
        raise ValueError("the demonstrations hold no step")
    states, actions = np.concatenate(S), np.concatenate(A)
    keep = ~np.asarray(env.is_terminal(states), dtype=bool)
    return DemoPairs(states[keep], actions[keep], np.concatenate(E)[keep], np.concatenate(T)[keep])


def clone_expert(
    demos: Any, env: BatchedEnv, *, hidden: tuple[int, ...] = (64, 64), seed: int = 0
) -> tuple[BatchedPolicy, float]:
    """A network cloned from ``demos`` (:class:`irlkit.cloning.ClonedPolicy`) as a batched
    policy of ``env``, and its held-out accuracy."""
    from irlkit.cloning import ClonedPolicy, trajectory_arrays

    check_demonstrations(demos, env)
    obs, acts = trajectory_arrays(demos.trajectories)
    cloned = ClonedPolicy(hidden, seed=seed).fit(obs, acts)
    return cloned.as_policy(env), float(cloned.test_accuracy_)


def demonstrated_values(
    demos: Any, env: BatchedEnv, features: Any, *, gamma: float, horizon: int | None = None
) -> tuple[FloatArray, FloatArray]:
    """``(V, starts)``: the mean over the demonstrated episodes of
    ``sum_{t < min(T, H)} gamma^t phi(s_t)`` (``(d,)``, the states occupied before the episode
    ended; the terminal state pays nothing, as in :mod:`irlkit.values`) and the episodes' start
    states ``(E, n)``."""
    check_demonstrations(demos, env)
    sums, starts = [], []
    for traj in demos.trajectories:
        s = env.obs_to_state(np.asarray(traj.observations, dtype=np.float64))
        starts.append(s[0])
        occupied = s[:-1] if len(traj) else s[:0]
        if horizon is not None:
            occupied = occupied[:horizon]
        live = ~np.asarray(env.is_terminal(occupied), dtype=bool)
        w = gamma ** np.arange(occupied.shape[0]) * live
        phi = np.asarray(features(occupied), dtype=np.float64) if occupied.size else None
        sums.append(w @ phi if phi is not None else np.zeros(features.n_features))
    return np.mean(sums, axis=0), np.asarray(starts)


@dataclass(frozen=True, eq=False)
class TrajectoryLPIterate:
    """One iteration of :class:`DemoTrajectoryLPIRL`: the LP's ``alpha``, objective, status and
    largest constraint violation, and the margin ``alpha @ (V_demo - V(pi_new))`` of the policy
    planned for its reward (negative: that policy beats the demonstrations under it)."""

    iteration: int
    alpha: FloatArray
    objective: float
    status: str
    max_violation: float
    new_policy_margin: float


@dataclass
class DemoTrajectoryLPIRL(Estimator):
    """NR00 section 5 from demonstrations: the expert's basis values are the demonstrated
    discounted feature sums (no cloned policy), each compared policy is valued from the
    demonstrated start states by exact rollouts (the tasks are deterministic), and the inner
    step is the grid planner under the LP's reward.

    Each iteration solves ``max sum_j p(alpha @ (V_demo - V(pi_j)))`` over ``|alpha_i| <= 1``
    (:func:`irlkit.irl.lp_trajectories.solve_trajectory_lp`), plans for the new reward, and adds
    the planned policy. The first compared policy is uniformly random (seeded).

    The LP's reward can alternate from one iteration to the next. ``select="closest"`` (the
    default) returns the reward of the iteration whose planned policy's basis values are nearest
    the demonstrated ones (Euclidean; Abbeel & Ng's 2004 choice among the policies found), which
    uses the demonstrations alone; ``"last"`` returns the last LP's reward, as NR00 do.

    Args:
        gamma: discount of the values and of the planner.
        horizon: steps per rollout; default the env's time limit (the demonstrations' own).
        n_iterations: LP solves, each followed by one planner call.
        penalty: ``c`` of ``p(x) = min(x, c x)``.
        solver: eq. 13's solver, ``"structured"`` or ``"highs"``.
        select: ``"closest"`` or ``"last"`` (above).
        seed: seeds the random first policy.

    Attributes (after ``fit``): ``alpha_``, ``reward_`` (the selected iteration's),
    ``selected_`` (its index into ``history_``), ``values_`` ``(k, d)``
    (row 0 the demonstrations), ``history_`` (a :class:`TrajectoryLPIterate` per iteration),
    ``results_``.
    """

    gamma: float = 0.99
    horizon: int | None = None
    n_iterations: int = 10
    penalty: float = 2.0
    solver: str = "structured"
    select: str = "closest"
    seed: int = 0

    alpha_: FloatArray = learned()
    reward_: LinearReward = learned()
    selected_: int = learned()
    values_: FloatArray = learned()
    history_: list[TrajectoryLPIterate] = learned()
    results_: list[Any] = learned()

    def fit(
        self,
        problem: BatchedEnv,
        expert: Any,
        features: Any,
        *,
        planner: Any,
        progress: bool = False,
    ) -> DemoTrajectoryLPIRL:
        """Run the iterations on the env ``problem`` from :class:`~irlkit.data.Demonstrations`
        of it (the ``expert``); ``planner(reward)`` returns a policy optimal for ``reward``."""
        from irlkit.irl.lp_trajectories import solve_trajectory_lp
        from irlkit.policies import RandomPolicy
        from irlkit.rewards import LinearReward
        from irlkit.values import rollout_values

        env, demos = problem, expert
        if self.n_iterations < 1:
            raise ValueError(f"n_iterations must be >= 1; got {self.n_iterations}")
        if self.select not in ("closest", "last"):
            raise ValueError(f"select must be 'closest' or 'last'; got {self.select!r}")
        H = self.horizon if self.horizon is not None else env.max_episode_steps
        if H is None:
            raise ValueError(f"{env.name} has no time limit: give horizon")
        v_demo, starts = demonstrated_values(demos, env, features, gamma=self.gamma, horizon=H)

        def value_of(policy: BatchedPolicy) -> FloatArray:
            v = rollout_values(
                env,
                policy,
                features,
                starts,
                gamma=self.gamma,
                horizon=H,
                n_rollouts=1,
                rng=np.random.default_rng(self.seed),
            )
            return np.asarray(v.mean(axis=0), dtype=np.float64)

        first = RandomPolicy(env.n_actions, np.random.default_rng([self.seed, 1]))
        values = [v_demo, value_of(first)]
        self.history_ = []
        self.results_ = []
        for it in range(1, self.n_iterations + 1):
            V = np.asarray(values)
            res = solve_trajectory_lp(V, penalty=self.penalty, solver=self.solver)
            reward = LinearReward(features, res.alpha)
            v_new = value_of(planner(reward))
            margin = float((V[0] - v_new) @ res.alpha)
            self.history_.append(
                TrajectoryLPIterate(
                    it, res.alpha, res.objective, res.status, res.max_violation, margin
                )
            )
            self.results_.append(res)
            values.append(v_new)
        self.values_ = np.asarray(values)
        if self.select == "last":
            self.selected_ = len(self.results_) - 1
        else:  # row 2 + i of values_ is the policy planned for iteration i's reward
            dist = np.linalg.norm(self.values_[2:] - self.values_[0], axis=1)
            self.selected_ = int(np.argmin(dist))
        self.alpha_ = self.results_[self.selected_].alpha
        self.reward_ = LinearReward(features, self.alpha_)
        return self


def demonstrated_visitation(
    demos: Any, env: BatchedEnv, grid: Any, *, gamma: float
) -> tuple[FloatArray, FloatArray]:
    """``(visits, starts)`` over the nodes of ``grid``: the demonstrated states interpolated
    onto the grid (multilinear weights), each weighted by ``gamma^t``, summed over an episode and
    averaged over the episodes; and the start states' interpolation, averaged (``(N,)`` each).
    Terminal states are not counted (they pay nothing)."""
    check_demonstrations(demos, env)
    N = grid.n_nodes
    visits = np.zeros(N)
    starts = np.zeros(N)
    E = len(demos)
    for traj in demos.trajectories:
        s = env.obs_to_state(np.asarray(traj.observations, dtype=np.float64))
        idx, w = grid.weights(s[:1])
        np.add.at(starts, idx.ravel(), w.ravel() / E)
        occupied = s[:-1]
        live = ~np.asarray(env.is_terminal(occupied), dtype=bool)
        if not live.any():
            continue
        disc = (gamma ** np.arange(occupied.shape[0]))[live]
        idx, w = grid.weights(occupied[live])
        np.add.at(visits, idx.ravel(), (w * disc[:, None]).ravel() / E)
    return visits, starts


@dataclass
class GridMCEIRL(Estimator):
    """Maximum causal entropy IRL on the planner's grid model of a continuous task.

    The model is :class:`irlkit.planning.GridModel`: ``N`` nodes, the sparse ``(A N, N)``
    interpolated transition matrix ``T`` (terminating successors leave it: terminal states are
    absorbing and worth 0). The reward is ``R(node) = features(node) @ alpha``. For a given
    ``alpha`` the soft Bellman equations ``Q(a, i) = R(i) + gamma (T V)(a N + i)``,
    ``V(i) = log sum_a exp Q(a, i)`` (``V = 0`` at terminal nodes) are solved by soft policy
    iteration (each step one sparse LU of ``I - gamma T_pi``; warm
    started from the last policy; until the policy moves by at most ``pi_tol``), the soft policy
    ``pi(a | i) = exp(Q - V)`` is run from the demonstrated starts (interpolated onto the nodes)
    to its discounted node visitation ``D`` (``D = mu0 + gamma T_pi^T D``, the same LU), and the
    convex MCE objective

        L(alpha) = mu0 @ V - alpha @ f_demo + l2 / 2 ||alpha||^2
        grad L   = f_model - f_demo + l2 alpha

    is minimised by L-BFGS, with ``f = features(nodes)^T D`` and ``f_demo`` from the demonstrated
    states interpolated onto the nodes (:func:`demonstrated_visitation`). ``converged_`` is True
    exactly when the largest entry of the final gradient is at most ``gtol`` times the largest
    entry of ``f_demo``.

    The soft policy iteration is this module's, not
    :func:`irlkit.irl.soft_bellman.mce_soft_vi` (a dense ``(A, S, S)`` kernel: 1 GB on a 9^4
    Acrobot model; no absorbing terminal nodes outside it; other iterates).

    **Horizon.** ``horizon=H`` replaces the stationary soft values by the time-indexed recursion
    over ``H`` steps (:mod:`irlkit.irl._soft_horizon`): the model of demonstrations whose episodes
    end at a terminal state or after ``H`` steps (every episode must, else ``ValueError``). The
    stationary model's episodes never stop, so against demonstrations cut at ``H`` (every one on a
    fixed-horizon task) its objective has no minimum: the reward's level runs off until the prior
    stops it. ``irlkit bench`` fits with the task's horizon.

    Args:
        gamma: discount (0.99: the tasks' goal is a few hundred steps away).
        l2: precision of a Gaussian prior on ``alpha`` (keeps the optimum finite).
        pi_tol: soft policy iteration stops when no probability moves by more than this.
        max_policy_iterations: its iteration limit per objective evaluation.
        gtol: convergence tolerance (relative, above).
        max_iter: L-BFGS iterations.
        horizon: the episodes' step limit (above); None: the stationary model.
    """

    gamma: float = 0.99
    l2: float = 1e-3
    pi_tol: float = 1e-10
    max_policy_iterations: int = 100
    gtol: float = 1e-4
    max_iter: int = 200
    horizon: int | None = None

    alpha_: FloatArray = learned()
    reward_: LinearReward = learned()
    grad_norm_: float = learned()
    converged_: bool = learned()
    n_iter_: int = learned()
    n_evals_: int = learned()
    n_solves_: int = learned()
    message_: str = learned()
    demo_features_: FloatArray = learned()

    def fit(
        self, problem: Any, expert: Any, features: Any, *, progress: bool = False
    ) -> GridMCEIRL:
        """Fit from a ``GridModel`` (the ``problem``) and :class:`~irlkit.data.Demonstrations`
        of its env (the ``expert``); returns ``self``. ``progress``: a progress bar over the
        L-BFGS iterations (:class:`irlkit._progress.ProgressBar`)."""
        from scipy.optimize import minimize

        from irlkit._progress import ProgressBar
        from irlkit.rewards import LinearReward

        model = check_grid_model(problem)
        Phi = model.node_features(features)  # (N, d), 0 at terminal nodes
        visits, mu0 = demonstrated_visitation(expert, model.env, model.grid, gamma=self.gamma)
        f_demo = Phi.T @ visits
        soft: Any
        if self.horizon is None:
            soft = _SoftPolicyIteration(
                model, Phi, mu0, self.gamma, self.pi_tol, self.max_policy_iterations
            )
        else:
            from irlkit.irl._soft_horizon import SoftHorizon, check_horizon

            check_horizon(expert, self.horizon)
            soft = SoftHorizon(model, Phi, mu0, self.gamma, self.horizon)

        def objective(alpha: FloatArray) -> tuple[float, FloatArray]:
            V, D = soft.solve(alpha)
            value = float(mu0 @ V - alpha @ f_demo + 0.5 * self.l2 * alpha @ alpha)
            return value, Phi.T @ D - f_demo + self.l2 * alpha

        bar = ProgressBar(progress, "maximum causal entropy IRL", total=self.max_iter)
        try:
            res = minimize(
                objective,
                np.zeros(Phi.shape[1]),
                jac=True,
                method="L-BFGS-B",
                options={"maxiter": self.max_iter, "gtol": 1e-12, "ftol": 1e-14},
                callback=lambda _x: bar.step(),
            )
        finally:
            bar.close()
        alpha = np.asarray(res.x, dtype=np.float64)
        _, grad = objective(alpha)
        scale = max(1e-12, float(np.max(np.abs(f_demo))))
        self.grad_norm_ = float(np.max(np.abs(grad)) / scale)
        self.converged_ = bool(self.grad_norm_ <= self.gtol)
        self.alpha_ = alpha
        self.reward_ = LinearReward(features, alpha)
        self.n_iter_ = int(res.nit)
        self.n_evals_ = soft.evaluations
        self.n_solves_ = soft.solves
        self.message_ = str(res.message)
        self.demo_features_ = f_demo
        return self


class _SoftPolicyIteration:
    """Soft policy iteration on a grid model, warm started from the last soft policy
    (:class:`GridMCEIRL`): :meth:`solve` gives the soft values ``V`` and the discounted node
    visitation ``D`` of the soft-optimal policy of the node reward ``Phi @ alpha``."""

    def __init__(
        self,
        model: Any,
        Phi: FloatArray,
        mu0: FloatArray,
        gamma: float,
        pi_tol: float,
        max_iterations: int,
    ) -> None:
        N, A = model.grid.n_nodes, model.n_actions
        self.model, self.Phi, self.mu0 = model, Phi, mu0
        self.gamma, self.pi_tol = float(gamma), float(pi_tol)
        self.max_iterations = int(max_iterations)
        self.T = model.transitions.tocsr()
        tn = model.terminal_nodes
        self.terminal = np.zeros(N, dtype=bool) if tn is None else tn
        self.pi: FloatArray = np.full((A, N), 1.0 / A)
        self.solves = 0
        self.evaluations = 0
        self.factorizations = 0
        self.reused = 0
        self._ref: Any = None  # the last system factored by its LU

    def _evaluate(self, pi: FloatArray, r: FloatArray) -> tuple[Any, FloatArray]:
        """Soft policy evaluation ``V = r + H(pi) + gamma P_pi V`` (0 at terminal nodes), by the
        one policy-evaluation system (:class:`irlkit.planning.evaluation.PolicyEvaluation`),
        solved by :meth:`_solve`: the system and ``V``."""
        from irlkit.planning.evaluation import PolicyEvaluation

        system = PolicyEvaluation(self.model, pi, self.gamma)
        ent = -np.sum(pi * np.log(np.maximum(pi, 1e-300)), axis=0)
        return system, self._solve(system, np.where(self.terminal, 0.0, r + ent))

    def _solve(self, system: Any, b: FloatArray, transpose: bool = False) -> FloatArray:
        """``system``'s solution for ``b``: where the system is solved by the sparse LU, first
        by GMRES preconditioned with the LU of the last policy factored
        (:func:`irlkit.irl._reused_lu.preconditioned_solve`), else by the system's own LU,
        which becomes the one reused. The soft policies of successive iterations differ
        little, and on a 4-D grid one LU costs a hundred of its triangular solves."""
        if system.solver == "lu" and self._ref is not None and self._ref is not system:
            from irlkit.irl._reused_lu import preconditioned_solve

            x = preconditioned_solve(system.matrix, self._ref._factor(), b, transpose)
            if x is not None:
                self.reused += 1
                return x
        if system.solver == "lu":
            self._ref = system
            self.factorizations += 1
        return np.asarray(system.solve(b, transpose=transpose), dtype=np.float64)

    def solve(self, alpha: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(V, D)`` under ``alpha``; ``D = mu0 + gamma P_pi^T D``."""
        from scipy.special import logsumexp

        A, N = self.pi.shape
        r = self.Phi @ alpha
        pi = self.pi
        for _ in range(self.max_iterations):
            _, V = self._evaluate(pi, r)
            self.solves += 1
            Q = r[None, :] + self.gamma * (self.T @ V).reshape(A, N)
            new = np.exp(Q - logsumexp(Q, axis=0)[None, :])
            done = float(np.max(np.abs(new - pi))) <= self.pi_tol
            pi = new
            if done:
                break
        system, V = self._evaluate(pi, r)
        self.pi = pi
        self.evaluations += 1
        return V, self._solve(system, self.mu0, transpose=True)
