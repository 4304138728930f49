"""The URDF's joint limits in the controller: effort, speed and position.

:class:`JointLimits` reads the limits of an arm per degree of freedom (in joint angles,
:mod:`taskspace.joints`). :class:`LimitShaper` turns the controller's joint torque

.. math:: \\tau_0 = T(J)\\,\\mathrm{PID}(e) + g(q) - D\\dot q

into one that respects them, every control period, in three stages:

1. **Redundant arms: a repulsive term in the null space.** In a zone of width
   ``ρ_i = min(POSITION_ZONE · range_i, POSITION_ZONE_MAX)`` inside each position limit,
   at a distance ``d_i < ρ_i`` from it, a critically damped spring
   ``τ_p,i = M_ii [±ω² (ρ_i − d_i) − 2ω q̇_i]`` (``±`` away from the limit,
   ``ω = 1/(POSITION_PERIODS dt)``) is added through the task's null space,
   ``Nᵀ τ_p`` with ``N = I − J⁺J``: it moves the joint away without disturbing the
   task (the self-motion a redundant arm has). Non-redundant arms skip this stage.
2. **Speed and position: an acceleration clamp (a brake).** Each joint gets a speed
   window that shrinks near its position limits,

   .. math::

      \\dot q_{i}^{max} = \\min\\left(v_i, \\frac{u_i - q_i}{T_p}\\right), \\qquad
      \\dot q_{i}^{min} = \\max\\left(-v_i, \\frac{l_i - q_i}{T_p}\\right),

   (``v_i`` the URDF velocity, ``l_i, u_i`` the position limits, ``T_p`` =
   ``POSITION_TIME_PERIODS · dt``: a joint approaches its limit no faster than
   exponentially and is pushed back from beyond it) and its acceleration is kept
   within ``(q̇^{min/max} − q̇) / T_v`` (``T_v = VELOCITY_PERIODS · dt``). The model's
   forward dynamics gives the acceleration ``q̈₀ = FD(q, q̇, τ)`` (the plant's:
   :func:`~taskspace.joint_physics.dynamics_functions`, ABA, or ``M⁻¹(τ − C q̇ − g)`` for
   an arm with mimic joints, which ABA does not take); where it leaves the
   window it is clipped and the torque recomputed by inverse dynamics,
   ``τ = RNEA(q, q̇, clip(q̈₀))`` (exact on the model: only the clipped joints'
   accelerations change). The task command itself is not rescaled: the joints that
   would go too fast are braked.
3. **Effort: saturation.** ``τ = clip(τ, −effort, effort)``; the controller hands the
   clipped share to the PID's anti-windup (as for motor voltages).

Each stage that acts on a joint sets a bit in that joint's activity code of the step:
:data:`EFFORT` (1, torque clipped), :data:`VELOCITY` (2, acceleration clamped by the
speed limit), :data:`POSITION` (4, by a position limit or the null-space term)
(``Result.limit_activity``). A limit missing from the URDF (effort or velocity ≤ 0, a
continuous joint) is not applied.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ._numerics import symmetric_from_upper
from .joint_limits import JointLimits, LimitsMeta, dof_limits
from .joint_physics import dynamics_functions

if TYPE_CHECKING:
    from .arm import Arm

EFFORT, VELOCITY, POSITION = 1, 2, 4
"""Bits of a joint's limit-activity code: torque clipped, speed braked, position limit."""
POSITION_ZONE = 0.1
"""Width of the null-space repulsive zone as a share of the joint's range."""
POSITION_ZONE_MAX = 0.2
"""Largest zone width [rad or m]."""
POSITION_PERIODS = 10.0
"""``ω = 1 / (POSITION_PERIODS · dt)`` [rad/s] of the null-space spring."""
POSITION_TIME_PERIODS = 20.0
"""``T_p`` in control periods: the time constant of the approach to a position limit."""
VELOCITY_PERIODS = 2.0
"""``T_v`` in control periods: how fast the clamp brings a speed back into its window."""


