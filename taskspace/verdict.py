"""An honest verdict on a finished run: did it track, and if not, why (``Result.status``).

:func:`verdict` reads only the logged samples and ``Result.meta`` (limits, task rows, where
the simulator stopped), so a saved run gets the same verdict as the live one.

Tracked
-------
The task error is split into its position rows ``e_p`` [m] and orientation rows ``e_o``
[rad]. Each part has a *motion scale* ``S = max_k ‖x_d(t_k) − x(t_0)‖`` over its rows (the
size of the commanded motion, step or path, from where the arm started) and two
tolerances, absolute floors plus shares of ``S``:

.. math::

    tol_{final} = \\max(a, F S), \\qquad tol_{RMS} = \\max(a, R S)

with ``a`` = :data:`POSITION_TOLERANCE` (1 mm) for positions and
:data:`ORIENTATION_TOLERANCE` (0.01 rad) for orientations, ``F`` =
:data:`FINAL_SHARE` (5 %) and ``R`` = :data:`RMS_SHARE` (25 %, the start transient of a
step counts). A run *tracked* when, for both parts, the final error ≤ tol_final and
the RMS error ≤ tol_RMS.

Statuses (first that applies)
-----------------------------
``"diverged"``
    the simulator stopped on a NaN/Inf or absurd state, or the run did not track and its
    joint speed exceeded :data:`DIVERGE_SPEED` × the URDF limit and
    :data:`DIVERGE_SPEED_DEFAULT` (100 rad/s), or its error :data:`DIVERGE_ERROR` × the
    motion scale. The message names the likely cause from what the run saw: a
    near-singular Jacobian (condition number ≥ :data:`SINGULAR_CONDITION`), a period-2
    oscillation (dt too large for the gains) or else the gains.
``"limit violated"``
    a joint went beyond its URDF position limit by more than :data:`POSITION_SLACK`, or
    the torque exceeded ``effort``.
``"overspeed"``
    a joint speed exceeded ``(1 + SPEED_SLACK)`` × its URDF velocity limit.
``"singular"``
    the controller stopped at a singular Jacobian (J⁻¹), or the run did not track and
    met a condition number ≥ :data:`SINGULAR_CONDITION`.
``"saturated"``
    the torque was held at ``effort`` by the controller or a motor voltage at its limit
    for at least :data:`SATURATION_SHARE` of the control periods.
``"limited"``
    the controller's limits (:mod:`taskspace.limits`) braked a joint at its speed limit
    or held it at a position limit for at least :data:`SATURATION_SHARE` of the periods.
``"not converged"``
    none of the above, but the run did not track.
``"ok"``
    tracked, and none of the above.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple, TypedDict

import numpy as np

from ._typing import FloatArray
from .limits import EFFORT, POSITION, VELOCITY, JointLimits

if TYPE_CHECKING:
    from .result import Result

STATUSES = (
    "ok",
    "not converged",
    "diverged",
    "singular",
    "limit violated",
    "overspeed",
    "saturated",
    "limited",
)
"""Every value of ``Result.status``."""
POSITION_TOLERANCE = 1e-3
"""Absolute floor [m] of the position tolerances."""
ORIENTATION_TOLERANCE = 1e-2
"""Absolute floor [rad] of the orientation tolerances."""
FINAL_SHARE = 0.05
"""Final-error tolerance as a share of the motion scale."""
RMS_SHARE = 0.25
"""RMS-error tolerance as a share of the motion scale."""
DIVERGE_SPEED = 10.0
"""Joint speed, as a multiple of the velocity limit, that counts as a blow-up."""
DIVERGE_SPEED_DEFAULT = 100.0
"""Lowest blow-up speed [rad/s] (a joint without a velocity limit: this)."""
DIVERGE_ERROR = 10.0
"""Peak error, as a multiple of the motion scale (or of the tolerance), that counts as a blow-up."""
SINGULAR_CONDITION = 1e3
"""Condition number σ_max/σ_min of J from which a run counts as near a singularity."""
POSITION_SLACK = 0.02
"""Allowed overshoot [rad or m] beyond a position limit before it counts as violated."""
SPEED_SLACK = 0.1
"""Allowed share over the velocity limit before a run counts as overspeed."""
SATURATION_SHARE = 0.1
"""Share of control periods at the effort / voltage limit from which a run is saturated."""


class TrackingPart(TypedDict):
    """The errors of one part of the task (position [m] or orientation [rad])."""

    final: float  #: error at the last sample
    rms: float  #: RMS error over the run
    peak: float  #: largest error
    scale: float  #: largest distance of the target from the start: the size of the move
    final_tolerance: float  #: the final error allowed
    rms_tolerance: float  #: the RMS error allowed
    tracked: bool  #: both within their tolerances


class _LimitNames(TypedDict):
    names: list[str]  #: joint names of the limits (empty without limits)


class LimitFindings(_LimitNames, total=False):
    """What :func:`limit_findings` measured: ``names`` always, the other keys only when
    their data is there (URDF limits, limit activity, motors)."""

    effort_share: float  #: share of samples with an effort clip
    held_share: float  #: share of samples with a speed or position brake
    held_joints: list[int]  #: joints braked at some sample
    voltage_share: float  #: share of samples at the motors' voltage limit
    position_excess: FloatArray  #: (nv,) largest excursion beyond a position limit [rad, m]
    position_share: float  #: share of samples beyond a position limit
    speed_ratio: FloatArray  #: (nv,) peak |q̇| / velocity limit
    peak_speed: float  #: peak |q̇| over all joints [rad/s, m/s]
    effort_ratio: FloatArray  #: (nv,) peak |τ| / effort limit
    limits: JointLimits  #: the limits the run was checked against


class VerdictDetails(TypedDict):
    """:attr:`Verdict.details`: the numbers the verdict was computed from."""

    tracking: dict[str, TrackingPart]  #: per part ("position", "orientation")
    limits: LimitFindings


class Verdict(NamedTuple):
    """What :func:`verdict` returns."""

    status: str  #: one of :data:`STATUSES`
    message: str  #: the numbers behind it, and the likely cause when it failed
    tracked: bool  #: final and RMS errors within the tolerances
    details: VerdictDetails  #: the measured quantities (errors, tolerances, shares, …)


def _parts(result: Result) -> list[tuple[str, np.ndarray, float]]:
    rows = np.asarray(result.meta.get("task_rows", range(result.error.shape[1])), dtype=int)
    if rows.size != result.error.shape[1]:
        rows = np.arange(result.error.shape[1])
    parts = []
    for name, mask, floor in (
        ("position", rows < 3, POSITION_TOLERANCE),
        ("orientation", rows >= 3, ORIENTATION_TOLERANCE),
    ):
        if mask.any():
            parts.append((name, np.flatnonzero(mask), floor))
    return parts


def tracking(result: Result) -> tuple[bool, dict[str, TrackingPart]]:
    """Whether the run tracked (module docstring), with the errors and tolerances per part."""
    out: dict[str, TrackingPart] = {}
    if len(result) == 0:
        return False, out
    ok = True
    for name, cols, floor in _parts(result):
        e = np.linalg.norm(result.error[:, cols], axis=1)
        scale = float(np.max(np.linalg.norm(result.x_des[:, cols] - result.x[0, cols], axis=1)))
        final, rms = float(e[-1]), float(np.sqrt(np.mean(e**2)))
        tol_f, tol_r = max(floor, FINAL_SHARE * scale), max(floor, RMS_SHARE * scale)
        part_ok = math.isfinite(final) and final <= tol_f and rms <= tol_r
        ok = ok and part_ok
        out[name] = {
            "final": final,
            "rms": rms,
            "peak": float(np.max(e)),
            "scale": scale,
            "final_tolerance": tol_f,
            "rms_tolerance": tol_r,
            "tracked": part_ok,
        }
    return ok, out


def _limits(result: Result) -> JointLimits | None:
    d = result.meta.get("limits")
    if not isinstance(d, dict):
        return None
    lim = JointLimits.from_meta(d)
    return lim if lim.lower.shape == (result.v.shape[1],) else None


def angles_of(result: Result) -> np.ndarray:
    """Joint angles (K+1, nv) of ``result.q`` (``meta["joint_layout"]``; q if nq = nv)."""
    from .joints import angles_from_layout

    layout = result.meta.get("joint_layout")
    if result.q.shape[1] == result.v.shape[1] or not isinstance(layout, list):
        return np.asarray(result.q)
    return angles_from_layout(layout, result.q)


def limit_findings(result: Result) -> LimitFindings:
    """Position / speed / effort excess and the share of steps at a limit (per joint)."""
    lim = _limits(result)
    n = max(len(result), 1)
    out: LimitFindings = {"names": list(lim.names) if lim is not None else []}
    activity = getattr(result, "limit_activity", None)
    effort_steps = np.zeros(result.v.shape[1], dtype=bool)
    if activity is not None and np.size(activity):
        effort_steps = (np.asarray(activity, dtype=np.int64) & EFFORT) != 0
        out["effort_share"] = float(np.mean(effort_steps.any(axis=1)))
        held = (np.asarray(activity, dtype=np.int64) & (POSITION | VELOCITY)) != 0
        out["held_share"] = float(np.mean(held.any(axis=1)))
        out["held_joints"] = np.flatnonzero(held.any(axis=0)).tolist()
    voltage = np.asarray(result.voltage)
    vmax = result.meta.get("max_voltage")
    if vmax is not None and np.isfinite(voltage).any():
        at = np.abs(voltage) >= np.asarray(vmax, dtype=float) * (1 - 1e-12)
        out["voltage_share"] = float(np.mean(at.any(axis=1)))
    if lim is None or len(result) == 0:
        return out
    theta = angles_of(result)
    over = np.maximum(theta - lim.upper, lim.lower - theta)  # > 0 beyond a limit
    out["position_excess"] = np.nan_to_num(np.max(over, axis=0), nan=0.0, neginf=0.0)
    out["position_share"] = float(np.sum((over > POSITION_SLACK).any(axis=1)) / n)
    speed = np.abs(np.asarray(result.v))
    out["speed_ratio"] = np.max(speed / lim.velocity, axis=0) if len(result) else np.zeros(0)
    out["peak_speed"] = float(np.max(speed)) if speed.size else 0.0
    torque = np.abs(np.asarray(result.torque))
    out["effort_ratio"] = (
        np.nan_to_num(np.max(torque / lim.effort, axis=0), nan=0.0) if len(result) else np.zeros(0)
    )
    out["limits"] = lim
    return out


def verdict(result: Result) -> Verdict:
    """The status of a run and why (module docstring)."""
    tracked, parts = tracking(result)
    found = limit_findings(result)
    details: VerdictDetails = {"tracking": parts, "limits": found}
    stopped = result.meta.get("stopped")
    lim = found.get("limits")
    speed_ratio = found.get("speed_ratio", np.zeros(0))
    peak_speed = float(np.max(np.abs(result.v))) if np.size(result.v) else 0.0
    kappa = float(result.meta.get("max_condition") or 0.0)
    kappa_t = result.meta.get("max_condition_time")
    summary = _summary(parts)
    if isinstance(stopped, dict):
        if stopped.get("reason") == "controller":
            status = "singular" if "Singular" in str(stopped.get("error")) else "diverged"
            msg = f"the controller stopped at t = {stopped.get('time', float('nan')):.4g} s: "
            return Verdict(status, msg + str(stopped.get("message", "")), False, details)
        cause = divergence_cause(result, kappa, kappa_t)
        msg = f"diverged at t = {stopped.get('time', float('nan')):.4g} s; likely cause: {cause}"
        return Verdict("diverged", msg, False, details)
    if not tracked and _blew_up(result, parts, lim, peak_speed):
        cause = divergence_cause(result, kappa, kappa_t)
        msg = f"diverged ({summary}, peak |q̇| {peak_speed:.3g} rad/s); likely cause: {cause}"
        return Verdict("diverged", msg, False, details)
    problem = _limit_problem(found, speed_ratio)
    if problem is not None and problem[0] in ("limit violated", "overspeed"):
        status, text = problem
        how = "tracked" if tracked else "did not track"
        return Verdict(status, f"{text} ({how}: {summary})", tracked, details)
    if not tracked and kappa >= SINGULAR_CONDITION:
        msg = f"did not track ({summary}) near a singularity: condition number of J up to "
        return Verdict("singular", msg + f"{kappa:.3g} at t = {kappa_t:.4g} s", False, details)
    if problem is not None:
        status, text = problem
        return Verdict(
            status,
            f"{text} ({'tracked' if tracked else 'did not track'}: {summary})",
            tracked,
            details,
        )
    if not tracked:
        return Verdict("not converged", f"did not track: {summary}", False, details)
    return Verdict("ok", f"tracked: {summary}", True, details)


def _summary(parts: dict[str, TrackingPart]) -> str:
    unit = {"position": "m", "orientation": "rad"}
    return "; ".join(
        f"{name} final {p['final']:.3g} {unit[name]} (tol {p['final_tolerance']:.3g}), "
        f"RMS {p['rms']:.3g} (tol {p['rms_tolerance']:.3g})"
        for name, p in parts.items()
    )


def _blew_up(
    result: Result, parts: dict[str, TrackingPart], lim: JointLimits | None, peak_speed: float
) -> bool:
    speeds = np.max(np.abs(result.v), axis=0) if len(result) else np.zeros(0)
    limit = np.full(speeds.shape, DIVERGE_SPEED_DEFAULT)
    if lim is not None:
        limit = np.maximum(
            np.where(np.isfinite(lim.velocity), DIVERGE_SPEED * lim.velocity, 0), limit
        )
    if (speeds > limit).any():
        return True
    for p in parts.values():
        base = max(p["scale"], p["final_tolerance"])
        if p["peak"] > DIVERGE_ERROR * base:
            return True
    return False


def _limit_problem(found: LimitFindings, speed_ratio: np.ndarray) -> tuple[str, str] | None:
    names = found.get("names") or []

    def joint(i: int) -> str:
        return names[i] if i < len(names) else f"joint {i}"

    excess = found.get("position_excess")
    if excess is not None and (excess > POSITION_SLACK).any():
        i = int(np.argmax(excess))
        return "limit violated", (
            f"{joint(i)} went {excess[i]:.3g} beyond its position limit "
            f"({100 * found['position_share']:.3g} % of the run)"
        )
    effort = found.get("effort_ratio")
    if effort is not None and np.size(effort) and (effort > 1.0 + 1e-9).any():
        i = int(np.argmax(effort))
        return "limit violated", f"{joint(i)} torque reached {effort[i]:.3g} × its effort limit"
    if np.size(speed_ratio) and (speed_ratio > 1.0 + SPEED_SLACK).any():
        i = int(np.argmax(speed_ratio))
        return "overspeed", f"{joint(i)} reached {speed_ratio[i]:.3g} × its velocity limit"
    share = max(found.get("effort_share", 0.0), found.get("voltage_share", 0.0))
    if share >= SATURATION_SHARE:
        return "saturated", f"at the effort or voltage limit for {100 * share:.3g} % of the run"
    held = found.get("held_share", 0.0)
    if held >= SATURATION_SHARE:
        which = ", ".join(joint(i) for i in found.get("held_joints", []))
        return "limited", (
            f"the controller held {which} at a speed or position limit for "
            f"{100 * held:.3g} % of the run"
        )
    return None


def divergence_cause(result: Result, kappa: float, kappa_t: object) -> str:
    """The likely cause of a blow-up, from what the run saw (module docstring)."""
    if kappa >= SINGULAR_CONDITION:
        where = f" at t = {kappa_t:.4g} s" if isinstance(kappa_t, (int, float)) else ""
        return (
            f"a near-singular Jacobian (condition number up to {kappa:.3g}{where}; J⁺/J⁻¹ "
            f"amplify the task error by 1/σ_min there): use mapping 'dls' or 'transpose', "
            f"or keep the path away from the singularity"
        )
    if _period_two(np.asarray(result.v)):
        dt = result.meta.get("dt", float("nan"))
        return (
            f"the sampling period: the joint speed changes sign every control period (dt = "
            f"{dt:g} s is too long for the gains): use a smaller dt or lower kd"
        )
    return (
        "the gains: the error grew with a well-conditioned J and no sampling oscillation; "
        "lower kp/kd (taskspace.gains.suggest)"
    )


def _period_two(v: np.ndarray, window: int = 20) -> bool:
    """Whether the fastest joint's speed alternates sign in the samples before its peak."""
    if v.shape[0] < 4 or not np.isfinite(v).any():
        return False
    finite = np.where(np.isfinite(v), v, 0.0)
    k, j = np.unravel_index(int(np.argmax(np.abs(finite))), v.shape)
    seg = finite[max(0, k - window) : k + 1, j]
    if seg.size < 4:
        return False
    flips = np.sign(seg[1:]) * np.sign(seg[:-1]) < 0
    return bool(np.mean(flips) > 0.7)


__all__ = [
    "DIVERGE_ERROR",
    "DIVERGE_SPEED",
    "FINAL_SHARE",
    "ORIENTATION_TOLERANCE",
    "POSITION_SLACK",
    "POSITION_TOLERANCE",
    "RMS_SHARE",
    "SATURATION_SHARE",
    "SINGULAR_CONDITION",
    "SPEED_SLACK",
    "STATUSES",
    "LimitFindings",
    "TrackingPart",
    "Verdict",
    "VerdictDetails",
    "divergence_cause",
    "tracking",
    "verdict",
]
