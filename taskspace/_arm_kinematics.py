"""The arm's kinematics: forward kinematics, task coordinates and errors, Jacobians.

Every quantity comes from Pinocchio: the end-effector placement T = Fkin(q) (eq. 1 of the
paper) and the frame Jacobian (eq. 2-5) expressed ``LOCAL_WORLD_ALIGNED`` (origin at the
end effector, axes of the world frame), sliced to the task rows by the arm's
:class:`~taskspace.tasks.TaskRows`.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._arm_base import ArmBase
from ._validation import as_vector

_LWA = pin.LOCAL_WORLD_ALIGNED


class ArmKinematics(ArmBase):
    """Forward kinematics, task coordinates x(q), task errors and Jacobians of an arm.

    Task coordinates (:meth:`task_position`) are the end-effector position p [m] and,
    for angular rows, the rotation vector θ = log₃(R) [rad] of the end-effector
    orientation in the world frame. Task errors must be taken with
    :meth:`task_difference`, whose angular part log₃(R_a R_bᵀ) is the world-frame
    rotation whose rate is the ω of the Jacobian's angular rows.
    """

    def frame_placement(self, q: ArrayLike) -> pin.SE3:
        """World placement of the end-effector frame (eq. 1: T = Fkin(q))."""
        q = self.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.ee_id).copy()

    def _task_coordinates(self, M: pin.SE3) -> np.ndarray:
        if not self.rows.has_angular:
            return M.translation[self.rows.linear_axes]
        full = np.empty(6)
        full[:3] = M.translation
        full[3:] = pin.log3(M.rotation)
        return full[self.task_rows]

    def task_position(self, q: ArrayLike) -> np.ndarray:
        """End-effector task coordinates x(q), shape (task_dim,).

        Position rows are the world position [m] (eq. 6 for the two-link arm);
        angular rows are components of the rotation vector log₃(R) [rad].
        """
        q = self.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return self._task_coordinates(pin.updateFramePlacement(self.model, self.data, self.ee_id))

    def task_difference(self, xa: ArrayLike, xb: ArrayLike) -> np.ndarray:
        """Task error xa ⊖ xb, shape (task_dim,).

        Position rows subtract. When all three angular rows are in the task,
        the angular part is log₃(R_a R_bᵀ) with R = exp₃(θ) (θ in axis order x, y, z,
        whatever the order of the task rows): the world-frame rotation from b to a,
        whose rate is the Jacobian's ω. With only some angular rows the components
        subtract, wrapped to (-π, π] (exact for a rotation about one fixed axis, e.g. a
        planar arm's yaw).
        """
        xa = as_vector("xa", xa, self.task_dim)
        xb = as_vector("xb", xb, self.task_dim)
        return self.rows.difference(xa, xb)  # the kernel, shared with the controller

    def frame_jacobian(self, q: ArrayLike) -> np.ndarray:
        """The 6×nv frame Jacobian [J_v; J_ω] (eq. 2-3) in LOCAL_WORLD_ALIGNED."""
        q = self.check_q(q)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, _LWA)
        return J.reshape(6, self._nv)  # Pinocchio gives a one-joint J as (6,)

    def jacobian(self, q: ArrayLike) -> np.ndarray:
        """The task Jacobian: task rows of :meth:`frame_jacobian`, shape (task_dim, nv).

        ẋ = J q̇ (eq. 8); for the two-link arm it is eq. (7).
        """
        q = self.check_q(q)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, _LWA)
        return J[self.jacobian_index]  # (6,) for one joint: (rows, None) makes it m x 1

    def task_position_and_jacobian(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """x(q) and J(q) from one kinematic pass (the controllers' fast path)."""
        q = self.check_q(q)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, _LWA)
        return self._task_coordinates(self.data.oMf[self.ee_id]), J[self.jacobian_index]

    def manipulability(self, q: ArrayLike) -> float:
        """Yoshikawa's manipulability sqrt(det(J Jᵀ)); |det J| for a square J (eq. 13).

        0 for a task with more rows than joints (rank J ≤ nv < m: det(J Jᵀ) = 0 exactly,
        where its LU would give a rounding-sized value).
        """
        J = self.jacobian(q)
        if self.task_dim > self.nv:
            return 0.0
        return math.sqrt(max(float(np.linalg.det(J @ J.T)), 0.0))


__all__ = ["ArmKinematics"]
