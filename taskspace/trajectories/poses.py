"""Poses as task vectors: ``pin.SE3``, ``(position, rotation)`` pairs → ``[p; log₃(R)]``.

The "pose" task's coordinates are the 6-vector ``x = [p; θ]``: the world position
``p`` [m] of the end-effector frame and the rotation vector ``θ = log₃(R)`` [rad] of its
world orientation ``R`` (:meth:`~taskspace.Arm.task_position`). Wherever a trajectory
takes a pose target or waypoint it also accepts

- a ``pinocchio.SE3`` (``.translation``, ``.rotation``),
- a pair ``(position, rotation)`` with ``position`` of shape (3,) and ``rotation`` a
  3×3 rotation matrix, a unit quaternion ``(x, y, z, w)`` (scalar last, the order of
  scipy and of ``pin.Quaternion.coeffs()``), a ``pin.Quaternion`` or a
  ``scipy.spatial.transform.Rotation``,

and :func:`pose_vector` turns any of these into the 6-vector.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from .._validation import as_vector
from ..errors import DimensionError, TrajectoryError

_ORTHO_TOL = 1e-6  # |RᵀR − I| and |det R − 1| accepted for a rotation matrix
_QUAT_TOL = 1e-3  # |‖q‖ − 1| accepted (and normalised away) for a quaternion


def _shape(obj: Any) -> tuple[int, ...] | None:
    if isinstance(obj, (pin.Quaternion, Rotation)):
        return None
    try:
        return tuple(np.shape(obj))
    except (TypeError, ValueError):
        return None


def is_pose(obj: Any) -> bool:
    """True for a ``pin.SE3`` or a ``(position, rotation)`` pair (module docstring)."""
    if isinstance(obj, pin.SE3):
        return True
    if not isinstance(obj, (tuple, list)) or len(obj) != 2:
        return False
    rot = obj[1]
    if isinstance(rot, (pin.Quaternion, Rotation)):
        return True
    return _shape(obj[0]) == (3,) and _shape(rot) in ((3, 3), (4,))


def _rotation_vector(name: str, rot: Any) -> np.ndarray:
    """``log₃(R)`` [rad] of a rotation matrix, quaternion (x, y, z, w) or Rotation."""
    if isinstance(rot, Rotation):
        if not rot.single:
            raise DimensionError(f"{name}: one rotation expected, got a stack of {len(rot)}")
        return np.asarray(rot.as_rotvec(), dtype=float)
    if isinstance(rot, pin.Quaternion):
        rot = rot.coeffs()
    arr = np.asarray(rot, dtype=float)
    if not np.isfinite(arr).all():
        raise TrajectoryError(f"{name}: rotation holds NaN or Inf: {arr.tolist()}")
    if arr.shape == (4,):
        norm = float(np.linalg.norm(arr))
        if abs(norm - 1.0) > _QUAT_TOL:
            raise TrajectoryError(
                f"{name}: a quaternion (x, y, z, w) must have norm 1, got norm {norm:.6g}; "
                "normalise it (q / |q|) and check the order: scalar w last"
            )
        return np.asarray(Rotation.from_quat(arr / norm).as_rotvec(), dtype=float)
    ortho = float(np.abs(arr.T @ arr - np.eye(3)).max())
    det = float(np.linalg.det(arr))
    if ortho > _ORTHO_TOL or abs(det - 1.0) > _ORTHO_TOL:
        raise TrajectoryError(
            f"{name}: not a rotation matrix (|RᵀR − I| = {ortho:.3g}, det R = {det:.6g}); "
            "give an orthonormal 3×3 matrix with det +1, or a unit quaternion (x, y, z, w)"
        )
    return np.asarray(pin.log3(arr), dtype=float)


def pose_vector(pose: Any, name: str = "pose") -> np.ndarray:
    """The task 6-vector ``[p; log₃(R)]`` of a pose (module docstring for what is accepted).

    A plain 6-vector is returned as a float copy.

    Raises
    ------
    TrajectoryError
        A rotation that is not one (non-orthonormal matrix, quaternion far from unit
        norm), or NaN/Inf in it.
    DimensionError, NonFiniteError
        A position or plain vector of the wrong shape, or non-finite.
    """
    if isinstance(pose, pin.SE3):
        return np.concatenate([pose.translation, pin.log3(pose.rotation)])
    if is_pose(pose):
        position = as_vector(f"{name} position", pose[0], 3)
        return np.concatenate([position, _rotation_vector(f"{name} rotation", pose[1])])
    return as_vector(name, pose, 6).copy()


def task_vector(name: str, obj: Any, dim: int | None = None) -> np.ndarray:
    """``obj`` as a task vector: a pose (→ 6-vector) or a plain array of length ``dim``."""
    if not is_pose(obj):
        return as_vector(name, obj, dim)
    if dim is not None and dim != 6:
        raise DimensionError(
            f"{name}: a pose (SE3 or (position, rotation)) gives 6 task coordinates, but the "
            f"task has {dim} rows; use task='pose', or give only the {dim} task coordinates"
        )
    return pose_vector(obj, name)


def task_points(name: str, obj: Any) -> Any:
    """A sequence of poses as an ``(N, 6)`` array; anything else is returned unchanged."""
    if isinstance(obj, (list, tuple)) and obj and all(is_pose(p) for p in obj):
        return np.array([pose_vector(p, f"{name}[{k}]") for k, p in enumerate(obj)])
    return obj


__all__ = ["is_pose", "pose_vector", "task_points", "task_vector"]
