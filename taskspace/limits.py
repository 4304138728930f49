"""The URDF's joint limits in the controller: effort, speed and position.

:class:`JointLimits` reads the limits of an arm per degree of freedom (in joint angles,
:mod:`taskspace.joints`). :class:`LimitShaper` turns the controller's joint torque

.. math:: \\tau_0 = T(J)\\,\\mathrm{PID}(e) + g(q) - D\\dot q

into one that respects them, in three stages, every control period:

1. **Position limits: a repulsive term.** In a zone of width
   ``ρ_i = min(POSITION_ZONE · range_i, POSITION_ZONE_MAX)`` inside each limit, at a
   distance ``d_i < ρ_i`` from it, a critically damped spring pushes the joint back:

   .. math:: \\tau_{p,i} = \\pm M_{ii}(q)\\,[\\omega^2(\\rho_i - d_i) - 2\\omega\\dot q_{\\to}]

   (``±`` away from the limit, ``q̇→ ≥ 0`` the speed towards it, ``ω = 1/(POSITION_PERIODS
   dt)``, ``M_ii`` the model's joint inertia). The part of the task torque that pushes
   the joint into the limit is scaled by ``d_i / ρ_i`` (zero at the limit). On a
   *redundant* arm (nv > task rows) the spring acts through the null space of the task,
   ``N^T τ_p`` with ``N = I − J⁺J``, while every joint is in the outer half of its zone;
   it is blended into the full ``τ_p`` as the deepest joint crosses into the inner half
   (``d < ρ/2``), where the joint limit wins over the task.
2. **Speed limits: a brake.** Above ``VELOCITY_MARGIN · velocity_i`` the task torque that
   accelerates the joint further is scaled down linearly (to zero at the limit) and a
   brake ``−M_ii (|q̇_i| − VELOCITY_MARGIN v_i) sign(q̇_i) / (VELOCITY_PERIODS dt)`` is
   added. The task command is not rescaled: the brake acts on the joints that are fast.
3. **Effort: saturation.** ``τ = clip(τ, −effort, effort)``; the controller hands the
   clipped share to the PID's anti-windup (as for motor voltages).

Each stage that acts on a joint sets a bit in that joint's activity code of the step:
:data:`EFFORT` (1), :data:`VELOCITY` (2), :data:`POSITION` (4) (``Result.limit_activity``).
A limit missing from the URDF (effort or velocity ≤ 0, a continuous joint) is not applied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

EFFORT, VELOCITY, POSITION = 1, 2, 4
"""Bits of a joint's limit-activity code: torque clipped, speed braked, position term."""
POSITION_ZONE = 0.1
"""Width of the repulsive zone as a share of the joint's range."""
POSITION_ZONE_MAX = 0.2
"""Largest zone width [rad or m]."""
POSITION_PERIODS = 10.0
"""``ω = 1 / (POSITION_PERIODS · dt)`` [rad/s] of the repulsive spring."""
VELOCITY_MARGIN = 0.9
"""Share of the velocity limit from which the brake acts."""
VELOCITY_PERIODS = 4.0
"""Time constant of the brake in control periods."""


def dof_limits(arm: Any) -> tuple[np.ndarray, np.ndarray]:
    """Per-DOF position limits ``(lower, upper)`` (nv,) in joint angles [rad or m].

    From the URDF (``model.lower/upperPositionLimit``); ``∓inf`` for a continuous joint
    or a joint without a usable range (lower ≥ upper, or not finite).
    """
    lo, hi = np.full(arm.nv, -np.inf), np.full(arm.nv, np.inf)
    model = arm.model
    for j in model.joints[1:]:
        if j.nq != j.nv:  # continuous joint: (cos θ, sin θ), any angle
            continue
        q_sl, v_sl = slice(j.idx_q, j.idx_q + j.nq), slice(j.idx_v, j.idx_v + j.nv)
        a, b = model.lowerPositionLimit[q_sl], model.upperPositionLimit[q_sl]
        ok = np.isfinite(a) & np.isfinite(b) & (a < b)
        lo[v_sl] = np.where(ok, a, -np.inf)
        hi[v_sl] = np.where(ok, b, np.inf)
    return lo, hi


def _positive_or_inf(values: Any, nv: int) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1)[:nv]
    return np.where(np.isfinite(arr) & (arr > 0), arr, np.inf)


