"""C² splines through timed waypoints: :class:`Waypoints` (positions and SO(3) orientations)."""

from __future__ import annotations

import math
from bisect import bisect_right
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from .._validation import as_matrix, as_vector
from ..errors import DimensionError, TrajectoryError
from . import so3
from .base import Reference, Trajectory, _time, _times
from .poses import task_points
from .so3 import orientation_rows


class Waypoints(Trajectory):
    """C² quintic spline through timed waypoints, at rest at both ends.

    The interpolant is scipy's ``make_interp_spline(times, points, k=5)`` with the four
    extra end conditions ``ẋ = ẍ = 0`` at ``times[0]`` and ``times[-1]``: it passes
    through every point (without stopping there), is C⁴ inside, and because the end
    velocity *and* acceleration are zero the hold before ``times[0]`` and after
    ``times[-1]`` joins it C². With two points it is exactly :class:`MinJerk`. Like any
    interpolating spline it may overshoot between unevenly spaced points. It is stored
    as one quintic per interval, so :meth:`sample` is a lookup and a small matrix product.

    Orientation rows (a pose, see ``orientation``) are splined on SO(3): with ``R_k`` the
    waypoint rotations, the path is

    .. math:: R(t) = \\exp(φ(t))\\,R_0,\\qquad φ(t_k) = φ_k = \\log_3(R_k R_0^T)

    where ``φ(t)`` is the same end-at-rest quintic spline through the tangent vectors
    ``φ_k`` (each re-chosen on the branch ``φ + 2πm φ/|φ|`` nearest the previous one, so a
    turn through π does not jump). ``exp`` is smooth, so ``R(t)`` is C⁴ between the ends,
    passes through every ``R_k`` and is at rest (ω = ω̇ = 0) at both ends; with two
    waypoints it is the geodesic of :class:`MinJerk`. The angular ``xd``/``xdd`` are the
    true world-frame ``ω = J_l(φ) φ̇`` and ``ω̇`` (:mod:`taskspace.trajectories.so3`).

    Parameters
    ----------
    points :
        Waypoints, shape ``(N, dim)``, ``N >= 2``; or a sequence of poses (``pin.SE3``,
        ``(position, rotation)``, see :func:`~taskspace.trajectories.pose_vector`).
    times :
        Times [s] at which they are reached, shape ``(N,)``, strictly increasing, >= 0.
        ``duration`` is ``times[-1]``.
    orientation :
        Which rows are a rotation vector (as for :class:`MinJerk`; default: the last
        three of 6-D points).
    """

    def __init__(self, points: Any, times: ArrayLike, *, orientation: bool | None = None) -> None:
        from scipy.interpolate import make_interp_spline

        self.points = as_matrix("Waypoints points", task_points("Waypoints points", points))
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
        self._ang = orientation_rows(self.dim, orientation, "Waypoints")
        values = self.points.copy()
        if self._ang is not None:
            self._base = Rotation.from_rotvec(self.points[0, self._ang])
            rel = [so3.relative(p, self._base) for p in self.points[:, self._ang]]
            values[:, self._ang] = so3.unwrap(np.array(rel))
        spline = make_interp_spline(self.times, values, k=5, bc_type=(rest, rest))
        # Taylor coefficients of each piece about its left knot: coef[i, k] = f⁽ᵏ⁾(tᵢ)/k!
        left, mid = self.times[:-1], 0.5 * (self.times[:-1] + self.times[1:])
        coef = np.empty((n - 1, 6, self.dim))
        for k in range(6):
            at = mid if k == 5 else left  # 5th derivative is constant per piece
            coef[:, k, :] = spline(at, nu=k) / math.factorial(k)
        self._coef = coef
        self._knots = self.times.tolist()
        self._ends = self._on_so3(values[[0, -1]], np.zeros((2, self.dim)), np.zeros((2, self.dim)))

    def _on_so3(self, x: np.ndarray, xd: np.ndarray, xdd: np.ndarray) -> Reference:
        """Spline values (N, dim) → reference: angular rows φ → log₃(exp(φ) R₀), ω, ω̇."""
        a = self._ang
        if a is not None:
            phi = x[:, a].copy()
            x[:, a] = so3.compose(phi, self._base)
            xd[:, a], xdd[:, a] = so3.world_rates(phi, xd[:, a], xdd[:, a])
        return Reference(x, xd, xdd)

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
        if t <= knots[0] or t >= knots[-1]:
            end = 0 if t <= knots[0] else 1
            return Reference(self._ends.x[end].copy(), np.zeros(self.dim), np.zeros(self.dim))
        i = bisect_right(knots, t) - 1
        x, xd, xdd = self._powers(t - knots[i]) @ self._coef[i]
        if self._ang is None:
            return Reference(x, xd, xdd)
        ref = self._on_so3(x[None], xd[None], xdd[None])
        return Reference(ref.x[0], ref.xd[0], ref.xdd[0])

    def sample_many(self, ts: ArrayLike) -> Reference:
        t = np.clip(_times(ts), self.times[0], self.times[-1])
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self._knots) - 2)
        P = self._powers(t - self.times[i])  # (3, 6, N)
        out = np.einsum("jkn,nkd->jnd", P, self._coef[i])
        return self._on_so3(out[0], out[1], out[2])

    def __repr__(self) -> str:
        return f"Waypoints(n={len(self._knots)}, dim={self.dim}, duration={self.duration})"


__all__ = ["Waypoints"]
