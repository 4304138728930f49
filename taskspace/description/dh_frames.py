"""D-H frames of a serial arm from its joint axes, including Hayati's β for nearly parallel axes.

Frames are built one after the other from the joint axes at q = 0 (points c_j,
unit directions u_j). For two consecutive axes that are not nearly parallel the
common normal fixes the next frame: its x axis is ±(u_j × u_{j+1})/‖u_j × u_{j+1}‖,
exactly orthogonal to both axes, and the row is plain D-H (β = 0).

For nearly parallel axes (angle below ``parallel_tol``) the common normal is
ill-conditioned (its foot moves by ‖offset‖/angle); Hayati's construction takes
instead the point P where the next axis crosses the plane through the current
origin perpendicular to the current axis, so the link offset d along the
current axis is zero, and a rotation β about the y axis of the intermediate
frame tilts z onto the next axis:

* standard: ⁱ⁻¹T_i = R_z(θ_i) T_z(d_i = 0) T_x(a_i) R_x(α_i) R_y(β_i),
  with a_i = ‖P − o‖, θ_i the angle of P − o, and (α, β) from
  R_z(θ)ᵀ u = R_x(α) R_y(β) e_z = (sin β, −sin α cos β, cos α cos β);
* modified: row i + 1 gets R_x(α) T_x(a) R_y(β) R_z(θ) T_z(d) and the frame on
  axis i sits where the previous x axis meets it (d_i = 0), its x pointing at P.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import ParameterError

_TOL = 1e-12


def rot(axis: int, angle: float) -> np.ndarray:
    """Homogeneous rotation about x (0), y (1) or z (2) [rad], 4 × 4."""
    T = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def trans(axis: int, dist: float) -> np.ndarray:
    """Homogeneous translation along x (0), y (1) or z (2) [m], 4 × 4."""
    T = np.eye(4)
    T[axis, 3] = dist
    return T


def link(convention: str, a: float, al: float, d: float, th: float, be: float) -> np.ndarray:
    """ⁱ⁻¹T_i at q = 0 for the row (a, α, d, θ, β) (module docstring)."""
    if convention == "standard":
        return rot(2, th) @ trans(2, d) @ trans(0, a) @ rot(0, al) @ rot(1, be)
    return rot(0, al) @ trans(0, a) @ rot(1, be) @ rot(2, th) @ trans(2, d)


def frame(origin: np.ndarray, z: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The frame with origin, z axis and x axis given (x ⊥ z, unit)."""
    T = np.eye(4)
    T[:3, 0], T[:3, 2] = x, z
    T[:3, 1] = np.cross(z, x)
    T[:3, 3] = origin
    return T


