"""Checks and diagnostics of :class:`~taskspace.TaskSpaceController` (outside the step)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_measurement, float_array
from .arm import Arm
from .errors import ControlWarning, DimensionError, MappingError, NonFiniteError, ParameterError
from .limits import JointLimits, LimitShaper
from .mappings import Inverse, Mapping


def check_task(arm: Arm, mapping: Mapping) -> None:
    """J⁻¹ needs a square J (MappingError); more task rows than joints warns."""
    if isinstance(mapping, Inverse) and arm.task_dim != arm.nv:
        raise MappingError(
            f"mapping 'inverse' needs a square Jacobian, but {arm.name!r} with task "
            f"{arm.task!r} has a {arm.task_dim}x{arm.nv} J; use mapping='pinv', 'dls' or "
            f"'transpose', or a task with {arm.nv} rows"
        )
    if arm.task_dim > arm.nv:
        warnings.warn(underactuated_message(arm), ControlWarning, stacklevel=3)


def same_kinematics(a: Arm, b: Arm) -> bool:
    """Do ``a`` and ``b`` give the same task Jacobian and position at every ``q``, bit for bit?

    True when their Pinocchio models are equal (``==``: joints, placements, frames, every
    parameter) once ``b``'s armature is set to ``a``'s (a plant's motors add ``N² Jm`` to
    it; the kinematics never reads it), with the same end-effector frame and task rows.
    """
    if a is b:
        return True
    if a.ee_id != b.ee_id or a.rows != b.rows or a.model.nv != b.model.nv:
        return False
    model = b.model.copy()
    model.armature = np.array(a.model.armature, dtype=float)
    return bool(model == a.model)


def underactuated_message(arm: Arm) -> str:
    """Why a task with more rows m than joints n cannot be tracked: rank J ≤ n < m."""
    m, n = arm.task_dim, arm.nv
    example = {1: "", 2: ", e.g. task='xy'"}.get(n, ", e.g. task='position'")
    return (
        f"{arm.name}: task {arm.task!r} has {m} rows but the arm has {n} joints: J is {m}×{n}, "
        f"at most {n} task directions can be controlled; the rest of the error stays (use a "
        f"task with ≤ {n} rows{example})"
    )


def joint_damping(
    value: float | Sequence[float] | NDArray[np.float64], nv: int
) -> NDArray[np.float64] | float:
    """``D`` [N·m·s/rad] as a float or an (nv,) array, finite and ≥ 0 (ParameterError)."""
    try:
        arr = float_array("joint_damping", value, f"a number or shape ({nv},) [N·m·s/rad]")
    except (DimensionError, NonFiniteError) as err:  # strings, bools, masked, complex, 10**400
        raise ParameterError(str(err)) from err
    if arr.ndim == 0:
        d = float(arr)
        if not np.isfinite(d) or d < 0:
            raise ParameterError(f"joint_damping must be finite and >= 0 N·m·s/rad, got {value!r}")
        return d
    if arr.shape != (nv,):
        raise DimensionError(f"joint_damping must be a scalar or shape ({nv},), got {arr.shape}")
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ParameterError(f"joint_damping must be finite and >= 0 N·m·s/rad, got {value!r}")
    return arr


def make_shaper(arm: Arm, limits: bool | JointLimits) -> LimitShaper | None:
    """The limit stage for ``limits`` (``False``: none; ``True``: the URDF's)."""
    if limits is False:
        return None
    return LimitShaper(arm, None if limits is True else limits)


def check_measured_x(x: ArrayLike, shape: tuple[int], arm_name: str) -> NDArray[np.float64]:
    """The measured task position as a float array of ``shape`` (NaN allowed: dropout)."""
    arr = as_measurement("measured x", x, f"shape {shape}")
    if arr.shape != shape:
        raise DimensionError(
            f"measured x must have shape {shape} (task rows of {arm_name!r}), got shape {arr.shape}"
        )
    return arr


def jacobian_measures(J: NDArray[np.float64]) -> tuple[float, float]:
    """``(det J, manipulability)``: det J and |det J| for a square J, else NaN and √det(J Jᵀ).

    √det(J Jᵀ) is 0 for more task rows than joints (rank J ≤ n < m), as in the log.
    """
    m, n = J.shape
    if m == n:
        det = float(np.linalg.det(J))
        return det, abs(det)
    if m > n:
        return float("nan"), 0.0
    return float("nan"), float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


__all__ = [
    "check_measured_x",
    "check_task",
    "jacobian_measures",
    "joint_damping",
    "make_shaper",
    "underactuated_message",
]
