"""Type aliases shared by the library's annotations (no runtime behaviour).

* :data:`FloatArray` — a float64 numpy array, what the validators in
  :mod:`taskspace._validation` return and most computations produce.
* :data:`JsonDict` — a JSON object as read from or written to a file (``meta``,
  run descriptions, summaries): string keys, values of any JSON type, so ``Any`` is
  the honest value type (each reader checks the keys it uses).
* :data:`TrajectoryLike` — what :func:`~taskspace.trajectories.as_trajectory` turns into a
  trajectory: a :class:`~taskspace.Trajectory`, or a fixed target (an array, a ``pin.SE3``,
  a ``(position, rotation)`` pair).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    import pinocchio as pin
    from numpy.typing import ArrayLike

    from .trajectories import Trajectory

FloatArray: TypeAlias = NDArray[np.float64]
"""A float64 array of any shape."""

JsonDict: TypeAlias = dict[str, Any]
"""A JSON object: string keys, values of any JSON type (numbers, strings, lists, objects)."""

TrajectoryLike: TypeAlias = "Trajectory | ArrayLike | pin.SE3"
"""A trajectory, or a fixed target that :func:`~taskspace.trajectories.as_trajectory` accepts."""

__all__ = ["FloatArray", "JsonDict", "TrajectoryLike"]
