"""The whole run's references at once, equal bit for bit to the Python loop's blocks.

The Python loop samples the trajectory ahead in blocks of ``block`` samples
(``simulate_loop._References``): block ``b`` is ``sample_many(t)`` at
``t_k = k dt``, ``k = b·block … min((b+1)·block, n) − 1``. :func:`sample_run` returns the
same three ``(n, dim)`` arrays, checked as :func:`~taskspace._bounds.sample_references`
checks a block.

For the built-in trajectories listed in :data:`ROW_WISE` (their exact classes, not
subclasses) the sample at ``t_k`` does not depend on the other times of the call: every
operation of their ``sample_many`` is elementwise in the times or row by row (IEEE
``+ − × /``, ``clip``, ``cos``/``sin``, outer products, per-row rotation compositions and
three-term row sums), except that a call with ONE time composes a rotation with Pinocchio
instead of SciPy (``so3.compose``). Those are therefore sampled in a few large calls of
:data:`CHUNK` samples (a multiple of ``block``) with the last sample on its own when the
Python loop's last block holds only it: the same values as the blocks, with one call
instead of ``n / block``. Any other trajectory (a user's class, :class:`Waypoints`, whose
``einsum`` is a contraction) is sampled block by block, as the loop does.
"""

from __future__ import annotations

import itertools

import numpy as np

from ._bounds import sample_references
from .trajectories import Circle, Fixed, MinJerk, PaperTwoLink, Trajectory

ROW_WISE: tuple[type[Trajectory], ...] = (Fixed, MinJerk, Circle, PaperTwoLink)
"""Trajectory classes whose ``sample_many`` is computed sample by sample (module docstring)."""
CHUNK = 1 << 16
"""Samples per ``sample_many`` call for the :data:`ROW_WISE` classes (bounds the temporaries)."""


def cuts(traj: Trajectory, n: int, block: int) -> list[int]:
    """The boundaries ``[0, …, n]`` of the calls :func:`sample_run` makes (module docstring)."""
    if type(traj) not in ROW_WISE:
        return [*range(0, n, block), n]
    step = max(block, CHUNK // block * block)
    out = [*range(0, n, step), n]
    if n > 1 and n % block == 1 and out[-2] != n - 1:  # the loop's last block is one sample
        out.insert(-1, n - 1)
    return out


def sample_run(
    traj: Trajectory, n: int, dt: float, dim: int, block: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x_d, ẋ_d, ẍ_d)``, each ``(n, dim)``, at ``t_k = k dt`` as the loop's blocks give them.

    Raises
    ------
    TrajectoryError
        As :func:`~taskspace._bounds.sample_references` (a failing or non-finite call).
    """
    edges = cuts(traj, n, block)
    parts = [
        sample_references(traj, np.arange(a, b) * dt, dim) for a, b in itertools.pairwise(edges)
    ]
    if len(parts) == 1:  # C-contiguous float64, as the concatenation gives them
        x, xd, xdd = (np.ascontiguousarray(a) for a in parts[0])
    else:
        x, xd, xdd = (np.concatenate([p[j] for p in parts]) for j in range(3))
    return x, xd, xdd


__all__ = ["CHUNK", "ROW_WISE", "cuts", "sample_run"]
