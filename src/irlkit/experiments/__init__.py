"""The experiments of ``irlkit run`` and ``irlkit gridworld``: one module each (``gridworld``,
``mountaincar``, ``acrobot``, ``continuous_grid``, ``gym``, ``demos``), each with its config
dataclass and a ``run(config, out)`` that writes a run folder. Import the module you need."""

__all__: list[str] = []
