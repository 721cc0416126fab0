"""The reward-recovery benchmark: tasks x demonstrators x methods x seeds, judged by the truth.

- :mod:`irlkit.bench.judge`: a recovered reward scored by the task's true reward, beside the
  nulls (the constant reward, the negated truth, centred random rewards, behaviour cloning),
  as the share of the gap closed between the constant reward and the truth, with its interval;
  EPIC; transfer to the changed dynamics.
- :mod:`irlkit.bench.methods`: :func:`~irlkit.bench.methods.fit`, every call into the methods.
- :mod:`irlkit.bench.config`, :mod:`irlkit.bench.cells`, :mod:`irlkit.bench.runner`,
  :mod:`irlkit.bench.report`: ``irlkit bench`` (its config, one cell, running the cells here,
  in worker processes or on Ray, and the table and figure).

A task of your own (a :class:`~irlkit.tasks.ContinuousTask` or :class:`~irlkit.tasks.FiniteTask`)
is judged in Python with ``make_judge(task).judge(reward)``, and benched by naming it as
``module:attribute`` (the task, or a function returning it), e.g.
``irlkit bench --task mytasks:pothole``; the module must be importable by the workers too.
"""
