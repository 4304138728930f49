"""The paper's two-link study path (section 6): :func:`paper_two_link` and its helpers."""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_vector
from ..errors import TrajectoryError
from .base import Reference, Trajectory, _positive, _time, _times, min_jerk_profile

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

    def sample_many(self, ts: ArrayLike) -> Reference:
        r, rd, rdd, th, thd, thdd = self._polar(_times(ts))
        c, s = np.cos(th), np.sin(th)
        a_r, a_t = rdd - r * thd * thd, r * thdd + 2.0 * rd * thd
        return Reference(
            np.column_stack([r * c, r * s]),
            np.column_stack([rd * c - r * thd * s, rd * s + r * thd * c]),
            np.column_stack([a_r * c - a_t * s, a_r * s + a_t * c]),
        )

    def det_j(self, ts: ArrayLike, elbow: Elbow = "down") -> np.ndarray:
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

    (Long for its docstring, which records how the path was reconstructed from the paper's
    text; the body is one call.)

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


__all__ = ["Elbow", "PaperTwoLink", "paper_two_link", "paper_two_link_start_q", "two_link_ik"]
