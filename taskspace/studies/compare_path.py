"""The path of :func:`~taskspace.studies.compare.compare_mappings`: near a singularity and back.

From a well-conditioned start ``q0``, :func:`near_singular_configuration` finds the
configuration of lowest manipulability reachable by moving one joint (without crossing
the singularity); :class:`JointSegmentPath` is the true end effector's motion along the
joint segment ``q0 → q_near → q0``.
"""

from __future__ import annotations

import numpy as np

from .._validation import positive
from ..arm import Arm
from ..limits import dof_limits
from ..trajectories import Reference, Trajectory, min_jerk_profile


def near_singular_configuration(
    arm: Arm, q0: np.ndarray, singular_fraction: float = 0.1, samples: int = 61
) -> np.ndarray:
    """Configuration near a singularity, reached from ``q0`` by moving one joint.

    Moves each joint angle alone (:meth:`~taskspace.Arm.angles`, so continuous joints
    count once) from ``q0`` towards either limit (at most ±π away) in ``samples`` steps,
    stopping where the manipulability ``w = sqrt(det(J Jᵀ))`` falls below
    ``singular_fraction`` · w(q0), and returns the configuration of lowest ``w`` met: the
    joint segment ``q0 → q_near`` comes near a singularity without crossing it.
    """
    w0 = arm.manipulability(q0)
    lo, hi = dof_limits(arm)
    theta0 = arm.angles(q0)
    best, best_w = np.array(q0, dtype=float), np.inf
    for j in range(arm.nv):
        for end in (max(lo[j], theta0[j] - np.pi), min(hi[j], theta0[j] + np.pi)):
            for value in np.linspace(theta0[j], end, samples)[1:]:
                dq = np.zeros(arm.nv)
                dq[j] = value - theta0[j]
                q = arm.integrate(q0, dq)
                w = arm.manipulability(q)
                if w < singular_fraction * w0:
                    break  # do not cross the singularity
                if w < best_w:
                    best, best_w = q, w
    return best


class JointSegmentPath(Trajectory):
    """Task path of the true arm moving along the joint segment ``q0 → q_near → q0``.

    ``q(t) = q0 ⊕ s(t) Δ``, ``Δ = q_near ⊖ q0`` (nv,) (``pin.integrate`` /
    ``pin.difference``, so continuous joints move along their circle) with a min-jerk
    ``s`` from 0 to 1 in the first half of ``duration`` and back to 0 in the second;
    the reference is the true arm's task position ``x = FK(q)``, its velocity
    ``ẋ = J(q) q̇`` and acceleration ``ẍ = J q̈ + J̇ q̇`` (J̇ q̇ by a central difference
    of J along q̇). Angular rows of a pose task therefore carry the angular velocity
    ω [rad/s] the controller expects (:mod:`taskspace.controller`), not the derivative
    of a rotation vector.
    """

    def __init__(self, arm: Arm, q0: np.ndarray, q_near: np.ndarray, duration: float) -> None:
        duration = positive("duration [s]", duration)
        self.arm = arm
        self.q0 = arm.check_q(np.array(q0, dtype=float)).copy()
        self.dq = arm.difference(self.q0, q_near)
        self.duration: float = float(duration)
        self.dim = arm.task_dim

    def _progress(self, t: float) -> tuple[float, float, float]:
        half = 0.5 * self.duration
        if t <= half:
            return min_jerk_profile(t, half)
        s, sd, sdd = min_jerk_profile(t - half, half)
        return 1.0 - s, -sd, -sdd

    def sample(self, t: float) -> Reference:
        s, sd, sdd = self._progress(float(t))
        arm = self.arm
        q, qd, qdd = arm.integrate(self.q0, s * self.dq), sd * self.dq, sdd * self.dq
        J = arm.jacobian(q)
        h = 1e-6
        Jdot_qd = (
            (arm.jacobian(arm.integrate(q, h * qd)) - arm.jacobian(arm.integrate(q, -h * qd)))
            @ qd
            / (2 * h)
        )
        return Reference(self.arm.task_position(q), J @ qd, J @ qdd + Jdot_qd)


def near_singular_path(
    true_arm: Arm, q0: np.ndarray, q_near: np.ndarray, duration: float
) -> JointSegmentPath:
    """Task path of the true arm along ``q0 → q_near → q0`` (:class:`JointSegmentPath`)."""
    return JointSegmentPath(true_arm, q0, q_near, duration)


__all__ = ["JointSegmentPath", "near_singular_configuration", "near_singular_path"]
