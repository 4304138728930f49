"""Checks for arrays that cross the library boundary.

Every public function that takes an array runs it through one of these, so a
wrong shape, a NaN or a string is met by a :class:`~taskspace.errors.TaskspaceError`
naming the argument instead of a bare numpy or Pinocchio error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import SupportsFloat, cast

import numpy as np
from numpy.typing import ArrayLike

from ._typing import FloatArray
from .errors import DimensionError, NonFiniteError, ParameterError, TaskspaceError


def as_vector(name: str, value: ArrayLike, size: int | None = None) -> FloatArray:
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
    arr = float_array(name, value, f"shape {expected}")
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


def as_measurement(name: str, value: ArrayLike, expected: str) -> FloatArray:
    """Return a measurement as a float64 array; NaN is allowed (a sensor dropout).

    Only the conversion is checked (strings, complex numbers, ragged lists are refused
    with a :class:`~taskspace.errors.DimensionError` naming ``expected``, e.g. "shape (3,)
    [m]"); the caller checks the shape.
    """
    return float_array(name, value, expected)


def as_matrix(
    name: str, value: ArrayLike, cols: int | None = None, rows: int | None = None
) -> FloatArray:
    """Return ``value`` as a finite float64 matrix with the given column (and row) count.

    A single row (1-D array of length ``cols``) is promoted to shape ``(1, cols)``.
    """
    arr = float_array(name, value, f"shape (N, {cols if cols is not None else 'n'})")
    if arr.ndim == 1 and cols is not None and arr.shape[0] == cols:
        arr = arr.reshape(1, cols)
    if arr.ndim != 2:
        hint = (
            "; a single column (e.g. the Jacobian of a one-joint arm, which Pinocchio "
            "returns 1-D) is shape (N, 1): reshape(-1, 1), or take Arm.jacobian(q)"
            if arr.ndim == 1
            else ""
        )
        raise DimensionError(
            f"{name} must be 2-D of shape (N, {cols if cols is not None else 'n'}), "
            f"got shape {arr.shape}{hint}"
        )
    if cols is not None and arr.shape[1] != cols:
        raise DimensionError(f"{name} must have {cols} columns, got shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows:
        raise DimensionError(f"{name} must have {rows} rows, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))
        raise NonFiniteError(f"{name} contains NaN or Inf at (row, col) {bad[:5].tolist()}")
    return np.ascontiguousarray(arr)


def real(name: str, value: ArrayLike, *, error: type[TaskspaceError] = ParameterError) -> float:
    """Return ``value`` as a finite float; refuse strings, booleans, complex, masked, NaN, Inf.

    ``error`` is the :class:`~taskspace.errors.TaskspaceError` subclass raised (default
    :class:`~taskspace.errors.ParameterError`), e.g. ``TrajectoryError`` for a trajectory.
    """
    if isinstance(value, (str, bytes, bool, np.bool_, np.ma.MaskedArray)) or _complex(value):
        raise error(
            f"{name} must be a number (real, not a string, bool or masked value), got "
            f"{_show(value)}"
        )
    try:
        x = float(cast(SupportsFloat, value))  # anything else is refused just below
    except OverflowError:
        raise error(f"{name} = {_show(value)} is too large for a float (beyond ±1.8e308)") from None
    except (TypeError, ValueError) as err:
        raise error(f"{name} must be a number, got {_show(value)}") from err
    if not math.isfinite(x):
        raise error(f"{name} must be finite, got {_show(value)}")
    return x


def positive(
    name: str,
    value: ArrayLike,
    *,
    allow_zero: bool = False,
    error: type[TaskspaceError] = ParameterError,
) -> float:
    """Return ``value`` as a float, checking that it is finite and > 0 (or >= 0).

    Numbers and 0-d arrays are accepted; strings, booleans and complex numbers are not
    (:func:`real`). ``error`` is the :class:`~taskspace.errors.TaskspaceError` subclass
    raised, e.g. ``TrajectoryError`` for a trajectory.
    """
    bound = ">= 0" if allow_zero else "> 0"
    try:
        x = real(name, value, error=error)
    except error as err:
        if "must be finite" not in str(err):
            raise
        x = math.nan
    if not (x >= 0.0 if allow_zero else x > 0.0):
        raise error(f"{name} must be finite and {bound}, got {_show(value)}")
    return x


def float_array(name: str, value: ArrayLike, expected: str) -> FloatArray:
    """``value`` as a float64 array (any shape; NaN kept), refusing what is not numbers.

    Refused with a :class:`~taskspace.errors.DimensionError` naming ``name`` and
    ``expected`` (e.g. "shape (6,)"): strings (also numeric ones such as ``"0.5"``) and
    arrays of them, booleans (``True`` is not the angle 1 rad), numpy masked arrays (the
    values hidden under the mask would be used), complex numbers, ragged lists and other
    objects. Integers beyond float64's range are a :class:`~taskspace.errors.NonFiniteError`.
    """
    what = _not_numbers(value)
    if what is not None:
        raise DimensionError(f"{name} must be real: an array of numbers of {expected}, got {what}")
    try:
        raw = np.asarray(value)
        kind = raw.dtype.kind
        if kind == "b" or (kind == "O" and _holds(raw, (str, bytes, bool, np.bool_, type(None)))):
            raise DimensionError(
                f"{name} must be real: an array of numbers of {expected}, got "
                f"{'booleans' if kind == 'b' else 'strings, booleans or None'}: {_show(value)}"
            )
        if kind in "USV":
            raise DimensionError(
                f"{name} must be real: an array of numbers of {expected}, got strings: "
                f"{_show(value)}; convert them yourself (e.g. np.array(values, dtype=float))"
            )
        return raw.astype(np.float64, copy=False)
    except OverflowError:
        raise NonFiniteError(
            f"{name} holds a number too large for float64 (beyond ±1.8e308): {_show(value)}"
        ) from None
    except (TypeError, ValueError) as err:
        if isinstance(err, DimensionError):
            raise
        raise DimensionError(
            f"{name} must be an array of numbers of {expected}, got "
            f"{type(value).__name__}: {_show(value)}"
        ) from err


def _not_numbers(value: ArrayLike) -> str | None:
    """What ``value`` is when it is plainly not an array of real numbers, else None."""
    if isinstance(value, np.ma.MaskedArray):
        return (
            f"a numpy masked array ({int(np.ma.count_masked(value))} masked entries, whose "
            "hidden values would be used); pass value.filled(x) or np.asarray(value) yourself"
        )
    if isinstance(value, (str, bytes)):
        return f"a string {_show(value)}; convert it yourself (e.g. float(text))"
    if _complex(value):
        return f"complex values: {_show(value)}"
    if isinstance(value, (list, tuple)) and _holds_in_list(value, (bool, np.bool_)):
        return f"booleans: {_show(value)}"
    return None


def _holds(arr: np.ndarray, types: tuple[type, ...]) -> bool:
    return any(isinstance(x, types) for x in arr.flat)


def _holds_in_list(value: Sequence[object], types: tuple[type, ...]) -> bool:
    """True if a (nested) list holds an instance of ``types`` (mixed lists become floats)."""
    todo: list[object] = [value]
    while todo:
        item = todo.pop()
        if isinstance(item, types):
            return True
        if isinstance(item, (list, tuple)):
            todo.extend(item)
    return False


def _show(value: object, size: int = 80) -> str:
    """A short repr for messages (never the whole of a long value; numpy scalars plain)."""
    try:
        text = repr(plain(value))
    except Exception:
        text = f"<{type(value).__name__}>"
    return text if len(text) <= size else text[: size - 3] + "..."


def plain(value: object) -> object:
    """``value`` for an error message: numpy scalars as plain numbers (``0``, not
    ``np.int64(0)``), numpy arrays as lists; anything else as it is."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray) and value.size <= 20:
        return value.tolist()
    return value


def _complex(value: ArrayLike) -> bool:
    """True for complex scalars and arrays (which float64 conversion would silently truncate)."""
    try:
        return isinstance(value, complex) or np.iscomplexobj(value)
    except ValueError:  # a ragged list: not complex, refused by the conversion
        return False
