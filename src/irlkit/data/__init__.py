"""Demonstrations: the `Trajectory` type, npz and Minari reading/writing, keyboard recording."""

from __future__ import annotations

from irlkit.data.imitation_io import load_imitation
from irlkit.data.io import load_demonstrations, resolve_path, save_demonstrations
from irlkit.data.npz import load_npz, save_npz
from irlkit.data.recording import arrow_key_map, record_demonstrations
from irlkit.data.trajectory import DatasetError, Demonstrations, Trajectory, check_trajectories

__all__ = [
    "DatasetError",
    "Demonstrations",
    "Trajectory",
    "arrow_key_map",
    "check_trajectories",
    "load_demonstrations",
    "load_imitation",
    "load_npz",
    "record_demonstrations",
    "resolve_path",
    "save_demonstrations",
    "save_npz",
]
