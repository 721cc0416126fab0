"""`irlkit gridworld`: NR00's 5x5 grid world, finite-state LP IRL."""

from __future__ import annotations

from irlkit.cli import app


@app.command()
def gridworld() -> None:
    """Recover the reward of NR00's 5x5 grid world with the finite-state LP (NR00 section 3)."""
    raise NotImplementedError
