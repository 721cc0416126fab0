"""What ``irlkit bench`` runs: :class:`BenchConfig` (a frozen value, ``config.json``), its cells
(tasks x demonstrators x demonstration sizes x demonstration seeds x methods) and their seeds.

A cell's seeds are derived from the config's ``seed`` and the cell's coordinates alone
(:func:`derived_seed`), never from the order the cells run in or the worker that runs them: the
demonstrations of ``(task, demonstrator, size, seed)`` are the same for every method, the
judge's starts the same for every cell of a task.
"""

from __future__ import annotations

import re
import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from irlkit.bench.methods import CONTINUOUS_METHODS, FINITE_METHODS

__all__ = [
    "ALL_METHODS",
    "DEMONSTRATORS",
    "FULL_GRID",
    "BenchConfig",
    "Cell",
    "derived_seed",
    "is_file",
]

#: Every method name a task of either kind takes (each task runs those of its kind).
ALL_METHODS = tuple(dict.fromkeys((*CONTINUOUS_METHODS, *FINITE_METHODS)))
#: The demonstrators of :func:`irlkit.tasks.demonstrate`.
DEMONSTRATORS = ("planner", "boltzmann", "human")


def is_file(demonstrator: str) -> bool:
    """Whether ``demonstrator`` names a demonstrations file (``file:PATH``) rather than one of
    :data:`DEMONSTRATORS`."""
    return demonstrator.startswith("file:") and len(demonstrator) > len("file:")


def derived_seed(seed: int, *coordinates: object) -> int:
    """A 31-bit seed (what every seeded library takes) from ``seed`` and the coordinates (their
    text, by CRC-32): the same in every process, whatever ran before."""
    words = [int(seed) & 0xFFFFFFFF, *(zlib.crc32(str(c).encode()) for c in coordinates)]
    return int(np.random.SeedSequence(words).generate_state(1, np.uint32)[0] >> np.uint32(1))


@dataclass(frozen=True)
class Cell:
    """One fit and its judgement: ``method`` on ``n_episodes`` demonstrations of
    ``demonstrator`` (demonstration seed ``seed``) on ``task``."""

    task: str
    demonstrator: str
    n_episodes: int
    seed: int
    method: str

    @property
    def key(self) -> str:
        """The cell's folder name under ``cells/`` (a file demonstrator by its file's name)."""
        who = self.demonstrator
        if is_file(who):
            who = "file-" + re.sub(r"[^A-Za-z0-9._-]", "_", Path(who[len("file:") :]).name)
        return f"{self.task}--{who}--n{self.n_episodes}--seed{self.seed}--{self.method}"


