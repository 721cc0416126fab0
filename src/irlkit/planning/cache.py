"""Plans shared within a run: :class:`PlanCache` plans each reward once, :func:`plan_many` plans
several rewards in threads."""

from __future__ import annotations

import hashlib
import threading
import time
from collections.abc import Sequence
from typing import Literal

import numpy as np

from irlkit._compiled import resolve_backend, thread_count
from irlkit._progress import ProgressBar
from irlkit.envs.base import FloatArray
from irlkit.planning.model import GridModel, RewardFn
from irlkit.planning.value_iteration import (
    PlanResult,
    _check_plan_args,
    _node_reward,
    _plan_rewards,
)

__all__ = ["PlanCache", "plan_many"]


class PlanCache:
    """:func:`~irlkit.planning.plan` and :func:`plan_many` for one model and discount, each
    reward planned once.

    A run that plans the same reward twice (the trajectory LP's selected iteration and its
    re-optimisation, the negation of a zero reward, the same reward found by two methods) gets
    the first plan back. The key is what value iteration sees: the reward at the nodes, zeroed
    at the terminal nodes (with ``-0.0`` read as ``0.0``), compared exactly on a digest hit; value
    iteration from zero is deterministic, so a reused plan is the plan, bit for bit. Safe to use
    from several threads (two threads asking for the same new reward at once may both plan it).

    Attributes: ``planned`` (value iterations run), ``reused`` (plans handed out again),
    ``seconds`` (wall time spent planning, summed over the plans).
    """

    def __init__(
        self,
        model: GridModel,
        gamma: float = 0.99,
        tol: float = 1e-6,
        max_iterations: int = 100_000,
    ) -> None:
        _check_plan_args(gamma, tol, max_iterations)
        self.model = model
        self.gamma, self.tol, self.max_iterations = float(gamma), float(tol), int(max_iterations)
        self.planned = 0
        self.reused = 0
        self.seconds = 0.0
        self._plans: dict[bytes, tuple[FloatArray, PlanResult]] = {}
        self._lock = threading.Lock()

    def _key(self, reward: RewardFn | Literal["task"]) -> tuple[bytes, FloatArray, FloatArray]:
        """``(digest, R as compared, R as planned)``."""
        R = _node_reward(self.model, reward)
        same = np.ascontiguousarray(R, dtype=np.float64) + 0.0  # -0.0 and 0.0 plan alike
        tag = b"task" if isinstance(reward, str) else b"state"
        return tag + hashlib.blake2b(same.tobytes(), digest_size=16).digest(), same, R

    def _lookup(self, key: bytes, same: FloatArray) -> PlanResult | None:
        with self._lock:
            hit = self._plans.get(key)
            if hit is not None and hit[0].shape == same.shape and np.array_equal(hit[0], same):
                self.reused += 1
                return hit[1]
        return None

    def _run(
        self,
        key: bytes,
        same: FloatArray,
        R: FloatArray,
        progress: bool = False,
        threads: int | None = None,
    ) -> PlanResult:
        t0 = time.perf_counter()
        res = _plan_rewards(
            self.model, R, self.gamma, self.tol, self.max_iterations, progress, threads=threads
        )
        with self._lock:
            self._plans.setdefault(key, (same, res))
            self.planned += 1
            self.seconds += time.perf_counter() - t0
        return res

    def plan(self, reward: RewardFn | Literal["task"], progress: bool = False) -> PlanResult:
        """:func:`~irlkit.planning.plan` of ``reward`` (the cached plan if this reward was planned
        before)."""
        key, same, R = self._key(reward)
        hit = self._lookup(key, same)
        return hit if hit is not None else self._run(key, same, R, progress)

    def plan_many(
        self,
        rewards: Sequence[RewardFn | Literal["task"]],
        progress: bool = False,
        description: str = "value iteration",
    ) -> list[PlanResult]:
        """:func:`plan_many` of ``rewards``: the new ones planned in threads (each once), the
        others from the cache; ``progress`` shows a bar over the new plans."""
        keys = [self._key(r) for r in rewards]
        found: dict[bytes, PlanResult] = {}
        todo: dict[bytes, tuple[FloatArray, FloatArray]] = {}
        for key, same, R in keys:
            if key in found or key in todo:
                with self._lock:
                    self.reused += 1
                continue
            hit = self._lookup(key, same)
            if hit is not None:
                found[key] = hit
            else:
                todo[key] = (same, R)
        bar = ProgressBar(progress and bool(todo), description, total=len(todo))
        try:
            n = min(len(todo), thread_count())
            if n <= 1 or resolve_backend() != "numba":
                for key, (same, R) in todo.items():
                    found[key] = self._run(key, same, R)
                    bar.step()
            else:
                from concurrent.futures import ThreadPoolExecutor, as_completed

                with ThreadPoolExecutor(max_workers=n) as pool:
                    # one plan per thread, each sweeping in its own thread alone
                    futures = {pool.submit(self._run, k, *v, threads=1): k for k, v in todo.items()}
                    for fut in as_completed(futures):
                        found[futures[fut]] = fut.result()
                        bar.step()
        finally:
            bar.close()
        return [found[key] for key, _, _ in keys]


def plan_many(
    model: GridModel,
    rewards: Sequence[RewardFn | Literal["task"]],
    gamma: float = 0.99,
    tol: float = 1e-6,
    max_iterations: int = 100_000,
) -> list[PlanResult]:
    """:func:`~irlkit.planning.plan` of each of ``rewards`` (the same results, bit for bit), in
    threads: a :class:`PlanCache` used once (a reward given twice is planned once).

    With the compiled kernels (:mod:`irlkit._compiled`) each plan's sweeps run in
    :func:`irlkit._planning_kernels.value_sweep_kernel`, which releases the GIL, so the rewards
    are spread over the CPUs this process may use; with the numpy kernels they run one by one.
    """
    return PlanCache(model, gamma, tol, max_iterations).plan_many(rewards)
