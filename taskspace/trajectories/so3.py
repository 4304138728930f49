"""Rotation paths on SO(3) for the trajectories: world-frame ω and ω̇ of ``R(t) = exp(φ(t)) R₀``.

A pose trajectory moves its orientation as ``R(t) = exp([φ(t)]×) R₀``: a fixed base
rotation ``R₀`` and a path ``φ(t)`` in the tangent space at ``R₀`` (a rotation vector,
world frame). Its world-frame angular velocity and acceleration (``[ω]× = Ṙ Rᵀ``) are

.. math::
    ω = J_l(φ)\\,\\dot φ,\\qquad
    \\dot ω = J_l(φ)\\,\\ddot φ + \\dot J_l(φ)\\,\\dot φ,\\qquad
    J_l(φ) = I + a(θ)[φ]_× + b(θ)[φ]_×^2,

with ``θ = |φ|``, ``a = (1 − cos θ)/θ²``, ``b = (θ − sin θ)/θ³`` (the left Jacobian of
SO(3)) and ``J̇_l φ̇ = ȧ (φ × φ̇) + ḃ φ × (φ × φ̇) + b φ̇ × (φ × φ̇)``,
``ȧ = (a'/θ)(φ·φ̇)``, ``ḃ = (b'/θ)(φ·φ̇)``. For a geodesic ``φ = s(t) θ₀`` (fixed
axis) ``φ × φ̇ = 0`` and this is simply ``ω = ṡ θ₀``, ``ω̇ = s̈ θ₀``.

All functions take ``(N, 3)`` arrays (one row per sample) and are vectorised.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from ..errors import DimensionError, TrajectoryError

_SMALL = 0.1  # below this angle [rad] the coefficients use their Taylor series


def _coefficients(theta: np.ndarray) -> tuple[np.ndarray, ...]:
    """``a, b, a'/θ, b'/θ`` of the left Jacobian at the angles ``theta`` (N,).

    Each angle takes the Taylor series below :data:`_SMALL` and the closed form above;
    when all angles fall on one side only that form is evaluated (the same values).
    """
    small = theta < _SMALL
    t2 = theta * theta
    if small.all():
        return _series(t2)
    t = np.where(small, 1.0, theta)  # keeps the closed forms finite where the series is used
    closed = _closed(t)
    if not small.any():
        return closed
    return tuple(np.where(small, ser, clo) for ser, clo in zip(_series(t2), closed, strict=True))


def _series(t2: np.ndarray) -> tuple[np.ndarray, ...]:
    """``a, b, a'/θ, b'/θ`` from their Taylor series in ``θ²`` (small angles)."""
    return (
        0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2**3 / 40320.0,
        1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2**3 / 362880.0,
        -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0 + t2**3 / 453600.0,
        -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0 + t2**3 / 4989600.0,
    )


def _closed(t: np.ndarray) -> tuple[np.ndarray, ...]:
    """``a, b, a'/θ, b'/θ`` in closed form (angles ``t`` away from zero)."""
    c, s = np.cos(t), np.sin(t)
    return (
        (1.0 - c) / t**2,
        (t - s) / t**3,
        (t * s - 2.0 * (1.0 - c)) / t**4,
        ((1.0 - c) * t - 3.0 * (t - s)) / t**5,
    )


def orientation_rows(dim: int, orientation: bool | None, owner: str) -> slice | None:
    """The rotation-vector rows of a trajectory of dimension ``dim``, or ``None``.

    ``orientation=None`` (default): the last three rows of a 6-D trajectory (task
    ``"pose"``); ``True``: the last three rows (dim 3 for an orientation-only task, or 6);
    ``False``: none (every row moves linearly).
    """
    if orientation is None:
        return slice(3, 6) if dim == 6 else None
    if orientation is False:
        return None
    if orientation is not True:
        raise TrajectoryError(
            f"{owner}: orientation must be None, True or False, got {orientation!r}"
        )
    if dim not in (3, 6):
        raise DimensionError(
            f"{owner}: orientation=True needs 3 rotation-vector rows (dim 3 or 6), got dim {dim}"
        )
    return slice(dim - 3, dim)


_I, _J = np.array([1, 2, 0]), np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``a × b`` of (N, 3) arrays (np.cross costs ~10x more on small arrays)."""
    return a[:, _I] * b[:, _J] - a[:, _J] * b[:, _I]


def world_rates(
    phi: np.ndarray, phid: np.ndarray, phidd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World-frame ``ω`` [rad/s] and ``ω̇`` [rad/s²] of ``R = exp(φ) R₀`` (module formulas).

    Parameters
    ----------
    phi, phid, phidd :
        ``φ`` [rad], ``φ̇`` [rad/s], ``φ̈`` [rad/s²], each of shape ``(N, 3)``.
    """
    theta = np.linalg.norm(phi, axis=1)
    a, b, da, db = (c[:, None] for c in _coefficients(theta))
    cross = _cross(phi, phid)
    double = _cross(phi, cross)  # φ × (φ × φ̇), in ω and in J̇ φ̇
    omega = phid + a * cross + b * double
    rate = np.einsum("ij,ij->i", phi, phid)[:, None]
    jdot = da * rate * cross + db * rate * double + b * _cross(phid, cross)
    alpha = phidd + a * _cross(phi, phidd) + b * _cross(phi, _cross(phi, phidd)) + jdot
    return omega, alpha


def compose(phi: np.ndarray, base: Rotation) -> np.ndarray:
    """Rotation vectors ``log(exp(φ) R₀)`` [rad], shape ``(N, 3)``, angle in [0, π]."""
    if phi.shape[0] == 1:  # one sample (a controller's own loop): Pinocchio is ~10x faster
        return np.asarray(pin.log3(pin.exp3(phi[0]) @ base.as_matrix()))[None]
    return (Rotation.from_rotvec(phi) * base).as_rotvec()


def relative(target: np.ndarray, base: Rotation) -> np.ndarray:
    """Principal rotation vector of ``R_target R₀ᵀ`` (world frame), shape ``(3,)``."""
    return (Rotation.from_rotvec(target) * base.inv()).as_rotvec()


def unwrap(phis: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) re-chosen on the branch ``φ + 2πk φ/|φ|`` nearest the previous.

    ``exp`` is unchanged, so the rotations are the same; the sequence of tangent vectors
    becomes continuous, which a spline through them needs (no jump of 2π at θ = π).
    """
    out = np.array(phis, dtype=float)
    for k in range(1, out.shape[0]):
        theta = float(np.linalg.norm(out[k]))
        if theta < 1e-12:
            continue
        axis = out[k] / theta
        candidates = [axis * (theta + 2.0 * np.pi * m) for m in range(-2, 3)]
        out[k] = min(candidates, key=lambda c: float(np.linalg.norm(c - out[k - 1])))
    return out


__all__ = ["compose", "orientation_rows", "relative", "unwrap", "world_rates"]
