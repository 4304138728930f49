"""Joint physics the URDF describes: viscous damping, Coulomb friction, position stops.

Pinocchio reads ``<dynamics damping="D" friction="F"/>`` into ``model.damping`` and
``model.friction`` and ``<limit lower upper>`` into ``model.lower/upperPositionLimit``;
it applies none of them. :class:`JointPhysics` collects what a
:class:`~taskspace.Plant` applies; the non-smooth part of a substep (Coulomb friction and
stops as impulses, :func:`project_velocities`) is solved in :mod:`taskspace.impulses`.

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
energy. It is solved exactly by a small active-set iteration
(:func:`taskspace.impulses.project_velocities`).

Why not a regularised friction ``F tanh(q̇/v_s)``: it holds nothing exactly (a joint
below breakaway creeps at ``~v_s τ/F``) and is stiff (``h < 2 v_s M / F``), which for
light wrists means microsecond substeps or chatter at 1 kHz control.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .impulses import project_velocities, stop_bounds

ForwardDynamics = Callable[[pin.Model, pin.Data, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""``(model, data, q, v, tau) → q̈`` (Pinocchio's ABA signature)."""
InverseMass = Callable[[pin.Model, pin.Data, np.ndarray], np.ndarray]
"""``(model, data, q) → M(q)⁻¹``, symmetric."""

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


def dynamics_functions(model: pin.Model) -> tuple[ForwardDynamics, InverseMass]:
    """``(forward_dynamics, inverse_mass_matrix)`` for ``model``: ABA and ``M⁻¹``.

    Pinocchio's ABA and ``computeMinverse`` do not take mimic joints; for a model that
    has them, ``M(q)`` (CRBA, armature included) and the bias ``C q̇ + g`` (RNEA) give
    ``q̈ = M⁻¹(τ - C q̇ - g)`` by a Cholesky solve.
    """
    if not any(j.shortname() == "JointModelMimic" for j in model.joints):
        return pin.aba, _minverse

    def fd(
        model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, tau: np.ndarray
    ) -> np.ndarray:
        M = _symmetric(pin.crba(model, data, q).copy())
        return np.linalg.solve(M, tau - pin.nonLinearEffects(model, data, q, v))

    def minv(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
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


def _minverse(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    return _symmetric(pin.computeMinverse(model, data, q).copy())


def no_physics(nv: int) -> JointPhysics:
    """No damping, no friction, no stops (a bare rigid-body plant)."""
    empty = np.zeros(0)
    return JointPhysics(
        np.zeros(nv), np.zeros(nv), empty.astype(int), empty.astype(int), empty, empty
    )


__all__ = [
    "ForwardDynamics",
    "InverseMass",
    "JointPhysics",
    "dynamics_functions",
    "joint_physics",
    "no_physics",
    "project_velocities",
    "stop_bounds",
]
