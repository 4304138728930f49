"""The arm's rigid-body dynamics, all from Pinocchio: g(q), RNEA, CRBA, Coriolis, ABA.

τ = M(q) q̈ + C(q, q̇) q̇ + g(q), with the joints' armature (rotor inertia) on M's diagonal.
No NaN leaves these functions: a non-finite result from finite inputs is a
:class:`~taskspace.errors.NumericalOverflowError` (or a
:class:`~taskspace.errors.NumericalError` for a singular M) naming the inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._arm_base import ArmBase
from ._numerics import finite_result
from .joint_physics import dynamics_functions


class ArmDynamics(ArmBase):
    """Gravity, inverse and forward dynamics, mass and Coriolis matrices of an arm."""

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """Generalized gravity g(q) [N·m], shape (nv,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.check_q(q))

    def rnea(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> np.ndarray:
        """Inverse dynamics τ = M(q) a + C(q, v) v + g(q) [N·m] (RNEA).

        A non-finite τ from finite inputs (e.g. v = 1e200 rad/s, whose square overflows) is
        a :class:`~taskspace.errors.NumericalOverflowError`, never NaN.
        """
        q, v, a = self.check_q(q), self.check_v(v), self.check_v(a, "a")
        tau = pin.rnea(self.model, self.data, q, v, a)
        if math.isfinite(tau.dot(tau)):  # the fast path: one dot product
            return tau
        return finite_result("rnea", tau, {"q": q, "v": v, "a": a}, self.model)

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Joint-space inertia M(q) [kg·m²], symmetric, (nv, nv), armature included (CRBA)."""
        M = pin.crba(self.model, self.data, self.check_q(q))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """Coriolis matrix C(q, v) with Ṁ - 2C skew-symmetric, (nv, nv)."""
        q, v = self.check_q(q), self.check_v(v)
        C = pin.computeCoriolisMatrix(self.model, self.data, q, v)
        return finite_result("coriolis", C, {"q": q, "v": v}, self.model)

    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """Joint accelerations q̈ = M⁻¹(τ - C v - g) [rad/s²] (ABA, armature included).

        Never returns NaN: overflowing inputs (e.g. τ = 1e308 N·m) raise
        :class:`~taskspace.errors.NumericalOverflowError`, a singular M(q) (links with no
        mass or inertia) :class:`~taskspace.errors.NumericalError`.
        """
        q, v, tau = self.check_q(q), self.check_v(v), self.check_v(tau, "tau")
        a = dynamics_functions(self.model)[0](self.model, self.data, q, v, tau)  # ABA
        if math.isfinite(a.dot(a)):
            return a
        return finite_result("forward_dynamics", a, {"q": q, "v": v, "tau": tau}, self.model)


__all__ = ["ArmDynamics"]
