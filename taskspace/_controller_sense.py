"""The sensing side of :class:`~taskspace.TaskSpaceController`: kinematics and task error.

Per control period: the measured ``q``, ``q̇`` (checked cheaply), the task position ``x``
(the camera's, or the model FK of ``q`` on a dropout), the model Jacobian ``J`` (one
kinematic pass), the error ``e = x_d ⊖ x`` (:meth:`~taskspace.tasks.TaskRows.difference`
for a pose) and its rate ``ė = ẋ_d − J q̇``, and the PID's output.
"""

from __future__ import annotations

from math import isfinite as _isfinite
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ._controller_setup import check_measured_x
from .arm import Arm
from .pid import PID

if TYPE_CHECKING:
    from .trajectories import Reference

_LWA = pin.LOCAL_WORLD_ALIGNED
_F64 = np.dtype(np.float64)


class Sensing:
    """The sensing side of :class:`~taskspace.TaskSpaceController` (a base class of it)."""

    arm: Arm
    pid: PID
    _pose: bool
    _Jv: NDArray[np.float64]
    _x_shape: tuple[int]
    _q_shape: tuple[int]
    _v_shape: tuple[int]
    _rows: slice | NDArray[np.intp]
    _saturated: bool
    _ratio: float
    _deficit: NDArray[np.float64] | None

    def _kinematics(
        self, q: NDArray[np.float64], v: NDArray[np.float64], x: NDArray[np.float64] | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Checked ``q``, ``v``, the task position ``x`` (model FK on a dropout) and ``J``."""
        arm = self.arm
        if not (  # fast path: finite float64 vectors of the right sizes (one test for both)
            q.__class__ is np.ndarray
            and v.__class__ is np.ndarray
            and q.dtype is _F64
            and v.dtype is _F64
            and q.shape == self._q_shape
            and v.shape == self._v_shape
            and _isfinite(sum(q.tolist()) + sum(v.tolist()))
        ):
            q, v = arm.check_q(q), arm.check_v(v)  # converts, or says what is wrong
        if x is not None and (
            x.__class__ is not np.ndarray or x.dtype is not _F64 or x.shape != self._x_shape
        ):
            x = check_measured_x(x, self._x_shape, arm.name)
        if x is None or not _isfinite(sum(x.tolist())):  # dropout (NaN): model FK, one pass
            x, J = arm.task_position_and_jacobian(q)
        else:  # the camera gives x; only J is needed (FK + frame Jacobian, one pass)
            J = pin.computeFrameJacobian(arm.model, arm.data, q, arm.ee_id, _LWA)[self._rows]
        return q, v, x, J

    def _task_command(
        self,
        ref: Reference,
        x: NDArray[np.float64],
        J: NDArray[np.float64],
        v: NDArray[np.float64],
        dt: float,
    ) -> NDArray[np.float64]:
        """The PID output for ``e = x_d ⊖ x`` and ``ė = ẋ_d − J q̇`` (written into the PID)."""
        pid, Jv = self.pid, self._Jv
        e, e_dot = pid.error, pid.error_rate
        if self._pose:
            xd = ref.x
            if (  # fast path: the checks of task_difference on a finite float64 vector
                xd.__class__ is np.ndarray
                and xd.dtype is _F64
                and xd.shape == self._x_shape
                and _isfinite(sum(xd.tolist()))
            ):
                self.arm.rows.difference(xd, x, out=e)
            else:
                e[:] = self.arm.task_difference(xd, x)  # converts, or says what is wrong
        else:
            np.subtract(ref.x, x, out=e)
        np.dot(J, v, out=Jv)
        np.subtract(ref.xd, Jv, out=e_dot)  # ė = ẋ_d − J q̇ (model J, measured q̇)
        return pid.update(e, e_dot, dt, self._saturated, self._ratio, self._deficit)


__all__ = ["Sensing"]
