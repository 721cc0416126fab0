"""Tasks with a true reward of their own: what the benchmark's judge scores rewards against."""

from irlkit.tasks.base import ContinuousTask, FiniteTask, StartSampler

__all__ = ["ContinuousTask", "FiniteTask", "StartSampler"]