@dataclass(frozen=True)
class BenchConfig:
    """Settings of ``irlkit bench``.

    Attributes:
        tasks: task names (:data:`irlkit.tasks.TASK_NAMES`, or ``module:attribute`` naming a
            task of your own, or a function returning one); empty: every named task.
        demonstrators: demonstrators of :func:`irlkit.tasks.demonstrate` (planner, boltzmann,
            human; ``--full``: all three), or ``file:PATH``.
        methods: methods to fit; each task runs those of its kind (continuous: lp,
            trajectory-lp, likelihood, mce, mlirl; finite: lp, mce, maxent).
        sizes: demonstrated episodes per fit.
        seeds: demonstration seeds (``--full``: 0-4).
        n_starts: start states every policy is judged from.
        n_random: centred random rewards among the nulls.
        n_boot: bootstrap resamples of the gap closed's interval.
        planner_grid: nodes per dimension of every task's planner; none: the task's own.
        fit_grid: nodes per dimension of the grid model the grid methods (mce, mlirl) fit on
            a continuous task, at most its planner's; none: each method's own
            (``irlkit run --demos``'s rule: mce 60 on a 2-D task and 9 beyond, mlirl the
            planner's grid, on Acrobot at most 15).
        workers: worker processes running the cells (1: this process).
        seed: seeds everything (the cells' seeds are derived from it and their coordinates).
        peers: a folder of peers' files (:mod:`irlkit.bench.peers`): each one whose cell is
            among the config's is judged as a cell ``peer-NAME`` beside the methods.
    """

    tasks: tuple[str, ...] = ()
    demonstrators: tuple[str, ...] = ("planner",)
    methods: tuple[str, ...] = ALL_METHODS
    sizes: tuple[int, ...] = (20,)
    seeds: tuple[int, ...] = (0, 1, 2)
    n_starts: int = 1000
    n_random: int = 5
    n_boot: int = 1000
    planner_grid: int | None = None
    fit_grid: int | None = None
    workers: int = 1
    seed: int = 0
    peers: str | None = None

    def __post_init__(self) -> None:
        for name in ("tasks", "demonstrators", "methods", "sizes", "seeds"):
            value = tuple(getattr(self, name))
            if len(set(value)) != len(value):
                raise ValueError(f"{name} names an entry twice: {list(value)}")
            object.__setattr__(self, name, value)
        if not self.tasks:
            from irlkit.tasks import TASK_NAMES

            object.__setattr__(self, "tasks", tuple(TASK_NAMES))
        unknown = [m for m in self.methods if m not in ALL_METHODS]
        if unknown:
            raise ValueError(f"methods: unknown {unknown}; known: {', '.join(ALL_METHODS)}")
        bad = [d for d in self.demonstrators if d not in DEMONSTRATORS and not is_file(d)]
        if bad:
            raise ValueError(
                f"demonstrators: unknown {bad}; known: {', '.join(DEMONSTRATORS)}, or "
                "file:PATH (a demonstrations file: a recording, or any npz or Minari dataset)"
            )
        for name in ("demonstrators", "methods", "sizes", "seeds"):
            if not getattr(self, name):
                raise ValueError(f"{name} must name at least one entry")
        if min(self.sizes) < 1:
            raise ValueError(f"sizes must be >= 1; got {list(self.sizes)}")
        for name in ("n_starts", "n_boot", "workers"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        if self.n_random < 0:
            raise ValueError(f"n_random must be >= 0; got {self.n_random}")
        if self.planner_grid is not None and self.planner_grid < 2:
            raise ValueError(f"planner_grid must be >= 2; got {self.planner_grid}")
        if self.fit_grid is not None and self.fit_grid < 2:
            raise ValueError(f"fit_grid must be >= 2; got {self.fit_grid}")

    @classmethod
    def quick(cls, **overrides: Any) -> BenchConfig:
        """The CI variant (``--quick``): one demonstrator, one seed, the quicker methods, a
        coarser planner."""
        base: dict[str, Any] = {
            "tasks": QUICK_TASKS,
            "demonstrators": ("planner",),
            "methods": ("lp", "likelihood", "mlirl", "mce", "maxent"),
            "sizes": (10,),
            "seeds": (0,),
            "n_random": 2,
            "n_boot": 500,
            "planner_grid": 60,
        }
        return cls(**{**base, **overrides})

    @classmethod
    def full(cls, **overrides: Any) -> BenchConfig:
        """The whole grid (``--full``): every demonstrator of :data:`DEMONSTRATORS` and five
        demonstration seeds, every task and method (:data:`FULL_GRID`)."""
        return cls(**{**FULL_GRID, **overrides})

    def with_tasks(self, tasks: tuple[str, ...]) -> BenchConfig:
        return replace(self, tasks=tasks)


#: What ``--full`` changes: five times the default's cells (three demonstrators, not the
#: planner alone; seeds 0-4, not 0-2). The default grid is the planner's demonstrations only
#: because the whole one takes hours (docs/bench.md gives the measured estimate).
FULL_GRID: dict[str, Any] = {"demonstrators": DEMONSTRATORS, "seeds": (0, 1, 2, 3, 4)}
#: The tasks of ``--quick``.
QUICK_TASKS: tuple[str, ...] = ("mountaincar-pothole", "gridworld")
