"""A posture task in the null space of the main task, for redundant arms.

``TaskSpaceController(..., nullspace=Posture(q_ref, kp, kd))`` adds the joint-space PD

.. math:: τ_0 = K_p\\,(q_{ref} ⊖ q) - K_d\\,\\dot q

projected so that it does not disturb the task:

* ``"kinematic"``: ``τ_N = (I − J⁺J) τ_0`` — the classic redundancy resolution
  ``J⁺ẋ + (I − J⁺J) q̇₀`` for the mappings whose output is a joint-space image of a task
  displacement (J⁻¹, J⁺, DLS: ``J (I − J⁺J) = 0``, the posture moves no task
  coordinate). ``I − J⁺J = I − V_r V_rᵀ`` from the SVD of J (rank r, singular values
  below ``rcond σ_max`` cut), an exact orthogonal projector even near singularities.
* ``"dynamic"``: ``τ_N = (I − Jᵀ J̄ᵀ) τ_0`` with the dynamically consistent inverse
  ``J̄ = M⁻¹Jᵀ Λ``, ``Λ = (J M⁻¹ Jᵀ)⁻¹`` (Khatib 1987) — for torque-level task control
  (Jᵀ, ``"osc"``): ``J M⁻¹ τ_N = 0``, the posture torque causes no task acceleration.

``"auto"`` (default) picks ``"kinematic"`` for J⁻¹/J⁺/DLS and ``"dynamic"`` for Jᵀ and
osc. ``K_d`` damps the self-motion that the task PID cannot see, without the task
drag of a plain ``joint_damping`` (−D q̇ acts on the task directions too).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .errors import DimensionError, ParameterError
from .osc import THRESHOLD, TaskDynamics, task_inertia

if TYPE_CHECKING:
    from .arm import Arm

Projector = Literal["auto", "kinematic", "dynamic"]


def _gain(name: str, value: ArrayLike, nv: int | None = None) -> np.ndarray | float:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ParameterError(f"Posture {name} must be a number or an array, got {value!r}") from err
    if not np.isfinite(arr).all() or (arr < 0).any() or arr.ndim > 1:
        raise ParameterError(
            f"Posture {name} must be finite and >= 0 (scalar or per joint), got {value!r}"
        )
    if arr.ndim == 1 and nv is not None and arr.shape != (nv,):
        raise DimensionError(f"Posture {name} must be a scalar or shape ({nv},), got {arr.shape}")
    return float(arr) if arr.ndim == 0 else arr


def kinematic_projector(J: np.ndarray, rcond: float = 1e-6) -> np.ndarray:
    """``N = I − J⁺J = I − V_r V_rᵀ`` (n, n) from the SVD of ``J`` (module docstring)."""
    _, s, Vt = np.linalg.svd(J, full_matrices=True)
    rank = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
    Vr = Vt[:rank]
    return np.eye(J.shape[1]) - Vr.T @ Vr


def dynamic_projector(J: np.ndarray, M: np.ndarray, threshold: float = THRESHOLD) -> np.ndarray:
    """``N = I − Jᵀ J̄ᵀ`` (n, n), ``J̄ᵀ = Λ J M⁻¹`` (Λ: :func:`~taskspace.osc.task_inertia`)."""
    Jbar_t = task_inertia(J, M, threshold) @ np.linalg.solve(M, J.T).T
    return np.eye(J.shape[1]) - J.T @ Jbar_t


class Posture:
    """Joint-space posture PD toward ``q_ref``, projected into the task's null space.

    Parameters
    ----------
    q_ref :
        Preferred configuration (nq,) [rad], e.g. the start ``q0`` or mid-range
        (:meth:`mid_range`, joint-limit avoidance).
    kp :
        Stiffness ``K_p`` [N·m/rad], scalar or per joint (nv,).
    kd :
        Damping ``K_d`` [N·m·s/rad], scalar or per joint (nv,).
    projector :
        ``"auto"``, ``"kinematic"`` or ``"dynamic"`` (module docstring).
    """

    def __init__(
        self,
        q_ref: Sequence[float] | np.ndarray,
        kp: float | Sequence[float] | np.ndarray,
        kd: float | Sequence[float] | np.ndarray,
        *,
        projector: Projector = "auto",
    ) -> None:
        if projector not in ("auto", "kinematic", "dynamic"):
            raise ParameterError(
                f"Posture projector must be 'auto', 'kinematic' or 'dynamic', got {projector!r}"
            )
        try:
            self.q_ref = np.array(q_ref, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as err:
            raise ParameterError(f"Posture q_ref must be joint angles, got {q_ref!r:.80}") from err
        if not np.isfinite(self.q_ref).all():
            raise ParameterError(f"Posture q_ref must be finite, got {self.q_ref.tolist()}")
        self.kp, self.kd = _gain("kp", kp), _gain("kd", kd)
        self.projector: Projector = projector

    @classmethod
    def mid_range(
        cls,
        arm: Arm,
        kp: float | Sequence[float] | np.ndarray,
        kd: float | Sequence[float] | np.ndarray,
        *,
        projector: Projector = "auto",
    ) -> Posture:
        """A posture at the middle of each joint's position limits (neutral where unlimited)."""
        lo, hi = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
        finite = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 1e10)
        q = np.where(finite, 0.5 * (lo + hi), arm.neutral())
        return cls(q, kp, kd, projector=projector)

    def __repr__(self) -> str:
        q = np.round(self.q_ref, 4).tolist()
        return f"Posture(q_ref={q}, kp={self.kp}, kd={self.kd}, projector={self.projector!r})"

    def bind(self, arm: Arm, inverts: bool) -> str:
        """Check the sizes against ``arm`` and resolve ``"auto"``; returns the projector used."""
        self.q_ref = arm.check_q(self.q_ref)
        self.kp, self.kd = _gain("kp", self.kp, arm.nv), _gain("kd", self.kd, arm.nv)
        if self.projector != "auto":
            return self.projector
        return "kinematic" if inverts else "dynamic"

    def reference_torque(self, arm: Arm, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``τ_0 = K_p (q_ref ⊖ q) − K_d q̇`` [N·m], before projection."""
        return self.kp * pin.difference(arm.model, q, self.q_ref) - self.kd * v

    def torque(
        self,
        arm: Arm,
        q: np.ndarray,
        v: np.ndarray,
        J: np.ndarray,
        dyn: TaskDynamics | None,
        kind: str,
    ) -> np.ndarray:
        """The projected posture torque ``τ_N = N τ_0`` [N·m] (``dyn`` for ``"dynamic"``).

        Dynamic: ``τ_N = τ_0 − Jᵀ Λ (M⁻¹Jᵀ)ᵀ τ_0`` (= ``(I − Jᵀ J̄ᵀ) τ_0``, M symmetric).
        """
        tau0 = self.reference_torque(arm, q, v)
        if kind == "kinematic":
            return kinematic_projector(J) @ tau0
        assert dyn is not None
        return tau0 - np.dot(dyn.Lam @ (tau0 @ dyn.MinvJt), J)


__all__ = ["Posture", "dynamic_projector", "kinematic_projector"]
