"""Operational-space control (Khatib 1987): the mapping ``"osc"``, its Λ and J̇q̇.

The mapping object is :class:`OperationalSpace` (``ts.OperationalSpace``, also in
:mod:`taskspace.mappings`); this module holds it and the dynamics it needs, computed from
the model arm.

The task PID output ``a`` is a task **acceleration** [m/s², rad/s²]; the mapping turns it
into a joint torque through the task-space inertia ``Λ(q)``:

.. math::
    τ = J^T Λ(q)\\,(\\ddot x_d + \\mathrm{PID}(e) - \\dot J \\dot q) + C(q, \\dot q)\\dot q + g(q),
    \\qquad Λ = (J M^{-1} J^T)^{-1}

(``g`` added by the controller when ``gravity=True``; ``C q̇`` and the model's URDF
viscous joint damping ``D_urdf q̇`` when ``coriolis=True``).
With the model exact, ``ẍ = J M⁻¹(τ − C q̇ − g) + J̇ q̇ = ẍ_d + PID(e)``: every task row
becomes the same unit-mass double integrator, so one bandwidth serves position and
orientation on any arm (``kp`` [1/s²], ``ki`` [1/s³], ``kd`` [1/s] for every row;
:func:`taskspace.gains.suggest` sizes them). ``J̇ q̇`` is the end-effector frame's
classical acceleration at zero joint acceleration (Pinocchio:
``forwardKinematics(q, q̇, 0)`` + ``getFrameClassicalAcceleration``, LOCAL_WORLD_ALIGNED,
the frame of ``J``).

Near singularities ``Λ`` blows up along the lost directions. The inverse is damped on the
Jacobi-scaled matrix ``S = D^{-1/2} (J M⁻¹ Jᵀ) D^{-1/2}``, ``D = diag(J M⁻¹ Jᵀ)`` (unit-free,
so position and orientation rows compare): with ``S = V diag(s_i) Vᵀ``, eigenvalues
``s_i ≥ ε`` are inverted exactly and smaller ones as ``s_i / ε²`` (continuous at ``ε``,
zero at a singularity), so ``‖Λ‖ ≤ ‖D^{-1}‖ / ε``. The scaled eigenvalues of a pose task
are small even far from singularities (position and orientation rows are correlated
through the arm's length: on the Gen3-lite the median ``s_min`` is 2e-3), hence the small
default ``ε = 1e-5`` (:data:`THRESHOLD`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from ._mapping_base import Mapping
from ._numerics import symmetric_from_upper
from .errors import MappingError, ParameterError

if TYPE_CHECKING:
    from .arm import Arm

_LWA = pin.LOCAL_WORLD_ALIGNED
THRESHOLD = 1e-5
"""Default ``ε``: below the 1st percentile of ``s_min`` over random configurations of the
UR5, Panda, iiwa14 and Gen3-lite pose tasks (5e-6 … 2e-4), so ``Λ`` is exact on the
workspace and damped only within ``σ/σ_max ≈ √ε ≈ 0.003`` of a singularity."""


def task_inertia(J: np.ndarray, M: np.ndarray, threshold: float = THRESHOLD) -> np.ndarray:
    """The (damped) task-space inertia ``Λ = (J M⁻¹ Jᵀ)⁻¹`` [kg, kg·m²] (module docstring).

    Parameters
    ----------
    J :
        Task Jacobian (m, n).
    M :
        Joint-space inertia (n, n), symmetric positive definite.
    threshold :
        ``ε``: eigenvalues of the scaled ``J M⁻¹ Jᵀ`` below it are damped.
    """
    return damped_inverse(J @ np.linalg.solve(M, J.T), threshold)


def damped_inverse(A: np.ndarray, threshold: float = THRESHOLD) -> np.ndarray:
    """``A⁻¹`` of the SPD ``A = J M⁻¹ Jᵀ``, damped on its Jacobi scaling (module docstring).

    The scaling ``d_i = √max(A_ii, 10⁻³⁰⁰)`` and the damped inverse eigenvalues are taken
    on Python floats (m of each: the same IEEE operations as their array forms).
    """
    d = np.array([math.sqrt(max(a, 1e-300)) for a in A.diagonal().tolist()])
    dd = np.multiply.outer(d, d)
    s, V = np.linalg.eigh(A / dd)
    thr2 = threshold**2
    inv = [1.0 / max(x, threshold) if x >= threshold else max(x, 0.0) / thr2 for x in s.tolist()]
    return (V * np.array(inv)) @ V.T / dd


class OperationalSpace(Mapping):
    """Operational-space mapping ``τ = Jᵀ Λ(q) a``, name ``"osc"`` (:mod:`taskspace.osc`).

    The controller hands it the model inertia ``M(q)`` every step (:meth:`prepare`) and
    builds ``a = ẍ_d + PID(e) − J̇ q̇``; as a bare mapping, ``task_to_joint(J, a)`` is
    ``Jᵀ Λ a`` with the last prepared ``M``.

    Parameters
    ----------
    threshold :
        ``ε`` of the damped inverse near singularities (:func:`taskspace.osc.task_inertia`).
    coriolis :
        Also compensate ``C(q, q̇) q̇`` and the model's URDF viscous damping in joint
        space (the exact linearisation; without it ``J M⁻¹ (C + D) q̇`` remains as a task
        disturbance: 10.8° peak on an iiwa14 turn with its URDF damping of 0.5).
    """

    name = "osc"
    inverts = False

    def __init__(self, threshold: float = THRESHOLD, coriolis: bool = True) -> None:
        if not (np.isfinite(threshold) and 0.0 < threshold < 1.0):
            raise ParameterError(f"osc threshold must be in (0, 1), got {threshold!r}")
        self.threshold = float(threshold)
        self.coriolis = bool(coriolis)
        self._M: np.ndarray | None = None

    def __repr__(self) -> str:
        return f"OperationalSpace(threshold={self.threshold:g}, coriolis={self.coriolis})"

    def prepare(self, M: np.ndarray) -> None:
        """Set the joint-space inertia ``M(q)`` [kg·m²] used by the next mapping calls."""
        self._M = M

    def task_to_joint(self, J: np.ndarray, f: np.ndarray) -> np.ndarray:
        M = self._M
        if M is None or M.shape != (J.shape[1], J.shape[1]):
            raise MappingError(
                "the operational-space mapping needs the joint inertia M(q): use it through "
                "TaskSpaceController(..., mapping='osc'), or call prepare(arm.mass_matrix(q))"
            )
        return np.dot(task_inertia(J, M, self.threshold) @ f, J)


class TaskDynamics(NamedTuple):
    """The model's joint inertia and task-space inertia at one configuration."""

    M: np.ndarray  #: joint inertia M(q) (n, n) [kg·m²]
    MinvJt: np.ndarray  #: M⁻¹ Jᵀ (n, m)
    Lam: np.ndarray  #: Λ = (J M⁻¹ Jᵀ)⁻¹ (m, m), damped near singularities


