"""Moving shapes: :class:`MinJerk` (alias :class:`Line`), :class:`Circle`, :class:`Waypoints`."""

from __future__ import annotations

import math
from bisect import bisect_right
from typing import Any

import numpy as np

from .._validation import as_matrix, as_vector
from ..errors import DimensionError, TrajectoryError
from .base import Reference, Trajectory, _positive, _time, _times, min_jerk_profile

# ---------------------------------------------------------------------------- MinJerk / Line


class MinJerk(Trajectory):
    """Straight line from ``start`` to ``end`` with quintic min-jerk timing.

    .. math:: x(t) = x_0 + (x_1 - x_0)\\, s(t)

    with ``s`` from :func:`min_jerk_profile`: zero velocity and acceleration at both
    ends; ``x0`` held for ``t < 0`` and ``x1`` for ``t > duration``. Peak speed is
    ``1.875 |x1 - x0| / T``, peak acceleration ``5.77 |x1 - x0| / T²``.

    Parameters
    ----------
    start, end :
        Task positions at ``t = 0`` and ``t = duration``, shape ``(dim,)``.
    duration :
        Duration ``T`` [s] of the motion (> 0).
    """

    def __init__(self, start: Any, end: Any, duration: float) -> None:
        self.start = as_vector("MinJerk start", start)
        self.dim = int(self.start.shape[0])
        self.end = as_vector("MinJerk end", end, self.dim)
        self.duration = self._T = _positive("duration [s]", duration, "MinJerk")
        self._delta = self.end - self.start

    def sample(self, t: float) -> Reference:
        s, sd, sdd = min_jerk_profile(_time(t), self._T)
        return Reference(self.start + s * self._delta, sd * self._delta, sdd * self._delta)

    def sample_many(self, ts: Any) -> Reference:
        s, sd, sdd = min_jerk_profile(_times(ts), self._T)
        d = self._delta
        return Reference(self.start + np.outer(s, d), np.outer(sd, d), np.outer(sdd, d))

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
    ) -> None:
        self.center = as_vector("Circle center", center, dim)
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
        return Reference(x + self.center, xd, xdd)

    def sample_many(self, ts: Any) -> Reference:
        phi, phid, phidd = self._angle(_times(ts))
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        R = self.radius
        u, v = self.axes
        radial = c * u + s * v
        tangent = c * v - s * u
        return Reference(
            self.center + R * radial,
            (R * phid)[:, None] * tangent,
            (R * phidd)[:, None] * tangent - (R * phid * phid)[:, None] * radial,
        )

    def __repr__(self) -> str:
        return (
            f"Circle(center={self.center.tolist()}, radius={self.radius}, "
            f"period={self.period}, ramp_time={self.ramp_time})"
        )


# ---------------------------------------------------------------------------- Waypoints


class Waypoints(Trajectory):
    """C² quintic spline through timed waypoints, at rest at both ends.

    The interpolant is scipy's ``make_interp_spline(times, points, k=5)`` with the four
    extra end conditions ``ẋ = ẍ = 0`` at ``times[0]`` and ``times[-1]``: it passes
    through every point (without stopping there), is C⁴ inside, and because the end
    velocity *and* acceleration are zero the hold before ``times[0]`` and after
    ``times[-1]`` joins it C². With two points it is exactly :class:`MinJerk`. Like any
    interpolating spline it may overshoot between unevenly spaced points. It is stored
    as one quintic per interval, so :meth:`sample` is a lookup and a small matrix product.

    Parameters
    ----------
    points :
        Waypoints, shape ``(N, dim)``, ``N >= 2``.
    times :
        Times [s] at which they are reached, shape ``(N,)``, strictly increasing, >= 0.
        ``duration`` is ``times[-1]``.
    """

    def __init__(self, points: Any, times: Any) -> None:
        from scipy.interpolate import make_interp_spline

        self.points = as_matrix("Waypoints points", points)
        n, self.dim = self.points.shape
        self.times = as_vector("Waypoints times", times)
        if self.times.shape[0] != n:
            raise DimensionError(
                f"Waypoints times must have shape ({n},), one time per point, got "
                f"{self.times.shape[0]} times for {n} points"
            )
        if n < 2:
            raise TrajectoryError(f"Waypoints needs at least 2 points, got {n}")
        steps = np.diff(self.times)
        if (steps <= 0.0).any():
            k = int(np.flatnonzero(steps <= 0.0)[0])
            raise TrajectoryError(
                f"Waypoints times must be strictly increasing, got times[{k + 1}]="
                f"{self.times[k + 1]} <= times[{k}]={self.times[k]}"
            )
        if self.times[0] < 0.0:
            raise TrajectoryError(f"Waypoints times must be >= 0 [s], got {self.times[0]}")
        self.duration = float(self.times[-1])
        zero = np.zeros(self.dim)
        rest = [(1, zero), (2, zero)]
        spline = make_interp_spline(self.times, self.points, k=5, bc_type=(rest, rest))
        # Taylor coefficients of each piece about its left knot: coef[i, k] = f⁽ᵏ⁾(tᵢ)/k!
        left, mid = self.times[:-1], 0.5 * (self.times[:-1] + self.times[1:])
        coef = np.empty((n - 1, 6, self.dim))
        for k in range(6):
            at = mid if k == 5 else left  # 5th derivative is constant per piece
            coef[:, k, :] = spline(at, nu=k) / math.factorial(k)
        self._coef = coef
        self._knots = self.times.tolist()

    def _powers(self, h: Any) -> np.ndarray:
        """Rows ``d^j/dh^j [1, h, ..., h⁵]`` for j = 0, 1, 2 (h float or array)."""
        one, zero = h**0, 0.0 * h
        return np.array(
            [
                [one, h, h**2, h**3, h**4, h**5],
                [zero, one, 2 * h, 3 * h**2, 4 * h**3, 5 * h**4],
                [zero, zero, 2 * one, 6 * h, 12 * h**2, 20 * h**3],
            ]
        )

    def sample(self, t: float) -> Reference:
        t = _time(t)
        knots = self._knots
        if t <= knots[0]:
            return Reference(self.points[0].copy(), np.zeros(self.dim), np.zeros(self.dim))
        if t >= knots[-1]:
            return Reference(self.points[-1].copy(), np.zeros(self.dim), np.zeros(self.dim))
        i = bisect_right(knots, t) - 1
        x, xd, xdd = self._powers(t - knots[i]) @ self._coef[i]
        return Reference(x, xd, xdd)

    def sample_many(self, ts: Any) -> Reference:
        t = np.clip(_times(ts), self.times[0], self.times[-1])
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self._knots) - 2)
        P = self._powers(t - self.times[i])  # (3, 6, N)
        out = np.einsum("jkn,nkd->jnd", P, self._coef[i])
        return Reference(out[0], out[1], out[2])

    def __repr__(self) -> str:
        return f"Waypoints(n={len(self._knots)}, dim={self.dim}, duration={self.duration})"


__all__ = ["Circle", "Line", "MinJerk", "Waypoints"]
