"""Joint physics the URDF describes: viscous damping, Coulomb friction, position stops.

Pinocchio reads ``<dynamics damping="D" friction="F"/>`` into ``model.damping`` and
``model.friction`` and ``<limit lower upper>`` into ``model.lower/upperPositionLimit``;
it applies none of them. :class:`JointPhysics` collects what a
:class:`~taskspace.Plant` applies, and :func:`project_velocities` is the non-smooth
part of a substep (Coulomb friction and stops as impulses).

**Viscous damping** ``τ_d = -D q̇`` is integrated with the trapezoidal rule inside the
semi-implicit substep of length ``h``: with ``v̄ = (q̇_n + q̇_{n+1})/2 = q̇_n + (h/2) q̈``,

.. math::

    (M + \\tfrac h2 D)\\,\\ddot q = τ - C\\dot q - g - D\\,\\dot q_n

so the stepper's model carries ``(h/2) D`` as extra armature and ABA solves it at no
extra cost. It is unconditionally stable (a 1e-6 kg·m² finger with ``D = 1`` is fine at
any ``h``) and second order, like the rest of the scheme.

**Coulomb friction and stops** are set-valued, so they are impulses ``p`` [N·m·s] over
the substep, found from the velocity the smooth dynamics would give, ``v_free``:

.. math::

    \\dot q_{n+1} = v_{free} + W p,\\quad W = (M + \\tfrac h2 D)^{-1}

with, joint by joint, ``|p_i| <= h F_i`` and ``p_i = -h F_i \\operatorname{sign}
\\dot q_{n+1,i}`` when the joint slides (stick–slip: a joint whose friction can hold it
gets exactly ``q̇ = 0``; no regularising velocity scale, no creep, no chatter), and, for a
joint near a stop, ``b_{lo} <= \\dot q_{n+1,i} <= b_{up}`` chosen so that the trapezoidal
position update lands on the limit, with the stop pushing only outwards of the
limit (an inelastic stop: the approach velocity is removed, never reversed). This
is the maximal-dissipation velocity in the ``W⁻¹`` (kinetic-energy) metric: the
kinetic energy after the impulse is never more than before, so stops cannot add
energy. It is solved exactly by a small active-set iteration (:func:`project_velocities`).

Why not a regularised friction ``F tanh(q̇/v_s)``: it holds nothing exactly (a joint
below breakaway creeps at ``~v_s τ/F``) and is stiff (``h < 2 v_s M / F``), which for
light wrists means microsecond substeps or chatter at 1 kHz control.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

_BIG_LIMIT = 1e10  # |limit| beyond this means "no limit" (Pinocchio's defaults are ~1.8e308)


@dataclass(frozen=True)
class JointPhysics:
    """What a plant applies at its joints (all arrays joint-velocity indexed, nv).

    Attributes
    ----------
    damping :
        Viscous damping ``D`` [N·m·s/rad] (URDF ``<dynamics damping>``), zeros when off.
    friction :
        Coulomb friction ``F`` [N·m] (URDF ``<dynamics friction>``), zeros when off.
    stop_q, stop_v :
        Configuration and velocity indices of the joints with position stops (1-DoF
        revolute and prismatic joints with finite ``lower < upper``; continuous joints
        have none).
    lower, upper :
        Their limits [rad or m].
    """

    damping: np.ndarray
    friction: np.ndarray
    stop_q: np.ndarray
    stop_v: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @property
    def has_friction(self) -> bool:
        return bool((self.friction > 0).any())

    @property
    def has_stops(self) -> bool:
        return len(self.stop_q) > 0

    @property
    def has_damping(self) -> bool:
        return bool((self.damping > 0).any())


def joint_physics(model: pin.Model, damping: bool, friction: bool, stops: bool) -> JointPhysics:
    """Collect the model's damping, friction and stops, each only if switched on."""
    nv = model.nv
    d = np.asarray(model.damping, dtype=float).copy() if damping else np.zeros(nv)
    f = np.asarray(model.friction, dtype=float).copy() if friction else np.zeros(nv)
    iq: list[int] = []
    iv: list[int] = []
    lo: list[float] = []
    up: list[float] = []
    if stops:
        lower, upper = model.lowerPositionLimit, model.upperPositionLimit
        for joint in model.joints[1:]:
            if joint.nq != 1 or joint.nv != 1 or joint.idx_q < 0:
                continue  # continuous (cos/sin), spherical, free, mimic (no own coordinate)
            a, b = float(lower[joint.idx_q]), float(upper[joint.idx_q])
            if np.isfinite([a, b]).all() and abs(a) < _BIG_LIMIT and abs(b) < _BIG_LIMIT and a < b:
                iq.append(joint.idx_q)
                iv.append(joint.idx_v)
                lo.append(a)
                up.append(b)
    return JointPhysics(
        np.maximum(d, 0.0),
        np.maximum(f, 0.0),
        np.array(iq, dtype=int),
        np.array(iv, dtype=int),
        np.array(lo),
        np.array(up),
    )