def task_dynamics(
    arm: Arm, q: np.ndarray, J: np.ndarray, threshold: float = THRESHOLD
) -> TaskDynamics:
    """``M``, ``M⁻¹Jᵀ`` and the damped ``Λ`` at ``q`` (one CRBA, one solve, one m×m eigh)."""
    M = symmetric_from_upper(pin.crba(arm.model, arm.data, q))  # CRBA fills the upper triangle
    MinvJt = np.linalg.solve(M, J.T)
    return TaskDynamics(M, MinvJt, damped_inverse(J @ MinvJt, threshold))


def bias_acceleration(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, frame: int
) -> np.ndarray:
    """``J̇ q̇`` (6,) of ``frame`` [m/s², rad/s²], LOCAL_WORLD_ALIGNED (module docstring)."""
    pin.forwardKinematics(model, data, q, v, _zeros(model.nv))
    return np.asarray(pin.getFrameClassicalAcceleration(model, data, frame, _LWA).vector)


class OscTorque(NamedTuple):
    """What :func:`osc_torque` computes: the torque, the task dynamics and g(q) if it was needed."""

    tau: np.ndarray  #: Jᵀ Λ (a − J̇ q̇) [+ C q̇ + D_urdf q̇] (n,) [N·m]
    dyn: TaskDynamics  #: M, M⁻¹Jᵀ, Λ at q
    g: np.ndarray | None  #: g(q) (n,) [N·m] when ``coriolis`` (to cancel RNEA's gravity), else None


def osc_torque(
    mapping: OperationalSpace, arm: Arm, q: np.ndarray, v: np.ndarray, J: np.ndarray, a: np.ndarray
) -> OscTorque:
    """``τ = Jᵀ Λ (a − J̇ q̇) [+ C q̇]`` for the task rows of ``arm`` (no gravity), and Λ, M, g."""
    model, data = arm.model, arm.data
    dyn = task_dynamics(arm, q, J, mapping.threshold)
    jdot_v = bias_acceleration(model, data, q, v, arm.ee_id)[arm.rows.index]
    tau = np.dot(dyn.Lam @ (a - jdot_v), J)
    g = None
    if mapping.coriolis:  # C q̇ and the model's URDF viscous damping: the velocity torques
        g = pin.computeGeneralizedGravity(model, data, q)
        tau += pin.rnea(model, data, q, v, _zeros(model.nv)) - g
        tau += model.damping * v
    return OscTorque(tau, dyn, g)


def _zeros(n: int) -> np.ndarray:
    """A read-only zero vector of length ``n`` (made once per size)."""
    if n not in _ZEROS:
        z = np.zeros(n)
        z.flags.writeable = False
        _ZEROS[n] = z
    return _ZEROS[n]


_ZEROS: dict[int, np.ndarray] = {}


__all__ = [
    "OperationalSpace",
    "OscTorque",
    "TaskDynamics",
    "bias_acceleration",
    "damped_inverse",
    "osc_torque",
    "task_dynamics",
    "task_inertia",
]
