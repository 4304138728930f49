"""Tasks: which rows of the 6-row frame Jacobian ``[v; ω]`` are controlled.

A task is a name (``"xy"``, ``"position"``, ``"pose"``) or explicit row indices 0-5 into
``[vx, vy, vz, ωx, ωy, ωz]``. :class:`TaskRows` is the one place that slices them: the
arm keeps one as ``arm.rows`` and every layer (controller, gains, simulate, CLI) asks it
for the index into the frame Jacobian and for the linear and angular rows.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .errors import ParameterError

TASKS: dict[str, tuple[int, ...]] = {
    "xy": (0, 1),
    "position": (0, 1, 2),
    "pose": (0, 1, 2, 3, 4, 5),
}
"""Named tasks: rows of the 6-row frame Jacobian [linear (x, y, z); angular (x, y, z)]."""


def task_rows(task: str | Sequence[int]) -> np.ndarray:
    """Row indices into [v; ω] selected by a task name or an explicit sequence."""
    if isinstance(task, str):
        if task not in TASKS:
            raise ParameterError(
                f"unknown task {task!r}; use one of {', '.join(TASKS)} or a sequence of row "
                "indices 0-5 into [vx, vy, vz, wx, wy, wz]"
            )
        return np.array(TASKS[task], dtype=int)
    try:
        rows = np.array(list(task), dtype=int)
    except (TypeError, ValueError) as err:
        raise ParameterError(
            f"task must be a name or a sequence of row indices, got {task!r}"
        ) from err
    if (
        rows.ndim != 1
        or rows.size == 0
        or rows.min() < 0
        or rows.max() > 5
        or len(set(rows)) != rows.size
    ):
        raise ParameterError(f"task rows must be distinct indices in 0..5, got {rows.tolist()}")
    return rows


class TaskRows:
    """The rows of ``[v; ω]`` a task controls, and the slices every layer needs.

    Parameters
    ----------
    rows :
        Distinct row indices 0-5 (checked by :func:`task_rows`).

    Attributes
    ----------
    rows :
        The row indices into ``[v; ω]``, shape (m,) (read-only).
    size :
        ``m``, the task dimension.
    index :
        Index into the 6 rows of a frame Jacobian (or a 6-vector): a ``slice`` when the
        rows are contiguous (a view, no copy), else the index array.
    linear, angular :
        Positions *within the task vector* of the linear (``rows < 3``, [m]) and angular
        (``rows ≥ 3``, [rad]) rows.
    linear_axes, angular_axes :
        The world axes (0, 1, 2 = x, y, z) of those rows.
    has_angular :
        True when the task has an orientation row.
    """

    __slots__ = (
        "_orientation",
        "angular",
        "angular_axes",
        "has_angular",
        "index",
        "linear",
        "linear_axes",
        "rows",
        "size",
    )

    def __init__(self, rows: Sequence[int] | np.ndarray) -> None:
        r = np.array(rows, dtype=int).reshape(-1)
        r.flags.writeable = False
        self.rows = r
        self.size = int(r.size)
        contiguous = r.size > 0 and bool(np.all(np.diff(r) == 1))
        self.index: slice | np.ndarray = slice(int(r[0]), int(r[-1]) + 1) if contiguous else r
        self.linear = np.flatnonzero(r < 3)
        self.angular = np.flatnonzero(r >= 3)
        self.linear_axes = r[self.linear]
        self.angular_axes = r[self.angular] - 3
        self.has_angular = bool(self.angular.size)
        # the three angular rows in axis order x, y, z (a slice when they are the last three)
        order = self.angular[np.argsort(self.angular_axes)]
        self._orientation: slice | np.ndarray | None = None
        if order.size == 3:
            last = order.tolist() == list(range(self.size - 3, self.size))
            self._orientation = slice(self.size - 3, self.size) if last else order

    def difference(
        self, xa: np.ndarray, xb: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Task error ``xa ⊖ xb`` of two task vectors, shape ``(size,)``.

        Position rows subtract. With all three angular rows the angular part is
        ``log₃(R_a R_bᵀ)``, ``R = exp₃(θ)`` (θ the angular entries in axis order x, y, z):
        the world-frame rotation from b to a, whose rate is the Jacobian's ω. With only
        some angular rows the components subtract, wrapped to (−π, π].

        The kernel of :meth:`~taskspace.Arm.task_difference` without its checks:
        ``xa`` and ``xb`` must be finite float64 vectors of length :attr:`size`; ``out``
        (optional, not aliasing them) receives the result.
        """
        e = np.subtract(xa, xb, out=out)
        ang = self._orientation
        if ang is not None:
            e[ang] = pin.log3(pin.exp3(xa[ang]) @ pin.exp3(xb[ang]).T)
        elif self.has_angular:
            idx = self.angular
            e[idx] = (e[idx] + np.pi) % (2 * np.pi) - np.pi
        return e

    def differences(self, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
        """Task errors ``xa[k] ⊖ xb[k]`` of two series of task vectors, shape ``(n, size)``.

        Row by row :meth:`difference` (the same numbers, bit for bit): the position rows
        and the wrapped angles of fewer than three angular rows are subtracted in one
        vectorized pass; with all three angular rows each sample's angular part is
        ``log₃(exp₃(θ_a) exp₃(θ_b)ᵀ)``.

        ``xa`` and ``xb`` must be finite float64 arrays of shape ``(n, size)`` (the
        result is new; they are not changed).
        """
        e = np.subtract(xa, xb)
        ang = self._orientation
        if ang is not None:
            exp3, log3 = pin.exp3, pin.log3
            w = [log3(exp3(a) @ exp3(b).T) for a, b in zip(xa[:, ang], xb[:, ang], strict=True)]
            e[:, ang] = np.array(w).reshape(-1, 3)
        elif self.has_angular:
            idx = self.angular
            e[:, idx] = (e[:, idx] + np.pi) % (2 * np.pi) - np.pi
        return e

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TaskRows) and np.array_equal(self.rows, other.rows)

    def __hash__(self) -> int:
        return hash(tuple(self.rows.tolist()))

    def __repr__(self) -> str:
        return f"TaskRows({self.rows.tolist()})"


__all__ = ["TASKS", "TaskRows", "task_rows"]
