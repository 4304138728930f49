"""Moving shapes: :class:`MinJerk` (alias :class:`Line`) and :class:`Circle`."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from .._validation import as_matrix, as_vector
from ..errors import DimensionError, TrajectoryError
from . import so3
from .base import Reference, Trajectory, _positive, _time, _times, min_jerk_profile
from .poses import task_vector
from .so3 import orientation_rows

# ---------------------------------------------------------------------------- MinJerk / Line


class MinJerk(Trajectory):
    """Straight line from ``start`` to ``end`` with quintic min-jerk timing.

    .. math:: x(t) = x_0 + (x_1 - x_0)\\, s(t)

    with ``s`` from :func:`min_jerk_profile`: zero velocity and acceleration at both
    ends; ``x0`` held for ``t < 0`` and ``x1`` for ``t > duration``. Peak speed is
    ``1.875 |x1 - x0| / T``, peak acceleration ``5.77 |x1 - x0| / T²``.

    Orientation rows (a pose, see ``orientation``) move along the SO(3) geodesic, the
    shortest rotation from ``R₀`` to ``R₁`` about a fixed world axis:

    .. math::
        R(t) = \\exp(s(t)\\,θ)\\,R_0,\\quad θ = \\log_3(R_1 R_0^T),\\quad
        ω = \\dot s\\,θ,\\quad \\dot ω = \\ddot s\\,θ

    so the reference's angular ``xd``/``xdd`` are the true world-frame ω [rad/s] and ω̇
    [rad/s²], and its angular ``x`` is ``log₃(R(t))``.

    Parameters
    ----------
    start, end :
        Task positions at ``t = 0`` and ``t = duration``, shape ``(dim,)``; for a pose
        also a ``pin.SE3`` or a ``(position, rotation)`` pair
        (:func:`~taskspace.trajectories.pose_vector`).
    duration :
        Duration ``T`` [s] of the motion (> 0).
    orientation :
        Which rows are a rotation vector: ``None`` the last three of a 6-D (pose)
        trajectory, ``True`` the last three (also for a 3-row orientation task),
        ``False`` none (every row on a straight line).
    """

    def __init__(
        self, start: Any, end: Any, duration: float, *, orientation: bool | None = None
    ) -> None:
        self.start = task_vector("MinJerk start", start)
        self.dim = int(self.start.shape[0])
        self.end = task_vector("MinJerk end", end, self.dim)
        self.duration = self._T = _positive("duration [s]", duration, "MinJerk")
        self._delta = self.end - self.start
        self._ang = orientation_rows(self.dim, orientation, "MinJerk")
        if self._ang is not None:
            self._base = Rotation.from_rotvec(self.start[self._ang])
            self._delta[self._ang] = so3.relative(self.end[self._ang], self._base)

    def sample(self, t: float) -> Reference:
        s, sd, sdd = min_jerk_profile(_time(t), self._T)
        x = self.start + s * self._delta
        if self._ang is not None:
            R0 = pin.exp3(self.start[self._ang])
            x[self._ang] = pin.log3(pin.exp3(s * self._delta[self._ang]) @ R0)
        return Reference(x, sd * self._delta, sdd * self._delta)

    def sample_many(self, ts: ArrayLike) -> Reference:
        s, sd, sdd = min_jerk_profile(_times(ts), self._T)
        d = self._delta
        x = self.start + np.outer(s, d)
        if self._ang is not None:
            x[:, self._ang] = so3.compose(np.outer(s, d[self._ang]), self._base)
        return Reference(x, np.outer(sd, d), np.outer(sdd, d))

    def __repr__(self) -> str:
        return (
            f"MinJerk(start={self.start.tolist()}, end={self.end.tolist()}, "
            f"duration={self.duration})"
        )


Line = MinJerk
"""Alias of :class:`MinJerk`: the min-jerk motion between two points is a straight line."""


# ---------------------------------------------------------------------------- Circle

_PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def _circle_axes(dim: int, plane: str | None, normal: Any, axes: Any) -> np.ndarray:
    """Orthonormal in-plane axes ``(u, v)`` of a circle, shape ``(2, dim)``."""
    given = sum(a is not None for a in (plane, normal, axes))
    if given > 1:
        raise TrajectoryError("Circle: give only one of plane=, normal= or axes=")
    if axes is not None:
        uv = as_matrix("Circle axes", axes, cols=dim, rows=2)
        u = uv[0] / _norm_or_raise(uv[0], "Circle axes[0]")
        v = uv[1] - (uv[1] @ u) * u
        v = v / _norm_or_raise(v, "Circle axes[1] (component orthogonal to axes[0])")
        return np.array([u, v])
    if normal is not None:
        if dim < 3:
            raise DimensionError(f"Circle: normal= needs a task of dim >= 3, got dim {dim}")
        n = as_vector("Circle normal", normal, 3)
        n = n / _norm_or_raise(n, "Circle normal")
        # in-plane u: the world axis least aligned with n, projected; v = n × u (right-handed)
        e = np.eye(3)[int(np.argmin(np.abs(n)))]
        u3 = e - (e @ n) * n
        u3 /= np.linalg.norm(u3)
        v3 = np.cross(n, u3)
        uv = np.zeros((2, dim))
        uv[0, :3], uv[1, :3] = u3, v3
        return uv
    name = "xy" if plane is None else plane
    if name not in _PLANES:
        raise TrajectoryError(f"Circle: plane must be one of {sorted(_PLANES)}, got {plane!r}")
    i, j = _PLANES[name]
    if max(i, j) >= dim:
        raise DimensionError(f"Circle: plane {name!r} needs a task of dim >= {max(i, j) + 1}")
    uv = np.zeros((2, dim))
    uv[0, i] = uv[1, j] = 1.0
    return uv


def _norm_or_raise(vec: np.ndarray, name: str) -> float:
    n = float(np.linalg.norm(vec))
    if n < 1e-12:
        raise TrajectoryError(f"{name} must be a non-zero vector, got {vec.tolist()}")
    return n


class Circle(Trajectory):
    """Circle of radius ``R`` about ``center`` in the plane spanned by ``u, v``.

    .. math::
        x(t) = c + R(\\cos φ\\, u + \\sin φ\\, v),\\qquad
        \\dot x = R\\dot φ(-\\sin φ\\, u + \\cos φ\\, v),\\qquad
        \\ddot x = R\\ddot φ(-\\sin φ\\, u + \\cos φ\\, v) - R\\dot φ^2(\\cos φ\\, u + \\sin φ\\, v)

    With ``ramp_time = 0`` the angle is ``φ = phase + ω t``, ``ω = 2π/period``, so the
    reference starts *moving* at ``t = 0``. With ``ramp_time = T_r > 0`` the angular speed
    is ramped up with the min-jerk scaling, ``φ̇ = ω s(t)``, hence
    ``φ = phase + ω T_r (2.5τ⁴ - 3τ⁵ + τ⁶)`` for ``τ = t/T_r ≤ 1`` and
    ``φ = phase + ω (t - T_r/2)`` afterwards: the start is at rest (``ẋ = ẍ = 0``)
    on the circle and the motion is C² (even C³) everywhere. ``|x - c| = R`` always.

    Parameters
    ----------
    center :
        Centre ``c``, shape ``(dim,)`` (task rows; e.g. 2 for "xy", 3 for "position").
    radius :
        Radius ``R`` [m] (> 0).
    period :
        Time of one revolution at full speed [s] (> 0). Direction: from ``u`` to ``v``.
    plane :
        ``"xy"`` (default), ``"xz"`` or ``"yz"``: axes ``u, v`` along those task rows.
    normal :
        Alternatively, the plane normal (3 first task rows); ``u, v = n × u`` are then
        chosen right-handed about it (counter-clockwise seen from the tip of ``n``).
    axes :
        Alternatively, two in-plane vectors ``(u, v)`` of length ``dim``
        (orthonormalised, Gram–Schmidt).
    phase :
        Angle ``φ`` [rad] at ``t = 0``.
    ramp_time :
        Duration ``T_r`` [s] of the smooth start (0: start at full speed).
    dim :
        Expected task dimension; checked against ``center`` if given.
    orientation :
        Which rows are a rotation vector (as for :class:`MinJerk`; default: the last
        three of a 6-D pose). ``center`` may then be a pose (``pin.SE3``,
        ``(position, rotation)``). With in-plane axes that have angular components, the
        orientation turns on SO(3) as ``R(t) = exp(δ(t)) R_c`` with ``δ`` the angular
        rows of ``x(t) - c`` (a circle of world-frame rotation vectors about the centre's
        orientation ``R_c``); the angular ``xd``/``xdd`` are its true world-frame ω and ω̇
        (:func:`~taskspace.trajectories.so3.world_rates`). With purely positional axes (the
        usual case) the orientation stays ``R_c``.
    """

    def __init__(
        self,
        center: Any,
        radius: float,
        period: float,
        *,
        plane: str | None = None,
        normal: Any = None,
        axes: Any = None,
        phase: float = 0.0,
        ramp_time: float = 0.0,
        dim: int | None = None,
        orientation: bool | None = None,
    ) -> None:
        self.center = task_vector("Circle center", center, dim)
        self.dim = int(self.center.shape[0])
        self.radius = _positive("radius [m]", radius, "Circle")
        self.period = _positive("period [s]", period, "Circle")
        self.phase = float(as_vector("Circle phase", phase, 1)[0])
        rt = float(as_vector("Circle ramp_time", ramp_time, 1)[0])
        if rt < 0.0:
            raise TrajectoryError(f"Circle: ramp_time must be >= 0 [s], got {ramp_time!r}")
        self.ramp_time = rt
        self.omega = 2.0 * math.pi / self.period
        self.axes = _circle_axes(self.dim, plane, normal, axes)
        self.duration = None
        ang = orientation_rows(self.dim, orientation, "Circle")
        self._ang = ang if ang is not None and np.any(self.axes[:, ang]) else None
        if self._ang is not None:
            self._base = Rotation.from_rotvec(self.center[self._ang])

    def _turn(self, x: np.ndarray, xd: np.ndarray, xdd: np.ndarray) -> None:
        """Angular rows in place (N, dim): δ = x − c → log₃(exp(δ) R_c), ω, ω̇ (docstring)."""
        a = self._ang
        delta = x[:, a] - self.center[a]
        x[:, a] = so3.compose(delta, self._base)
        xd[:, a], xdd[:, a] = so3.world_rates(delta, xd[:, a], xdd[:, a])

    def _angle(self, t: Any) -> tuple[Any, Any, Any]:
        """``φ, φ̇, φ̈`` at ``t`` (float or array)."""
        w, Tr = self.omega, self.ramp_time
        if Tr == 0.0:
            return self.phase + w * t, w + 0.0 * t, 0.0 * t
        s, sd, _ = min_jerk_profile(t, Tr)
        tau: Any
        after: Any
        if isinstance(t, np.ndarray):
            tau = np.clip(t / Tr, 0.0, 1.0)
            after = np.maximum(t - Tr, 0.0)
        else:
            tau = min(max(t / Tr, 0.0), 1.0)
            after = max(t - Tr, 0.0)
        integral = Tr * tau**4 * (2.5 + tau * (tau - 3.0)) + after  # ∫₀ᵗ s dt
        return self.phase + w * integral, w * s, w * sd

    def sample(self, t: float) -> Reference:
        phi, phid, phidd = self._angle(_time(t))
        c, s = self.radius * math.cos(phi), self.radius * math.sin(phi)
        w2 = phid * phid
        # rows: coefficients of (u, v) in x - c, ẋ, ẍ (one small matrix product)
        coef = [[c, s], [-phid * s, phid * c], [-phidd * s - w2 * c, phidd * c - w2 * s]]
        x, xd, xdd = np.array(coef) @ self.axes
        x += self.center
        if self._ang is not None:
            self._turn(x[None], xd[None], xdd[None])
        return Reference(x, xd, xdd)

    def sample_many(self, ts: ArrayLike) -> Reference:
        phi, phid, phidd = self._angle(_times(ts))
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        R = self.radius
        u, v = self.axes
        radial = c * u + s * v
        tangent = c * v - s * u
        x = self.center + R * radial
        xd = (R * phid)[:, None] * tangent
        xdd = (R * phidd)[:, None] * tangent - (R * phid * phid)[:, None] * radial
        if self._ang is not None:
            self._turn(x, xd, xdd)
        return Reference(x, xd, xdd)

    def __repr__(self) -> str:
        return (
            f"Circle(center={self.center.tolist()}, radius={self.radius}, "
            f"period={self.period}, ramp_time={self.ramp_time})"
        )


__all__ = ["Circle", "Line", "MinJerk"]