@dataclass(frozen=True)
class JointLimits:
    """The limits of an arm per degree of freedom (nv,); ``±inf`` where there is none.

    Attributes
    ----------
    lower, upper :
        Position limits in joint angles [rad, m] (:func:`dof_limits`).
    velocity :
        Speed limits ``|q̇_i| ≤ velocity_i`` [rad/s, m/s] (URDF ``velocity``).
    effort :
        Torque limits ``|τ_i| ≤ effort_i`` [N·m, N] (URDF ``effort``).
    names :
        Joint names, in the order of q̇.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    names: tuple[str, ...]

    @classmethod
    def from_arm(cls, arm: Any) -> JointLimits:
        """The URDF limits of ``arm`` (``model.effortLimit``, ``velocityLimit``, …)."""
        lo, hi = dof_limits(arm)
        nv = arm.nv
        return cls(
            lo,
            hi,
            _positive_or_inf(arm.model.velocityLimit, nv),
            _positive_or_inf(arm.model.effortLimit, nv),
            tuple(_dof_names(arm)),
        )

    def to_meta(self) -> dict[str, Any]:
        """JSON-able form (``None`` for a missing limit), as kept in ``Result.meta``."""

        def plain(a: np.ndarray) -> list[float | None]:
            return [float(v) if math.isfinite(v) else None for v in a]

        return {
            "lower": plain(self.lower),
            "upper": plain(self.upper),
            "velocity": plain(self.velocity),
            "effort": plain(self.effort),
            "names": list(self.names),
        }

    @classmethod
    def from_meta(cls, d: dict[str, Any]) -> JointLimits:
        """Inverse of :meth:`to_meta`."""

        def arr(key: str, missing: float) -> np.ndarray:
            return np.array([missing if v is None else float(v) for v in d[key]])

        return cls(
            arr("lower", -np.inf),
            arr("upper", np.inf),
            arr("velocity", np.inf),
            arr("effort", np.inf),
            tuple(d.get("names", ())),
        )


def _dof_names(arm: Any) -> list[str]:
    names = []
    for jid in range(1, arm.model.njoints):
        nv = arm.model.joints[jid].nv
        name = str(arm.model.names[jid])
        names += [name] if nv == 1 else [f"{name}[{k}]" for k in range(nv)]
    return names


class LimitShaper:
    """Applies the limits of :class:`JointLimits` to a torque (module docstring).

    Parameters
    ----------
    arm :
        The model arm (joint inertias ``M_ii`` from its CRBA).
    limits :
        The limits; default :meth:`JointLimits.from_arm`.
    """

    def __init__(self, arm: Any, limits: JointLimits | None = None) -> None:
        self.arm = arm
        self.limits = limits = JointLimits.from_arm(arm) if limits is None else limits
        lo, hi = limits.lower, limits.upper
        bounded = np.isfinite(lo) & np.isfinite(hi)
        self._pos_v = np.flatnonzero(bounded)  # DOFs with position limits …
        self._pos_q = np.array(  # … and their entries of q (one-DOF joints: q = θ)
            [_q_index(arm.model, int(i)) for i in self._pos_v], dtype=int
        )
        width = np.where(bounded, hi - lo, 0.0)[self._pos_v]
        self._zone = np.minimum(POSITION_ZONE * width, POSITION_ZONE_MAX)
        self._lo, self._hi = lo[self._pos_v], hi[self._pos_v]
        self._lo_in, self._hi_in = self._lo + self._zone, self._hi - self._zone
        self._vel = limits.velocity
        self._vel_on = bool(np.isfinite(self._vel).any())
        self._vel_brake = VELOCITY_MARGIN * self._vel
        self._eff = limits.effort
        self._eff_on = bool(np.isfinite(self._eff).any())
        self.redundant = arm.nv > arm.task_dim
        self.codes = np.zeros(arm.nv, dtype=np.int8)

    def shape(
        self, q: np.ndarray, v: np.ndarray, tau_task: np.ndarray, tau: np.ndarray, J: Any, dt: float
    ) -> np.ndarray:
        """The limited torque; ``tau`` = ``tau_task`` + the other terms (modified in place).

        Position and speed stages first (they change ``tau``); :meth:`clip` then applies
        the effort limit. :attr:`codes` holds this step's activity bits per joint.
        """
        codes = self.codes
        codes[:] = 0
        theta = q[self._pos_q]
        near = (theta < self._lo_in) | (theta > self._hi_in)
        fast = np.abs(v) > self._vel_brake if self._vel_on else None
        if not near.any() and (fast is None or not fast.any()):
            return tau
        M = pin.crba(self.arm.model, self.arm.data, q)
        m_diag = np.diag(M).copy()
        if fast is not None and fast.any():
            self._brake(v, tau_task, tau, m_diag, fast, dt)
        if near.any():
            self._repel(theta, v, tau_task, tau, m_diag, near, J, dt)
        return tau

    def _brake(
        self,
        v: np.ndarray,
        tau_task: np.ndarray,
        tau: np.ndarray,
        m_diag: np.ndarray,
        fast: np.ndarray,
        dt: float,
    ) -> None:
        """Speed stage: scale the accelerating task torque, add the brake (docstring)."""
        i = np.flatnonzero(fast)
        speed, sign = np.abs(v[i]), np.sign(v[i])
        limit, start = self._vel[i], self._vel_brake[i]
        push = tau_task[i] * sign > 0  # task torque accelerates the joint further
        keep = np.clip((limit - speed) / (limit - start), 0.0, 1.0)
        tau[i] -= np.where(push, (1.0 - keep) * tau_task[i], 0.0)
        tau[i] -= m_diag[i] * (speed - start) * sign / (VELOCITY_PERIODS * dt)
        self.codes[i] |= VELOCITY

    def _repel(
        self,
        theta: np.ndarray,
        v: np.ndarray,
        tau_task: np.ndarray,
        tau: np.ndarray,
        m_diag: np.ndarray,
        near: np.ndarray,
        J: Any,
        dt: float,
    ) -> None:
        """Position stage: gate the task torque into the limit, add the spring (docstring)."""
        k = np.flatnonzero(near)
        i = self._pos_v[k]
        low = theta[k] < self._lo_in[k]
        away = np.where(low, 1.0, -1.0)  # direction of the push back
        zone = self._zone[k]
        d = np.where(low, theta[k] - self._lo[k], self._hi[k] - theta[k])
        depth = np.clip(zone - d, 0.0, None)
        toward = np.maximum(-away * v[i], 0.0)  # speed towards the limit
        omega = 1.0 / (POSITION_PERIODS * dt)
        spring = np.zeros(self.arm.nv)
        spring[i] = away * m_diag[i] * (omega * omega * depth - 2.0 * omega * toward)
        pushing = tau_task[i] * away < 0.0
        gate = np.clip(d / zone, 0.0, 1.0)
        tau[i] -= np.where(pushing, (1.0 - gate) * tau_task[i], 0.0)
        if self.redundant and J is not None:
            inner = float(np.max(np.clip(1.0 - 2.0 * d / zone, 0.0, 1.0)))  # 0 outer, 1 at limit
            projected = spring - J.T @ (np.linalg.pinv(J.T) @ spring)  # Nᵀ τ_p, N = I − J⁺J
            spring = projected + inner * (spring - projected)
        tau += spring
        self.codes[i] |= POSITION

    def clip(self, tau: np.ndarray) -> tuple[np.ndarray, float]:
        """``clip(τ, ±effort)`` in place; the smallest delivered/commanded ratio (≤ 1)."""
        if not self._eff_on:
            return tau, 1.0
        mag = np.abs(tau)
        over = mag > self._eff
        if not over.any():
            return tau, 1.0
        ratio = float(np.min(self._eff[over] / mag[over]))
        np.clip(tau, -self._eff, self._eff, out=tau)
        self.codes[over] |= EFFORT
        return tau, ratio


def _q_index(model: pin.Model, iv: int) -> int:
    """Index in q of the one-DOF joint whose velocity index is ``iv``."""
    for j in model.joints[1:]:
        if j.idx_v <= iv < j.idx_v + j.nv:
            return int(j.idx_q + (iv - j.idx_v))
    raise IndexError(iv)


__all__ = [
    "EFFORT",
    "POSITION",
    "POSITION_PERIODS",
    "POSITION_ZONE",
    "POSITION_ZONE_MAX",
    "VELOCITY",
    "VELOCITY_MARGIN",
    "VELOCITY_PERIODS",
    "JointLimits",
    "LimitShaper",
    "dof_limits",
]
