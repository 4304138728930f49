"""Warnings about a finished run: voltage saturation, camera dropouts, joint limits.

:func:`~taskspace.simulate` calls :func:`warn_about_run` once, after the loop, on the
logged samples, so the control loop itself carries no extra checks. Each warning is a
:class:`~taskspace.errors.SimulationWarning` naming the times [s] involved.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numpy as np

from ._model_text import by_content, fresh
from ._typing import JsonDict
from .errors import LimitWarning, SimulationWarning
from .joints import joint_layout
from .limits import EFFORT, POSITION, VELOCITY, JointLimits
from .result import Result

if TYPE_CHECKING:
    from .plants.base import PlantProtocol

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


def run_meta(
    plant: PlantProtocol,
    raised: tuple[BaseException, float] | None,
    failure: tuple[str, float] | None,
) -> JsonDict:
    """``meta`` entries for the verdict: URDF limits, joint layout, where the run stopped."""
    arm = plant.arm
    ma = plant.motor_arrays
    stopped: JsonDict | None = None
    if raised is not None:
        err, time = raised
        stopped = {
            "time": float(time),
            "reason": "controller",
            "error": type(err).__name__,
            "message": str(err)[:500],
        }
    elif failure is not None:
        stopped = {"time": float(failure[1]), "reason": "diverged", "message": failure[0][:500]}
    limits, layout = fresh(  # one look-up: the model's binary archive is written once
        by_content(
            arm.model,
            ("limits and layout", arm.nv),
            lambda: (JointLimits.from_arm(arm).to_meta(), joint_layout(arm.model)),
        )
    )
    return {
        "limits": limits,
        "joint_layout": layout,
        "max_voltage": None if ma is None else [float(v) for v in ma.max_voltage],
        "stopped": stopped,
    }


CONDITION_TIE = 1e-9
"""Relative width [-] within which condition numbers count as the run's maximum.

The condition number of a sample is computed (from the eigenvalues of J Jᵀ) only to a
relative ``~ eps κ²``; samples equal up to that (a joint held by friction, an arm at rest)
are one plateau, and :func:`condition_meta` times the maximum at the plateau's first
sample, not at whichever sample the rounding favoured. ``1e-9`` is above that rounding
for κ ≲ 10³ (eps κ² = 2e-10) and far below a physical change of κ between samples."""


def condition_meta(condition: np.ndarray, dt: float) -> JsonDict:
    """Largest condition number σ_max/σ_min of the true arm's J over the run and its time.

    The time is the first sample within :data:`CONDITION_TIE` of the largest value (``t =
    k dt`` [s]); ``max_condition`` is that largest value (1e300 for a singular J).
    """
    finite = np.where(np.isnan(condition), -1.0, condition)
    if finite.size == 0 or finite.max() < 0:
        return {"max_condition": None, "max_condition_time": None}
    kappa = float(finite.max())
    k = int(np.argmax(finite >= kappa * (1.0 - CONDITION_TIE)))
    return {"max_condition": kappa if math.isfinite(kappa) else 1e300, "max_condition_time": k * dt}


def _joint_runs(mask: np.ndarray, t: np.ndarray) -> str:
    share = 100.0 * float(mask.mean())
    return f"{share:.3g} % of the run, first at t = {float(t[np.argmax(mask)]):.4g} s"


def limit_message(result: Result) -> str | None:
    """Describe joint-limit violations and the controller's limit activity, or ``None``.

    Names each joint with: how far beyond its position limit it went, its peak speed
    against the velocity limit, its peak torque against ``effort`` (all when exceeded),
    and the share of the run the controller spent clipping, braking or pushing it away
    from a limit (when ≥ :data:`SATURATION_WARNING_TIME` in total).
    """
    from .verdict import POSITION_SLACK, SPEED_SLACK, angles_of

    d = result.meta.get("limits")
    if not isinstance(d, dict) or len(result) == 0:
        return None
    lim, t = JointLimits.from_meta(d), result.t
    dt = float(result.meta.get("dt", 1.0))
    theta, speed, torque = angles_of(result), np.abs(result.v), np.abs(result.torque)
    act = np.asarray(result.limit_activity, dtype=np.int64)
    # every joint's peaks at once (max is exact: the per-joint values, bit for bit); the
    # loop below only writes the message of the joints that exceed a limit
    over_all = np.maximum(theta - lim.upper, lim.lower - theta)
    over_max, speed_max = over_all.max(axis=0), speed.max(axis=0)
    torque_max = np.fmax.reduce(torque, axis=0)  # nanmax without its all-NaN warning
    bits = (EFFORT, VELOCITY, POSITION)
    counts = [((act & bit) != 0).sum(axis=0) if act.size else None for bit in bits]
    parts = []
    for i, name in enumerate(lim.names):
        if over_max[i] > POSITION_SLACK:
            over = over_all[:, i]
            side = "upper" if theta[np.argmax(over), i] > lim.upper[i] else "lower"
            bound = lim.upper[i] if side == "upper" else lim.lower[i]
            parts.append(
                f"{name} beyond its {side} limit {bound:.4g} by up to {over.max():.3g} "
                f"({_joint_runs(over > POSITION_SLACK, t)})"
            )
        if speed_max[i] > (1 + SPEED_SLACK) * lim.velocity[i]:
            parts.append(
                f"{name} speed up to {speed[:, i].max():.3g} > limit {lim.velocity[i]:.3g} "
                f"({_joint_runs(speed[:, i] > lim.velocity[i], t)})"
            )
        peak = np.nanmax(torque[:, i]) if np.isnan(torque_max[i]) else torque_max[i]
        if peak > lim.effort[i] * (1 + 1e-9):
            parts.append(f"{name} torque up to {peak:.3g} > effort {lim.effort[i]:.3g}")
        for bit, count, what in zip(
            bits, counts, ("clipped at effort", "braked", "pushed from a limit"), strict=True
        ):
            if count is not None and count[i] * dt >= SATURATION_WARNING_TIME:
                mask = (act[:, i] & bit) != 0
                parts.append(f"{name} {what} by the controller ({_joint_runs(mask, t)})")
    if not parts:
        return None
    return "joint limits: " + "; ".join(parts)


def warn_about_run(result: Result, max_voltage: np.ndarray | None, sensors: bool) -> None:
    """Issue the :class:`SimulationWarning` s of a run (stack level: the caller of simulate)."""
    t = result.t
    if t.size == 0:
        return
    dt = float(result.meta["dt"])
    messages: list[tuple[str | None, type[Warning]]] = []
    if max_voltage is not None:
        messages.append((saturation_message(result.voltage, max_voltage, t, dt), SimulationWarning))
    if sensors:
        messages.append((dropout_message(result.x_measured, t, dt), SimulationWarning))
    if not result.meta.get("stopped"):  # a run that stopped raises: its error says why
        messages.append((limit_message(result), LimitWarning))
    for message, category in messages:
        if message is not None:
            warnings.warn(message, category, stacklevel=3)


__all__ = [
    "CONDITION_TIE",
    "SATURATION_WARNING_TIME",
    "condition_meta",
    "limit_message",
    "run_meta",
    "warn_about_run",
]