def project_velocities(
    W: np.ndarray,
    v_free: np.ndarray,
    hf: np.ndarray,
    v_low: np.ndarray,
    v_high: np.ndarray,
    max_iter: int = 50,
) -> np.ndarray:
    """Velocities after the friction and stop impulses of one substep.

    Finds ``v = v_free + W p`` with, for every joint ``i``,

    - ``v_low_i <= v_i <= v_high_i`` (``v_low <= 0 <= v_high``; ±inf: no stop),
    - ``p_i = -hf_i sign(v_i)`` where ``v_i`` is strictly inside the bounds and not zero,
      ``|p_i| <= hf_i`` where ``v_i = 0`` (stuck), and an extra impulse towards the inside
      only where ``v_i`` sits on a bound.

    This is the unique minimiser of ``½ (v - v_free)ᵀ W⁻¹ (v - v_free) + Σ hf_i |v_i|``
    over the box (``W`` symmetric positive definite). Only the joints that can take an
    impulse are solved for: the frictional ones and those whose free velocity leaves
    its bounds (more are added if the impulses push another joint out of its bounds).
    Each such joint is sliding, stuck, or on a bound; the fixed-velocity joints'
    impulses come from one linear solve; joints whose impulse or velocity breaks its
    mode switch; repeat (one to three iterations in practice).
    """
    active = (hf > 0) | (v_free > v_high) | (v_free < v_low)
    v = v_free
    for _ in range(len(v_free) + 1):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            return v_free.copy()
        Wc = W[np.ix_(idx, idx)]
        if len(idx) == 1:  # one joint: the exact scalar solution
            i = int(idx[0])
            w, v0, t = float(Wc[0, 0]), float(v_free[i]), float(hf[i] * Wc[0, 0])
            vi = min(max(max(v0 - t, 0.0) + min(v0 + t, 0.0), float(v_low[i])), float(v_high[i]))
            pc = np.array([(vi - v0) / w])
            fixed, target = np.array([vi == 0.0 or vi in (v_low[i], v_high[i])]), np.array([vi])
        else:
            pc, fixed, target = _active_set(
                Wc, v_free[idx], hf[idx], v_low[idx], v_high[idx], max_iter
            )
        v = v_free + W[:, idx] @ pc
        v[idx[fixed]] = target[fixed]  # exactly 0 when stuck, exactly on a stop: no drift
        out = ~active & ((v > v_high) | (v < v_low))
        if not out.any():
            return v
        active |= out
    return v


