"""Checks for arrays that cross the library boundary.

Every public function that takes an array runs it through one of these, so a
wrong shape, a NaN or a string is met by a :class:`~taskspace.errors.TaskspaceError`
naming the argument instead of a bare numpy or Pinocchio error.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import DimensionError, NonFiniteError, ParameterError, TaskspaceError


def as_vector(name: str, value: Any, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite contiguous float64 vector of length ``size``.

    Lists, tuples, integer arrays and non-contiguous views are accepted; a
    column or row matrix of the right length is flattened.

    Raises
    ------
    DimensionError
        If the value is not one-dimensional or has the wrong length.
    NonFiniteError
        If it contains NaN or Inf.
    """
    expected = f"({size},)" if size is not None else "a 1-D array"
    try:
        arr = np.asarray(value, dtype=np.float64) if not _complex(value) else None
    except (TypeError, ValueError) as err:
        raise DimensionError(
            f"{name} must be an array of numbers of shape {expected}, got "
            f"{type(value).__name__}: {value!r:.80}"
        ) from err
    if arr is None:
        raise DimensionError(
            f"{name} must be real numbers of shape {expected}, got complex values: {value!r:.80}"
        )
    if arr.ndim != 1:
        if arr.ndim == 2 and 1 in arr.shape:
            arr = arr.reshape(-1)
        elif arr.ndim == 0 and size == 1:
            arr = arr.reshape(1)
        else:
            expected = f"({size},)" if size is not None else "a 1-D array"
            raise DimensionError(f"{name} must have shape {expected}, got shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise DimensionError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        bad = np.flatnonzero(~np.isfinite(arr))
        raise NonFiniteError(
            f"{name} contains NaN or Inf at index {bad.tolist()[:10]}: {arr[bad][:10]}"
        )
    return np.ascontiguousarray(arr)


def as_measurement(name: str, value: Any, expected: str) -> np.ndarray:
    """Return a measurement as a float64 array; NaN is allowed (a sensor dropout).

    Only the conversion is checked (strings, complex numbers, ragged lists are refused
    with a :class:`~taskspace.errors.DimensionError` naming ``expected``, e.g. "shape (3,)
    [m]"); the caller checks the shape.
    """
    try:
        if _complex(value):
            raise TypeError("complex")
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise DimensionError(
            f"{name} must be real numbers of {expected}, got {value!r:.80}"
        ) from err


def as_matrix(
    name: str, value: Any, cols: int | None = None, rows: int | None = None
) -> np.ndarray:
    """Return ``value`` as a finite float64 matrix with the given column (and row) count.

    A single row (1-D array of length ``cols``) is promoted to shape ``(1, cols)``.
    """
    try:
        arr = np.asarray(value, dtype=np.float64) if not _complex(value) else None
    except (TypeError, ValueError) as err:
        raise DimensionError(
            f"{name} must be a 2-D array of numbers, got {type(value).__name__}"
        ) from err
    if arr is None:
        raise DimensionError(f"{name} must be real, got complex values")
    if arr.ndim == 1 and cols is not None and arr.shape[0] == cols:
        arr = arr.reshape(1, cols)
    if arr.ndim != 2:
        raise DimensionError(
            f"{name} must be 2-D of shape (N, {cols if cols is not None else 'n'}), "
            f"got shape {arr.shape}"
        )
    if cols is not None and arr.shape[1] != cols:
        raise DimensionError(f"{name} must have {cols} columns, got shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows:
        raise DimensionError(f"{name} must have {rows} rows, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))
        raise NonFiniteError(f"{name} contains NaN or Inf at (row, col) {bad[:5].tolist()}")
    return np.ascontiguousarray(arr)


def positive(
    name: str,
    value: Any,
    *,
    allow_zero: bool = False,
    error: type[TaskspaceError] = ParameterError,
) -> float:
    """Return ``value`` as a float, checking that it is finite and > 0 (or >= 0).

    Numbers and 0-d arrays are accepted; strings, booleans and complex numbers are not.
    ``error`` is the :class:`~taskspace.errors.TaskspaceError` subclass raised (default
    :class:`~taskspace.errors.ParameterError`), e.g. ``TrajectoryError`` for a trajectory.
    """
    if isinstance(value, (str, bytes, bool, np.bool_)) or _complex(value):
        raise error(f"{name} must be a number (real, not a string or bool), got {value!r:.80}")
    try:
        x = float(value)
    except (TypeError, ValueError) as err:
        raise error(f"{name} must be a number, got {value!r:.80}") from err
    ok = x >= 0.0 if allow_zero else x > 0.0
    if not np.isfinite(x) or not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise error(f"{name} must be finite and {bound}, got {value!r}")
    return x


def _complex(value: Any) -> bool:
    """True for complex scalars and arrays (which float64 conversion would silently truncate)."""
    return isinstance(value, complex) or np.iscomplexobj(value)
