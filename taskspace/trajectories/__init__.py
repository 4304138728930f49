"""Desired task-space trajectories: position, velocity and acceleration references.

Every trajectory is a :class:`Trajectory` with a task dimension ``dim`` and a
``duration`` (the time [s] from ``t = 0`` after which the reference stays constant,
``None`` if it never does). ``sample(t)`` returns a :class:`Reference`
``(x, xd, xdd)`` of ``(dim,)`` arrays; ``sample_many(ts)`` returns the same three
fields as ``(N, dim)`` arrays, vectorised, for plotting or for precomputing a whole
simulation grid. Before its start every trajectory holds its start point at rest
(except a :class:`Circle` without ramp, which is periodic for all ``t``); after
``duration`` it holds its end point, at rest.

- :class:`Fixed` — a constant target (regulation, ``xd = xdd = 0``).
- :class:`MinJerk` (alias :class:`Line`) — straight line, quintic min-jerk timing.
- :class:`Circle` — a circle in any plane, optional min-jerk ramp of the angular speed.
- :class:`Waypoints` — a C² quintic spline through timed points, at rest at both ends.
- :func:`paper_two_link` — the two-link study path of the paper (section 6), see there.
- :func:`as_trajectory` — turn a plain array into a :class:`Fixed` target, check ``dim``.

Sampled values are read-only arrays for :class:`Fixed`; other trajectories return
fresh arrays on every call.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from bisect import bisect_right
from typing import Any, Literal, NamedTuple, overload

import numpy as np

from .._validation import as_matrix, as_vector
from ..errors import DimensionError, TrajectoryError

__all__ = [
    "Circle",
    "Fixed",
    "Line",
    "MinJerk",
    "PaperTwoLink",
    "Reference",
    "Trajectory",
    "Waypoints",
    "as_trajectory",
    "min_jerk_profile",
    "paper_two_link",
    "paper_two_link_start_q",
    "two_link_ik",
]


class Reference(NamedTuple):
    """Desired task position ``x``, velocity ``xd`` and acceleration ``xdd``.

    Each field is a ``(dim,)`` array from :meth:`Trajectory.sample`, or an
    ``(N, dim)`` array from :meth:`Trajectory.sample_many`. Units follow the task
    rows: [m], [m/s], [m/s²] for positions; [rad], [rad/s], [rad/s²] for angles.
    """

    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray


def _not_a_number(value: Any) -> bool:
    """Strings, booleans and complex numbers, which ``float()`` would convert or truncate."""
    return isinstance(value, (str, bytes, bool, np.bool_)) or np.iscomplexobj(value)


def _time(t: Any) -> float:
    if _not_a_number(t):
        raise TrajectoryError(f"time t must be a number [s], got {t!r:.80}")
    try:
        tf = float(t)
    except (TypeError, ValueError) as err:
        raise TrajectoryError(f"time t must be a number [s], got {t!r:.80}") from err
    if not math.isfinite(tf):
        raise TrajectoryError(f"time t must be finite [s], got {tf}")
    return tf


def _times(ts: Any) -> np.ndarray:
    try:
        arr = np.asarray(ts, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise TrajectoryError(f"times ts must be numbers [s], got {ts!r:.80}") from err
    if not np.isfinite(arr).all():
        raise TrajectoryError("times ts passed to sample_many must all be finite [s]")
    return arr


def _positive(name: str, value: Any, owner: str) -> float:
    if _not_a_number(value):
        raise TrajectoryError(f"{owner}: {name} must be a number, got {value!r:.80}")
    try:
        x = float(value)
    except (TypeError, ValueError) as err:
        raise TrajectoryError(f"{owner}: {name} must be a number, got {value!r:.80}") from err
    if not (math.isfinite(x) and x > 0.0):
        raise TrajectoryError(f"{owner}: {name} must be finite and > 0, got {value!r}")
    return x


class Trajectory(ABC):
    """A desired task-space motion ``t ↦ (x, ẋ, ẍ)``.

    Attributes
    ----------
    dim :
        Task dimension (number of task rows the reference has).
    duration :
        Time [s] from ``t = 0`` after which the reference stays constant, or ``None``
        if it moves forever (e.g. :class:`Circle`).
    """

    dim: int
    duration: float | None

    @abstractmethod
    def sample(self, t: float) -> Reference:
        """Return the reference at time ``t`` [s] as three ``(dim,)`` arrays."""

    def sample_many(self, ts: Any) -> Reference:
        """Return the reference at the times ``ts`` [s] as three ``(N, dim)`` arrays.

        The base implementation loops over :meth:`sample`; subclasses vectorise it.
        """
        arr = _times(ts)
        out = np.empty((3, arr.shape[0], self.dim))
        for k, t in enumerate(arr):
            out[:, k, :] = self.sample(float(t))
        return Reference(out[0], out[1], out[2])

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dim={self.dim}, duration={self.duration})"


# ---------------------------------------------------------------------------- min-jerk


@overload
def min_jerk_profile(t: float, duration: float) -> tuple[float, float, float]: ...
@overload
def min_jerk_profile(
    t: np.ndarray, duration: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
def min_jerk_profile(t: Any, duration: float) -> tuple[Any, Any, Any]:
    """Quintic min-jerk time scaling ``s(t)`` and its first two time derivatives.

    .. math::
        τ = \\mathrm{clip}(t/T, 0, 1),\\quad s = 10τ^3 - 15τ^4 + 6τ^5,\\quad
        \\dot s = 30τ^2(1-τ)^2/T,\\quad \\ddot s = 60τ(1-τ)(1-2τ)/T^2

    so ``s(0) = 0``, ``s(T) = 1`` and ``ṡ = s̈ = 0`` at both ends (and outside [0, T]).

    Parameters
    ----------
    t :
        Time [s], a float or an array.
    duration :
        Duration ``T`` [s] of the motion (> 0, not checked here).

    Returns
    -------
    s, sd, sdd :
        Progress [-], its rate [1/s] and its second derivative [1/s²].
    """
    T = duration
    tau: Any
    if isinstance(t, np.ndarray):
        tau = np.clip(t / T, 0.0, 1.0)
    else:
        tau = min(max(t / T, 0.0), 1.0)
    u = 1.0 - tau
    tau2 = tau * tau
    s = tau2 * tau * (10.0 + tau * (6.0 * tau - 15.0))
    sd = 30.0 * tau2 * u * u / T
    sdd = 60.0 * tau * u * (1.0 - 2.0 * tau) / (T * T)
    return s, sd, sdd


# ---------------------------------------------------------------------------- Fixed


class Fixed(Trajectory):
    """A constant target ``x`` (regulation): ``ẋ = ẍ = 0`` for all ``t``.

    Parameters
    ----------
    x :
        Target task position, shape ``(dim,)``.
    """

    def __init__(self, x: Any) -> None:
        self.x = as_vector("Fixed target x", x).copy()  # own copy: the caller's stays writable
        self.x.setflags(write=False)
        self.dim = int(self.x.shape[0])
        self.duration = None
        self._zero = np.zeros(self.dim)
        self._zero.setflags(write=False)

    def sample(self, t: float) -> Reference:
        _time(t)
        return Reference(self.x, self._zero, self._zero)

    def sample_many(self, ts: Any) -> Reference:
        n = _times(ts).shape[0]
        zero = np.zeros((n, self.dim))
        return Reference(np.tile(self.x, (n, 1)), zero, zero.copy())

    def __repr__(self) -> str:
        return f"Fixed({self.x.tolist()})"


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


# ---------------------------------------------------------------------------- as_trajectory


def as_trajectory(obj: Any, dim: int | None = None) -> Trajectory:
    """Return ``obj`` as a :class:`Trajectory` of task dimension ``dim``.

    A :class:`Trajectory` is returned as is; a plain array (list, tuple, ndarray) is a
    fixed target, :class:`Fixed` (regulation, ``ẋ = ẍ = 0``).

    Raises
    ------
    TrajectoryError
        A trajectory whose ``dim`` differs from ``dim``.
    DimensionError
        An array of the wrong length (or not an array of numbers).
    NonFiniteError
        An array holding NaN or Inf.
    """
    if isinstance(obj, Trajectory):
        if dim is not None and obj.dim != dim:
            raise TrajectoryError(
                f"{obj!r} has dim {obj.dim} but the task has {dim} rows; build the trajectory "
                f"in the task's coordinates (arm.task_dim = {dim}, see arm.task_position(q))"
            )
        return obj
    if callable(obj):
        raise TrajectoryError(
            f"a bare callable ({obj!r:.60}) is not a trajectory; subclass "
            "taskspace.trajectories.Trajectory and implement sample(t) -> Reference"
        )
    x = as_vector("target (fixed trajectory)", obj, dim)
    return Fixed(x)


# ---------------------------------------------------------------------------- paper path


Elbow = Literal["down", "up"]


def two_link_ik(x: Any, l1: float, l2: float, elbow: Elbow = "down") -> np.ndarray:
    """Analytic inverse kinematics of the planar two-link arm, eq. (6).

    .. math::
        \\cos q_2 = \\frac{X_1^2 + X_2^2 - l_1^2 - l_2^2}{2 l_1 l_2},\\qquad
        q_1 = \\operatorname{atan2}(X_2, X_1) - \\operatorname{atan2}(l_2 \\sin q_2,\\;
        l_1 + l_2 \\cos q_2)

    Parameters
    ----------
    x :
        End-point position ``(X1, X2)`` [m], shape ``(2,)``.
    l1, l2 :
        Link lengths [m].
    elbow :
        ``"down"``: ``q2 > 0``, so ``det J = l1 l2 sin q2 > 0`` (eq. 13) and the elbow lies
        clockwise of the base→end-point line (below it when the arm points along +X1);
        ``"up"``: ``q2 < 0``, ``det J < 0``.

    Returns
    -------
    q :
        ``(q1, q2)`` [rad], ``q2`` in ``(-π, π]``.

    Raises
    ------
    TrajectoryError
        If ``x`` is outside the reachable annulus ``|l1 - l2| <= r <= l1 + l2``.
    """
    X = as_vector("two_link_ik x", x, 2)
    l1 = _positive("l1 [m]", l1, "two_link_ik")
    l2 = _positive("l2 [m]", l2, "two_link_ik")
    if elbow not in ("down", "up"):
        raise TrajectoryError(f"two_link_ik: elbow must be 'down' or 'up', got {elbow!r}")
    r2 = float(X @ X)
    c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if abs(c2) > 1.0 + 1e-12:
        raise TrajectoryError(
            f"two_link_ik: point {X.tolist()} at r = {math.sqrt(r2):.6g} m is outside the "
            f"reachable annulus {abs(l1 - l2):.6g} <= r <= {l1 + l2:.6g} m"
        )
    q2 = math.acos(min(max(c2, -1.0), 1.0))
    if elbow == "up":
        q2 = -q2
    q1 = math.atan2(X[1], X[0]) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    return np.array([q1, q2])


class PaperTwoLink(Trajectory):
    """Task-space path for the paper's two-link study (section 6, Figs. 5–7).

    Built by :func:`paper_two_link`; see there for the design and its numbers. In polar
    coordinates ``(r, θ)`` of the end point, both move with one min-jerk progress
    ``s(t)`` (:func:`min_jerk_profile`, duration ``T``):

    .. math::
        r = r_0 + (r_1 - r_0) s,\\quad θ = θ_0 + Δθ\\, s,\\quad
        x = r e_r,\\quad \\dot x = \\dot r e_r + r\\dot θ e_θ,\\quad
        \\ddot x = (\\ddot r - r\\dot θ^2) e_r + (r\\ddot θ + 2\\dot r\\dot θ) e_θ

    (a segment of an Archimedean spiral, ``r`` linear in ``θ``), where ``r0``, ``r1`` are
    the radii at which the elbow angle is ``start_elbow``, ``end_elbow``:
    ``r² = l1² + l2² + 2 l1 l2 cos q2``. Because ``|det J| = l1 l2 |sin q2|`` (eq. 13)
    depends on ``r`` only, ``det J(t)`` is known in closed form (:meth:`det_j`).
    """

    def __init__(
        self,
        l1: float,
        l2: float,
        duration: float,
        start_elbow: float,
        end_elbow: float,
        theta_start: float,
        theta_sweep: float,
    ) -> None:
        owner = "paper_two_link"
        self.l1 = _positive("l1 [m]", l1, owner)
        self.l2 = _positive("l2 [m]", l2, owner)
        self.duration = self._T = _positive("duration [s]", duration, owner)
        self.start_elbow = float(as_vector("start_elbow", start_elbow, 1)[0])
        self.end_elbow = float(as_vector("end_elbow", end_elbow, 1)[0])
        if not 0.0 < self.start_elbow < 0.5 * math.pi:
            raise TrajectoryError(
                f"{owner}: start_elbow must be in (0, π/2) [rad], got {start_elbow!r}"
            )
        if not self.start_elbow < self.end_elbow < math.pi - self.start_elbow:
            raise TrajectoryError(
                f"{owner}: end_elbow must be in (start_elbow, π - start_elbow) = "
                f"({self.start_elbow:.4g}, {math.pi - self.start_elbow:.4g}) [rad] so that "
                f"det J is lowest at the start, got {end_elbow!r}"
            )
        self.theta_start = float(as_vector("theta_start", theta_start, 1)[0])
        self.theta_sweep = float(as_vector("theta_sweep", theta_sweep, 1)[0])
        self.dim = 2
        self.r_start = self.radius_at_elbow(self.start_elbow)
        self.r_end = self.radius_at_elbow(self.end_elbow)

    def radius_at_elbow(self, q2: float) -> float:
        """End-point distance ``r`` [m] from the base at elbow angle ``q2`` [rad]."""
        l1, l2 = self.l1, self.l2
        return math.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(q2))

    def _polar(self, t: Any) -> tuple[Any, ...]:
        s, sd, sdd = min_jerk_profile(t, self._T)
        dr, dth = self.r_end - self.r_start, self.theta_sweep
        return (
            self.r_start + dr * s,
            dr * sd,
            dr * sdd,
            self.theta_start + dth * s,
            dth * sd,
            dth * sdd,
        )

    def sample(self, t: float) -> Reference:
        r, rd, rdd, th, thd, thdd = self._polar(_time(t))
        c, s = math.cos(th), math.sin(th)
        a_r, a_t = rdd - r * thd * thd, r * thdd + 2.0 * rd * thd
        return Reference(
            np.array([r * c, r * s]),
            np.array([rd * c - r * thd * s, rd * s + r * thd * c]),
            np.array([a_r * c - a_t * s, a_r * s + a_t * c]),
        )

    def sample_many(self, ts: Any) -> Reference:
        r, rd, rdd, th, thd, thdd = self._polar(_times(ts))
        c, s = np.cos(th), np.sin(th)
        a_r, a_t = rdd - r * thd * thd, r * thdd + 2.0 * rd * thd
        return Reference(
            np.column_stack([r * c, r * s]),
            np.column_stack([rd * c - r * thd * s, rd * s + r * thd * c]),
            np.column_stack([a_r * c - a_t * s, a_r * s + a_t * c]),
        )

    def det_j(self, ts: Any, elbow: Elbow = "down") -> np.ndarray:
        """``det J`` [m²] (eq. 13) along the path at times ``ts`` [s], elbow-down (> 0) or up."""
        r = self._polar(_times(ts))[0]
        l1, l2 = self.l1, self.l2
        c2 = (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        d = l1 * l2 * np.sqrt(np.clip(1.0 - c2 * c2, 0.0, None))
        return d if elbow == "down" else -d

    def start_q(self, elbow: Elbow = "down") -> np.ndarray:
        """Joint configuration ``(q1, q2)`` [rad] on the start of the path (eq. 6 IK)."""
        return two_link_ik(self.sample(0.0).x, self.l1, self.l2, elbow)

    def __repr__(self) -> str:
        return (
            f"paper_two_link(l1={self.l1}, l2={self.l2}, duration={self.duration}, "
            f"start_elbow={self.start_elbow:.4g}, end_elbow={self.end_elbow:.4g})"
        )


def paper_two_link(
    l1: float = 1.0,
    l2: float = 0.5,
    duration: float = 5.0,
    *,
    start_elbow: float = math.pi / 6,
    end_elbow: float = math.pi / 2,
    theta_start: float = 0.0,
    theta_sweep: float = math.pi / 2,
) -> PaperTwoLink:
    """Desired path of the paper's two-link simulation (section 6), in the x-y plane.

    The paper's Figs. 5–6 (X1(t), X2(t)) are not in our copy; only their properties are:
    det J "non zero all over the operating range" with "the lowest value at starting"
    (Fig. 7). This path is designed for them, for any link lengths (the text gives
    ``l2 = 5 m``, which may be a typo for 0.5 m; both work).

    Design. ``|det J| = l1 l2 |sin q2|`` (eq. 13) and ``r² = l1² + l2² + 2 l1 l2 cos q2``,
    so det J is a function of the end-point radius ``r`` alone: it vanishes on the
    boundary of the reachable annulus ``|l1 - l2| < r < l1 + l2`` and peaks at
    ``r* = sqrt(l1² + l2²)`` (q2 = 90°). The path starts at rest with the arm nearly
    stretched (elbow ``q2 = start_elbow = 30°``, radius ``r0``) on the +X1 axis and
    spirals in to ``r1 = r*`` (``q2 = end_elbow = 90°``) while turning ``θ`` by 90°
    counter-clockwise, both with one min-jerk progress ``s(t)`` (see
    :class:`PaperTwoLink`), ending at rest at ``t = duration`` and holding there.
    ``r`` and hence ``q2`` change monotonically, so (elbow down) det J rises
    monotonically from ``l1 l2 sin 30° = l1 l2 / 2`` at ``t = 0`` to its maximum
    ``l1 l2`` at the end: never zero, lowest at the start. Position, velocity and
    acceleration are analytic; velocity and acceleration are zero at both ends.

    Numbers for the default ``duration = 5 s``:

    ============================  =====================  =====================
    quantity                      l1 = 1, l2 = 0.5 m     l1 = 1, l2 = 5 m
    ============================  =====================  =====================
    annulus |l1-l2| < r < l1+l2   0.5 … 1.5 m            4 … 6 m
    r0 → r1                       1.4546 → 1.1180 m      5.8874 → 5.0990 m
    margin to outer / inner edge  0.045 m / 0.618 m      0.113 m / 1.099 m
    x(0) → x(T)                   (1.455, 0) → (0, 1.118) (5.887, 0) → (0, 5.099)
    det J(0) → det J(T)           0.25 → 0.50 m²         2.5 → 5.0 m²
    q(0) elbow down               (-9.9°, 30°)           (-25.1°, 30°)
    q(T) elbow down               (63.4°, 90°)           (11.3°, 90°)
    peak |ẋ|, peak |ẍ|            0.77 m/s, 0.52 m/s²    3.26 m/s, 2.13 m/s²
    peak |q̇1|, |q̇2|              0.49, 0.38 rad/s       0.27, 0.38 rad/s
    ============================  =====================  =====================

    Parameters
    ----------
    l1, l2 :
        Link lengths [m] of eq. (6).
    duration :
        Duration ``T`` [s] of the motion (> 0); the end point is held afterwards.
    start_elbow :
        Elbow angle ``|q2|`` [rad] at the start, in (0, π/2): smaller is closer to the
        stretched singularity (det J(0) = l1 l2 sin(start_elbow)) and to the outer edge.
    end_elbow :
        Elbow angle ``|q2|`` [rad] at the end, in (start_elbow, π - start_elbow).
    theta_start, theta_sweep :
        Polar angle [rad] of the start point and the angle turned through.

    Returns
    -------
    PaperTwoLink
        A 2-D trajectory (task ``"xy"``); ``.start_q(elbow)`` gives the joint
        configuration at its start, ``.det_j(ts)`` det J along it.
    """
    return PaperTwoLink(l1, l2, duration, start_elbow, end_elbow, theta_start, theta_sweep)


def paper_two_link_start_q(
    l1: float = 1.0, l2: float = 0.5, elbow: Elbow = "down", **path_options: Any
) -> np.ndarray:
    """Joint configuration ``(q1, q2)`` [rad] at the start of :func:`paper_two_link`.

    Analytic IK of eq. (6) (:func:`two_link_ik`) at ``x(0)``; start the simulation there
    with ``v = 0`` and the arm is on the path, at rest. ``path_options`` are passed to
    :func:`paper_two_link` (e.g. ``start_elbow``). Default: elbow down,
    ``q = (-0.1728, 0.5236)`` rad for ``l2 = 0.5 m``; ``(-0.4386, 0.5236)`` for 5 m.
    """
    return paper_two_link(l1, l2, **path_options).start_q(elbow)