def perpendicular(z: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """The unit vector nearest ``hint`` that is perpendicular to ``z``."""
    for h in (hint, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        x = h - (h @ z) * z
        if np.linalg.norm(x) > 1e-6:
            return x / np.linalg.norm(x)
    raise AssertionError("unreachable")


def joint_axes(
    model: pin.Model, data: pin.Data, types: list[str]
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Points and unit directions of the joint axes at q = neutral (world), from the Jacobian.

    Leaves ``data`` at the neutral configuration with its frame placements updated.
    """
    n = model.njoints - 1
    pin.computeJointJacobians(model, data, pin.neutral(model))
    pin.updateFramePlacements(model, data)
    J = pin.getJointJacobian(model, data, n, pin.WORLD).reshape(6, model.nv)  # (6,) if nv = 1
    points, axes = [], []
    for j in range(1, n + 1):
        col = J[:, model.joints[j].idx_v]
        axis = col[:3] if types[j - 1] == "prismatic" else col[3:]
        axes.append(axis / np.linalg.norm(axis))
        points.append(data.oMi[j].translation.copy())
    return points, axes


def parallel_pairs(axes: list[np.ndarray], parallel_tol: float) -> list[bool]:
    """For j = 0 … n − 2: are axes j and j + 1 within ``parallel_tol`` [rad] of (anti)parallel?"""
    return [
        bool(np.linalg.norm(np.cross(axes[j], axes[j + 1])) < np.sin(parallel_tol))
        for j in range(len(axes) - 1)
    ]


def _normal(
    o: np.ndarray, u: np.ndarray, r: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Feet A (on o + s u), B (on r + t v) and unit direction x of the common normal (u ∦ v)."""
    c = np.cross(u, v)
    c = c / np.linalg.norm(c)
    w = o - r
    b, dd, e = u @ v, u @ w, v @ w
    den = 1.0 - b * b
    A = o + (b * e - dd) / den * u
    B = r + (e - b * dd) / den * v
    if np.linalg.norm(B - A) <= _TOL:  # intersecting axes: the sign of u × v
        return A, A, c
    return A, B, (c if (B - A) @ c >= 0.0 else -c)


def _crossing(o: np.ndarray, u: np.ndarray, r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Where the line r + t v crosses the plane through o perpendicular to u."""
    return r + ((o - r) @ u) / (v @ u) * v


def _angle(x0: np.ndarray, x1: np.ndarray, z: np.ndarray) -> float:
    """Angle [rad] turning unit x0 onto unit x1 about z (both ⊥ z)."""
    return float(np.arctan2(np.cross(x0, x1) @ z, x0 @ x1))


def wrap(angle: float) -> float:
    """Angle in (−π, π], with −π (and rounding around it) mapped to π; −0 to 0."""
    a = float(np.arctan2(np.sin(angle), np.cos(angle)))
    return np.pi if a <= -np.pi + 1e-12 else a + 0.0


def standard(
    points: list[np.ndarray],
    axes: list[np.ndarray],
    p_ee: np.ndarray,
    parallel: list[bool],
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Rows (n, 5) [a, α, d, θ, β] and frames 0 … n of the standard convention."""
    n = len(axes)
    z0 = axes[0]
    F = frame(points[0] - (points[0] @ z0) * z0, z0, perpendicular(z0, np.eye(3)[0]))
    frames, rows = [F], []
    for j in range(n):
        o, z, x = F[:3, 3], F[:3, 2], F[:3, 0]
        if j == n - 1:  # the last frame: on the last axis, x towards the end effector
            d = float((p_ee - o) @ z)
            radial = p_ee - o - d * z
            a = float(np.linalg.norm(radial))
            x1 = radial / a if a > 1e-9 else x
            row = (a if a > 1e-9 else 0.0, 0.0, d, _angle(x, x1, z), 0.0)
        elif parallel[j]:
            P = _crossing(o, z, points[j + 1], axes[j + 1])
            a = float(np.linalg.norm(P - o))
            x1 = (P - o) / a if a > _TOL else x
            th = _angle(x, x1, z)
            u = (rot(2, th)[:3, :3].T @ F[:3, :3].T) @ axes[j + 1]
            be = float(np.arcsin(np.clip(u[0], -1.0, 1.0)))
            row = (a if a > _TOL else 0.0, float(np.arctan2(-u[1], u[2])), 0.0, th, be)
        else:
            v = axes[j + 1]
            A, B, x1 = _normal(o, z, points[j + 1], v)
            al = float(np.arctan2(np.cross(z, v) @ x1, z @ v))
            row = (float((B - A) @ x1), al, float((A - o) @ z), _angle(x, x1, z), 0.0)
        row = (row[0], wrap(row[1]), row[2], wrap(row[3]), row[4])
        rows.append(row)
        F = F @ link("standard", *row)
        frames.append(F)
    return np.array(rows), frames


def modified(
    points: list[np.ndarray],
    axes: list[np.ndarray],
    p_ee: np.ndarray,
    parallel: list[bool],
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Rows (n, 5) [a, α, d, θ, β] and frames 0 … n of the modified (Craig) convention."""
    n = len(axes)
    z0 = axes[0]
    F = frame(points[0] - (points[0] @ z0) * z0, z0, perpendicular(z0, np.eye(3)[0]))
    frames, rows = [F], []
    landing = F[:3, 3]  # where the current x axis meets the next joint axis
    for j in range(n):
        u = axes[j]
        x_prev = F[:3, 0]
        if j == n - 1:
            O = points[j] + ((p_ee - points[j]) @ u) * u
            X = perpendicular(u, x_prev)
        elif parallel[j]:
            O = landing
            P = _crossing(O, u, points[j + 1], axes[j + 1])
            gap = float(np.linalg.norm(P - O))
            X = (P - O) / gap if gap > _TOL else perpendicular(u, x_prev)
            landing = P
        else:
            O, landing, X = _normal(points[j], u, points[j + 1], axes[j + 1])
        target = frame(O, u, X)
        row = decompose_modified(np.linalg.solve(F, target), beta=j > 0 and parallel[j - 1])
        rows.append(row)
        F = F @ link("modified", *row)
        frames.append(F)
    return np.array(rows), frames


def decompose_modified(T: np.ndarray, beta: bool) -> tuple[float, float, float, float, float]:
    """(a, α, d, θ, β) of T = R_x(α) T_x(a) R_y(β) R_z(θ) T_z(d), checked; β = 0 unless ``beta``."""
    R, p = T[:3, :3], T[:3, 3]
    be = float(np.arcsin(np.clip(R[0, 2], -1.0, 1.0))) if beta else 0.0
    al = float(np.arctan2(-R[1, 2], R[2, 2]))
    th = float(np.arctan2(-R[0, 1], R[0, 0]))
    z = R[:, 2]
    d = float((p[1] * z[1] + p[2] * z[2]) / (z[1] ** 2 + z[2] ** 2))
    a = float(p[0] - d * z[0])
    row = (a, wrap(al), d, wrap(th), be)
    err = np.abs(link("modified", *row) - T).max()
    if err > 1e-9 * max(1.0, np.abs(p).max()):
        raise ParameterError(
            f"DH.from_arm: internal frame construction is not in D-H form (error {err:.3g}); "
            "please report this arm"
        )
    return row