def _active_set(
    W: np.ndarray,
    v_free: np.ndarray,
    hf: np.ndarray,
    v_low: np.ndarray,
    v_high: np.ndarray,
    max_iter: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Impulses of :func:`project_velocities` on its candidates, fixed-velocity mask, targets."""
    n = len(v_free)
    thr = hf * np.diag(W)
    # mode: 0 stuck (v=0), 1 slide +, -1 slide -, 2 on the upper bound, -2 on the lower bound
    mode = np.where(v_free > thr, 1, np.where(v_free < -thr, -1, 0))
    mode[(hf == 0) & (mode == 0)] = 1  # frictionless joint: slides freely (p = 0)
    one_d = v_free - np.sign(mode) * thr * (np.abs(mode) == 1)
    mode[one_d > v_high] = 2
    mode[one_d < v_low] = -2
    target = np.zeros(n)
    p = np.zeros(n)
    for _ in range(max_iter):
        fixed = (mode == 0) | (np.abs(mode) == 2)
        slide = ~fixed
        p[slide] = -np.sign(mode[slide]) * hf[slide]
        target[:] = 0.0
        target[mode == 2] = v_high[mode == 2]
        target[mode == -2] = v_low[mode == -2]
        if fixed.any():
            rhs = target[fixed] - v_free[fixed] - W[np.ix_(fixed, slide)] @ p[slide]
            p[fixed] = np.linalg.solve(W[np.ix_(fixed, fixed)], rhs)
        v = v_free + W @ p
        new = _switch(mode, p, v, hf, v_low, v_high)
        if np.array_equal(new, mode):
            return p, fixed, target
        mode = new
    p = _gauss_seidel(W, v_free, hf, v_low, v_high)  # a cycle (rare): the slow sure way
    return p, np.zeros(n, dtype=bool), target


def _gauss_seidel(
    W: np.ndarray,
    v_free: np.ndarray,
    hf: np.ndarray,
    v_low: np.ndarray,
    v_high: np.ndarray,
    sweeps: int = 2000,
) -> np.ndarray:
    """Projected Gauss–Seidel: joint by joint, the exact scalar solution, until still."""
    p = np.zeros(len(v_free))
    v = v_free.copy()
    for _ in range(sweeps):
        change = 0.0
        for i in range(len(v)):
            w = W[i, i]
            v0 = v[i] - w * p[i]
            t = hf[i] * w
            vi = min(max(max(v0 - t, 0.0) + min(v0 + t, 0.0), v_low[i]), v_high[i])
            dp = (vi - v0) / w - p[i]
            if dp:
                p[i] += dp
                v += W[:, i] * dp
                change = max(change, abs(dp))
        if change < 1e-14 * (1.0 + np.abs(p).max()):
            break
    return p


def _switch(
    mode: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
    hf: np.ndarray,
    v_low: np.ndarray,
    v_high: np.ndarray,
) -> np.ndarray:
    """The modes consistent with the impulses and velocities of the current solve."""
    tol = 1e-12 * (1.0 + np.abs(hf))
    new = mode.copy()
    stuck = mode == 0
    # stuck: the impulse friction (and a stop at zero gap) can give
    hi = np.where(v_low == 0.0, np.inf, hf)
    lo = np.where(v_high == 0.0, -np.inf, -hf)
    new[stuck & (p > hi + tol)] = -1
    new[stuck & (p < lo - tol)] = 1
    # sliding: the velocity must keep its sign and stay within the bounds
    frictional = hf > 0
    new[(mode == 1) & frictional & (v < 0)] = 0
    new[(mode == -1) & frictional & (v > 0)] = 0
    free = (np.abs(mode) == 1) & ~frictional  # no friction: only the bounds matter
    new[((mode == 1) | free) & (v > v_high)] = 2
    new[((mode == -1) | free) & (v < v_low)] = -2
    # on a bound: the stop may only push inwards (beyond what friction gives)
    new[(mode == 2) & (p > -hf + tol)] = 1
    new[(mode == -2) & (p < hf - tol)] = -1
    return new


def stop_bounds(
    physics: JointPhysics, q: np.ndarray, v: np.ndarray, h: float, nv: int
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity bounds that put the trapezoidal update ``q + (h/2)(v + v')`` on a stop.

    ``v'_i <= max(0, 2 (upper_i - q_i)/h - v_i)`` (and the mirror bound below): a joint
    that would cross its limit lands on it, one already on it stays, and the bound is
    never below zero, so a stop never throws a joint back (no energy from the stop).
    """
    v_low = np.full(nv, -np.inf)
    v_high = np.full(nv, np.inf)
    if physics.has_stops:
        iq, iv = physics.stop_q, physics.stop_v
        qs, vs = q[iq], v[iv]
        v_high[iv] = np.maximum((physics.upper - qs) * (2.0 / h) - vs, 0.0)
        v_low[iv] = np.minimum((physics.lower - qs) * (2.0 / h) - vs, 0.0)
    return v_low, v_high


def dynamics_functions(model: pin.Model) -> tuple[Any, Any]:
    """``(forward_dynamics, inverse_mass_matrix)`` for ``model``: ABA and ``M⁻¹``.

    Pinocchio's ABA and ``computeMinverse`` do not take mimic joints; for a model that
    has them, ``M(q)`` (CRBA, armature included) and the bias ``C q̇ + g`` (RNEA) give
    ``q̈ = M⁻¹(τ - C q̇ - g)`` by a Cholesky solve.
    """
    if not any(j.shortname() == "JointModelMimic" for j in model.joints):
        return pin.aba, _minverse

    def fd(model: pin.Model, data: pin.Data, q: Any, v: Any, tau: Any) -> np.ndarray:
        M = _symmetric(pin.crba(model, data, q).copy())
        return np.linalg.solve(M, tau - pin.nonLinearEffects(model, data, q, v))

    def minv(model: pin.Model, data: pin.Data, q: Any) -> np.ndarray:
        return np.linalg.inv(_symmetric(pin.crba(model, data, q).copy()))

    return fd, minv


_LOWER: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _symmetric(upper: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle Pinocchio filled (in place)."""
    n = len(upper)
    lower = _LOWER.get(n)
    if lower is None:
        lower = _LOWER[n] = np.tril_indices(n, -1)
    upper[lower] = upper.T[lower]
    return upper


def _minverse(model: pin.Model, data: pin.Data, q: Any) -> np.ndarray:
    return _symmetric(pin.computeMinverse(model, data, q).copy())


def no_physics(nv: int) -> JointPhysics:
    """No damping, no friction, no stops (a bare rigid-body plant)."""
    empty = np.zeros(0)
    return JointPhysics(
        np.zeros(nv), np.zeros(nv), empty.astype(int), empty.astype(int), empty, empty
    )


__all__ = [
    "JointPhysics",
    "dynamics_functions",
    "joint_physics",
    "no_physics",
    "project_velocities",
    "stop_bounds",
]
