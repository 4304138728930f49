"""The sensing side of :class:`~taskspace.TaskSpaceController`: kinematics and task error.

Per control period: the measured ``q``, ``q̇`` (checked cheaply), the task position ``x``
(the camera's, or the model FK of ``q`` on a dropout), the model Jacobian ``J`` (one
kinematic pass), the error ``e = x_d ⊖ x`` (:meth:`~taskspace.tasks.TaskRows.difference`
for a pose) and its rate ``ė = ẋ_d − J q̇``, and the PID's output.
"""

from __future__ import annotations

from math import isfinite as _isfinite
from typing import TYPE_CHECKING, Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ._controller_setup import check_measured_x, same_kinematics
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
    _rows: slice | NDArray[np.intp] | tuple[slice | NDArray[np.intp], None]
    _saturated: bool
    _ratio: float
    _deficit: NDArray[np.float64] | None
    _shared: _SharedPass | None

    def _share_measurement(self, kinematics: _SharedPass, true_arm: Arm) -> bool:
        """Take ``J`` from the simulation's measurement pass over ``true_arm``, if it can.

        ``kinematics`` is the loop's measurement of the true arm (it holds the frame
        Jacobian of the sample and the sample's ``Measurement``); when the model arm has
        the same kinematics (:func:`~taskspace._controller_setup.same_kinematics`), a
        step given exactly that measurement uses that Jacobian (the same numbers as a
        second pass) and skips the input checks: the loop's state is finite (checked
        every period) and its ``x`` is the forward kinematics of it. Cleared by
        ``reset``. Returns whether it shares.
        """
        share = same_kinematics(self.arm, true_arm)
        self._shared = kinematics if share else None
        self._shared_arm = self.arm
        return share

    def _kinematics(
        self, q: NDArray[np.float64], v: NDArray[np.float64], x: NDArray[np.float64] | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Checked ``q``, ``v``, the task position ``x`` (model FK on a dropout) and ``J``."""
        arm, shared = self.arm, self._shared
        if shared is not None and arm is self._shared_arm:  # the loop's own measurement
            _, q_m, v_m, x_m = shared.meas
            if q is q_m and v is v_m and x is x_m:
                return q, v, x, shared.frame_jacobian[self._rows]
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


class _SharedPass(Protocol):
    """The simulation's measurement pass (``simulate_log._TaskKinematics``) as seen here."""

    meas: tuple[float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
    frame_jacobian: NDArray[np.float64]  # the 6 x nv frame Jacobian of that sample


__all__ = ["Sensing"]