class LimitShaper:
    """Applies the limits of :class:`JointLimits` to a torque (module docstring).

    Parameters
    ----------
    arm :
        The model arm (forward and inverse dynamics, joint inertias).
    limits :
        The limits; default :meth:`JointLimits.from_arm`.
    """

    def __init__(self, arm: Arm, limits: JointLimits | None = None) -> None:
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
        self._neg_vel = -limits.velocity
        self._lo_all = np.where(bounded, lo, -np.inf)
        self._hi_all = np.where(bounded, hi, np.inf)
        self._q_all = np.array(  # q index of each DOF (a continuous joint's cos: unbounded)
            [_q_index(arm.model, i) for i in range(arm.nv)], dtype=int
        )
        self._eff = limits.effort
        self._eff_on = bool(np.isfinite(self._eff).any())
        self._on = bool(self._pos_v.size or np.isfinite(self._vel).any())
        self.redundant = arm.nv > arm.task_dim
        self.codes = np.zeros(arm.nv, dtype=np.int8)
        self.acted = False
        """True when :attr:`codes` has a bit set this step (a Python bool: no array test)."""
        self._data = arm.model.createData()
        self._fd = dynamics_functions(arm.model)[0]  # the plant's FD: ABA, or M⁻¹ for mimics
        # the same bounds as Python floats for the per-step test (one float per DOF)
        self._q_list = self._q_all.tolist()
        self._vel_list = self._vel.tolist()
        self._lo_list, self._hi_list = self._lo_all.tolist(), self._hi_all.tolist()
        self._pos_list = self._pos_v.tolist()
        self._lo_in_list, self._hi_in_list = self._lo_in.tolist(), self._hi_in.tolist()
        self._eff_list = self._eff.tolist()

    def shape(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        tau: NDArray[np.float64],
        J: NDArray[np.float64] | None,
        dt: float,
    ) -> NDArray[np.float64]:
        """Stages 1 and 2 (module docstring) on ``tau``; :meth:`clip` applies stage 3.

        Returns the new torque (``tau`` itself when no limit acts). :attr:`codes` holds
        this step's activity bits per joint. The tests whether a stage acts run on Python
        floats (the same IEEE operations as the array forms, a fraction of their cost);
        a stage that acts runs on arrays.
        """
        if self.acted:
            self.codes[:] = 0
            self.acted = False
        if not self._on:
            return tau
        ql = q.tolist()
        theta = [ql[i] for i in self._q_list]  # joint angles (±inf bounds where there are none)
        if self.redundant and J is not None and self._pos_list:
            lo_in, hi_in = self._lo_in_list, self._hi_in_list
            for k, i in enumerate(self._pos_list):
                if theta[i] < lo_in[k] or theta[i] > hi_in[k]:
                    th = np.array(theta)[self._pos_v]
                    near = (th < self._lo_in) | (th > self._hi_in)
                    tau = tau + self._null_space_spring(q, th, v, near, J, dt)
                    break
        inv_tp = 1.0 / (POSITION_TIME_PERIODS * dt)
        t_v = VELOCITY_PERIODS * dt
        a = self._fd(self.arm.model, self._data, q, v, tau).tolist()
        vl, vel, lo, hi = v.tolist(), self._vel_list, self._lo_list, self._hi_list
        for i, th in enumerate(theta):
            reach = vl[i] + t_v * a[i]  # the speed the acceleration would reach in T_v
            if reach > min(vel[i], (hi[i] - th) * inv_tp) or reach < max(
                -vel[i], (lo[i] - th) * inv_tp
            ):
                return self._brake(q, v, tau, np.array(a), np.array(theta), dt)
        return tau  # the common case: one ABA

    def _brake(
        self,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        a: np.ndarray,
        theta: np.ndarray,
        dt: float,
    ) -> np.ndarray:
        """Stage 2 when an acceleration ``a = FD(q, q̇, τ)`` leaves its window: clamp, RNEA."""
        inv_tp = 1.0 / (POSITION_TIME_PERIODS * dt)
        v_max = np.minimum(self._vel, (self._hi_all - theta) * inv_tp)
        v_min = np.maximum(self._neg_vel, (self._lo_all - theta) * inv_tp)
        t_v = VELOCITY_PERIODS * dt
        a_hi, a_lo = (v_max - v) / t_v, (v_min - v) / t_v
        clamped, hit = self._clamp(q, v, tau, a, a_lo, a_hi)
        by_position = (v_max < self._vel) | (v_min > self._neg_vel)
        codes = self.codes
        codes[hit & by_position] |= POSITION
        codes[hit & ~by_position] |= VELOCITY
        self.acted = True
        return np.array(pin.rnea(self.arm.model, self._data, q, v, clamped))

    def _clamp(
        self,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        a: np.ndarray,
        a_lo: np.ndarray,
        a_hi: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations with the joints outside their window held at its edge.

        The joint furthest outside its window (relative to the window's width) is held
        at the edge, as if braked; the other (free) joints move under their own commanded
        torques, ``M_FF q̈_F = τ_F − h_F − M_FC q̈_C`` (``h = RNEA(q, q̇, 0)``); repeated
        while a free joint is outside its window (at most nv times).
        """
        model, data = self.arm.model, self._data
        nv = self.arm.nv
        held = np.zeros(nv, dtype=bool)
        M = symmetric_from_upper(pin.crba(model, data, q))
        h = np.array(pin.rnea(model, data, q, v, np.zeros(nv)))
        scale = np.maximum(a_hi - a_lo, 1e-12)
        lo, hi, sc = a_lo.tolist(), a_hi.tolist(), scale.tolist()
        for _ in range(nv):
            worst = _worst(a, lo, hi, sc, held)
            if worst < 0:
                break
            held[worst] = True  # the joint furthest outside its window is braked first
            a[worst] = min(max(a[worst], a_lo[worst]), a_hi[worst])
            free = np.flatnonzero(~held)
            if not free.size:
                break
            fixed = np.flatnonzero(held)  # M[np.ix_(free, held)] is M[free[:, None], fixed]
            rhs = tau[free] - h[free] - M[free[:, None], fixed] @ a[fixed]
            a[free] = np.linalg.solve(M[free[:, None], free], rhs)
        return np.clip(a, a_lo, a_hi), held

    def _null_space_spring(
        self,
        q: np.ndarray,
        theta: np.ndarray,
        v: np.ndarray,
        near: np.ndarray,
        J: np.ndarray,
        dt: float,
    ) -> np.ndarray:
        """``Nᵀ τ_p``: the repulsive spring of stage 1 through the task's null space."""
        k = np.flatnonzero(near)
        i = self._pos_v[k]
        low = theta[k] < self._lo_in[k]
        away = np.where(low, 1.0, -1.0)
        d = np.where(low, theta[k] - self._lo[k], self._hi[k] - theta[k])
        depth = np.clip(self._zone[k] - d, 0.0, None)
        omega = 1.0 / (POSITION_PERIODS * dt)
        m_diag = np.diag(pin.crba(self.arm.model, self._data, q))
        spring = np.zeros(self.arm.nv)
        spring[i] = m_diag[i] * (away * omega * omega * depth - 2.0 * omega * v[i])
        self.codes[i] |= POSITION
        self.acted = True
        return spring - J.T @ (np.linalg.pinv(J.T) @ spring)  # Nᵀ τ_p, N = I − J⁺J

    def clip(
        self, tau: NDArray[np.float64], bias: NDArray[np.float64] | float = 0.0
    ) -> tuple[np.ndarray, float]:
        """Effort saturation in place; the delivered share ``s`` (≤ 1) of ``τ − bias``.

        The torque beyond ``bias`` (the controller's ``g(q) − D q̇``) is scaled by the
        largest ``s ≤ 1`` that keeps every joint within ``±effort``,
        ``τ = bias + s (τ − bias)``, so the joints' accelerations keep their direction
        (an independent clip per joint would turn the arm's motion); whatever is still
        beyond ``effort`` (``|bias| > effort``) is then clipped per joint.
        """
        if not self._eff_on:
            return tau, 1.0
        for t, e in zip(tau.tolist(), self._eff_list, strict=True):  # the test on floats
            if abs(t) > e:
                break
        else:
            return tau, 1.0
        eff = self._eff
        mag = np.abs(tau)
        over = mag > eff
        b = np.broadcast_to(np.asarray(bias, dtype=float), tau.shape)
        d = tau - b
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(d > 0, (eff - b) / d, np.where(d < 0, (-eff - b) / d, np.inf))
        s = float(np.clip(np.min(room[over]), 0.0, 1.0))
        new = b + s * d
        np.clip(new, -eff, eff, out=new)
        self.codes[over] |= EFFORT
        self.acted = True
        tau[:] = new
        return tau, s


def _worst(
    a: np.ndarray, lo: list[float], hi: list[float], scale: list[float], held: np.ndarray
) -> int:
    """The free joint furthest outside its window ``[lo, hi]`` (relative to ``scale``), or −1.

    ``argmax(where(held, 0, max(a − hi, lo − a) / scale))`` when that maximum is > 0, on
    Python floats (the same operations); non-finite accelerations take the array form.
    """
    al = a.tolist()
    if not math.isfinite(sum(al)):
        excess = np.where(held, 0.0, np.maximum(a - hi, lo - a) / scale)
        worst = int(np.argmax(excess))
        return -1 if excess[worst] <= 0.0 else worst  # NaN: held, as the array loop did
    worst, top = -1, 0.0
    for i, is_held in enumerate(held.tolist()):
        if not is_held:
            ex = max(al[i] - hi[i], lo[i] - al[i]) / scale[i]
            if ex > top:
                worst, top = i, ex
    return worst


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
    "POSITION_TIME_PERIODS",
    "POSITION_ZONE",
    "POSITION_ZONE_MAX",
    "VELOCITY",
    "VELOCITY_PERIODS",
    "JointLimits",
    "LimitShaper",
    "LimitsMeta",
    "dof_limits",
]
