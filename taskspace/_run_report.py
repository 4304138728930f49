"""Warnings about a finished run: long voltage saturation and camera dropouts.

:func:`~taskspace.simulate` calls :func:`warn_about_run` once, after the loop, on the
logged samples, so the control loop itself carries no extra checks. Each warning is a
:class:`~taskspace.errors.SimulationWarning` naming the times [s] involved.
"""

from __future__ import annotations

import warnings

import numpy as np

from .errors import SimulationWarning
from .result import Result

SATURATION_WARNING_TIME = 0.1
"""Total time [s] at the voltage limit from which a run warns (shorter transients are routine)."""


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in a boolean vector."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def _longest(mask: np.ndarray, t: np.ndarray, dt: float) -> tuple[float, float]:
    start, end = _runs(mask)
    j = int(np.argmax(end - start))
    stop = float(t[end[j]]) if end[j] < len(t) else float(t[-1])  # the run's end at most
    return float(t[start[j]]), stop


def saturation_message(
    voltage: np.ndarray, max_voltage: np.ndarray, t: np.ndarray, dt: float
) -> str | None:
    """Describe the samples where a motor voltage sits at ±max_voltage, or ``None``.

    ``None`` when the total time at the limit is below :data:`SATURATION_WARNING_TIME`.
    """
    at_limit = (np.abs(voltage) >= max_voltage * (1.0 - 1e-12)).any(axis=1)
    total = float(at_limit.sum()) * dt
    if total < SATURATION_WARNING_TIME:
        return None
    a, b = _longest(at_limit, t, dt)
    joints = np.flatnonzero((np.abs(voltage) >= max_voltage * (1.0 - 1e-12)).any(axis=0))
    return (
        f"motor voltage saturated at ±max_voltage for {total:.3g} s of the run "
        f"({100.0 * total / (len(t) * dt):.3g} %, joints {joints.tolist()}), first at "
        f"t = {float(t[np.argmax(at_limit)]):.6g} s, longest from t = {a:.6g} s to t = {b:.6g} s; "
        "the commanded torque was not delivered there (check the gains, the trajectory's "
        "speed or DCMotor.max_voltage)"
    )


def dropout_message(x_measured: np.ndarray, t: np.ndarray, dt: float) -> str | None:
    """Describe the control instants without a finite camera reading, or ``None``.

    Instants before the first frame arrives (camera latency) are not counted.
    """
    missing = ~np.isfinite(x_measured).all(axis=1)
    if not missing.any():
        return None
    first_frame = int(np.argmin(missing)) if not missing.all() else len(missing)
    if first_frame < len(missing):
        missing[:first_frame] = False
        if not missing.any():
            return None
    n = int(missing.sum())
    a, b = _longest(missing, t, dt)
    return (
        f"camera gave no finite task position at {n} of {len(t)} control instants, first at "
        f"t = {float(t[np.argmax(missing)]):.6g} s, longest gap from t = {a:.6g} s "
        f"to t = {b:.6g} s; "
        "the controller used the model's forward kinematics of the encoder angles there "
        "(result.x_measured is NaN at those samples)"
    )


def warn_about_run(result: Result, max_voltage: np.ndarray | None, sensors: bool) -> None:
    """Issue the :class:`SimulationWarning` s of a run (stack level: the caller of simulate)."""
    t = result.t
    if t.size == 0:
        return
    dt = float(result.meta["dt"])
    messages = []
    if max_voltage is not None:
        messages.append(saturation_message(result.voltage, max_voltage, t, dt))
    if sensors:
        messages.append(dropout_message(result.x_measured, t, dt))
    for message in messages:
        if message is not None:
            warnings.warn(message, SimulationWarning, stacklevel=3)


__all__ = ["SATURATION_WARNING_TIME", "warn_about_run"]
