"""Default start configuration and desired paths of ``taskspace simulate``, for any arm.

The start is a well-conditioned configuration; the path (a circle, a line or a fixed
target of a given size) starts at the end effector and heads towards the base, within the
directions the arm can move at the start.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError, SimulationWarning

if TYPE_CHECKING:
    from ..arm import Arm
    from ..trajectories import Trajectory


def start_configuration(arm: Arm) -> np.ndarray:
    """The start of every entry point: :func:`taskspace.start.start_configuration`."""
    from ..start import start_configuration as choose

    return choose(arm)


def _directions(
    arm: Arm, x0: np.ndarray, kind: str, q0: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Unit task vectors: ``u`` from the start towards the base, ``v`` ⟂ ``u`` (linear rows).

    With ``q0``, both are kept in the directions the arm can move at ``q0`` (the range of
    the linear rows of J): a planar arm with a 3-D position task gets its circle in its
    plane of motion."""
    linear = arm.rows.linear
    if len(linear) < (2 if kind == "circle" else 1):
        raise ParameterError(
            f"--trajectory {kind} needs {2 if kind == 'circle' else 1} linear task rows; the "
            f"task has rows {arm.task_rows.tolist()}"
        )
    p = -x0[linear]
    p = p / np.linalg.norm(p) if np.linalg.norm(p) > 1e-9 else np.eye(len(linear))[0]
    if len(linear) == 3:
        w = np.cross([0.0, 0.0, 1.0], p)
        w = w if np.linalg.norm(w) > 1e-6 else np.cross([1.0, 0.0, 0.0], p)
    elif len(linear) == 2:
        w = np.array([-p[1], p[0]])
    else:
        w = np.zeros(1)
    if q0 is not None:
        p, w = _reachable_directions(arm.jacobian(q0)[linear], p, w, kind == "circle")
    u, v = np.zeros(arm.task_dim), np.zeros(arm.task_dim)
    u[linear], v[linear] = p, w / max(float(np.linalg.norm(w)), 1e-12)
    return u, v


def _reachable_directions(
    J: np.ndarray, p: np.ndarray, w: np.ndarray, circle: bool
) -> tuple[np.ndarray, np.ndarray]:
    """``p``, ``w`` projected onto range(J) when J does not span every linear row."""
    U, S, _ = np.linalg.svd(J)
    R = U[:, : int(np.count_nonzero(S > 1e-6 * S[0]))] if S.size and S[0] > 0 else U[:, :0]
    if R.shape[1] in (0, len(p)):
        return p, w
    pr = R @ (R.T @ p)
    pr = pr / np.linalg.norm(pr) if np.linalg.norm(pr) > 1e-6 else R[:, 0]
    if R.shape[1] == 1:  # a circle cannot be followed: keep the plane, say so
        if not circle:
            return pr, w
        warnings.warn(
            "at the start the end effector can move in only one direction (the linear rows "
            "of J have rank 1), so a circle cannot be followed; try --trajectory line or fixed",
            SimulationWarning,
            stacklevel=4,
        )
        return pr, w - (w @ pr) * pr
    candidates = [R @ (R.T @ w)] + [R[:, k] for k in range(R.shape[1])]
    for c in candidates:
        c = c - (c @ pr) * pr
        if np.linalg.norm(c) > 1e-6:
            return pr, c / np.linalg.norm(c)
    return pr, np.zeros_like(p)


def default_trajectory(
    kind: str, arm: Arm, x0: np.ndarray, size: float, duration: float, q0: np.ndarray | None = None
) -> Trajectory:
    """Circle through the start, line or step of ``size`` [m] towards the base."""
    from ..trajectories import Circle, Fixed, Line

    u, v = _directions(arm, x0, kind, q0)
    if kind == "fixed":
        return Fixed(x0 + size * u)
    if kind == "line":
        return Line(x0, x0 + size * u, duration)
    period = max(duration / 2.0, 1.0)
    return Circle(x0 + size * u, size, period, axes=(-u, v), ramp_time=min(1.0, period / 2))


def _reach(arm: Arm) -> float:
    """Upper bound [m] of the end effector's distance from joint 1: the sum of the link
    lengths ``Σ ‖p_i‖`` of the placements after the first (revolute joints only; inf with
    a prismatic joint)."""
    if any("Prismatic" in arm.model.joints[j].shortname() for j in range(1, arm.model.njoints)):
        return float("inf")
    return float(sum(np.linalg.norm(p.translation) for p in arm.link_placements()[1:]))


def warn_unreachable(arm: Arm, traj: Trajectory, duration: float) -> None:
    """Warn when the desired path leaves the arm's workspace (farther than its reach)."""
    linear = arm.rows.linear
    if linear.size == 0:
        return
    base = arm.link_placements()[0].translation[arm.rows.linear_axes]
    ref = traj.sample_many(np.linspace(0.0, duration, 201))
    distance = float(np.max(np.linalg.norm(np.asarray(ref.x)[:, linear] - base, axis=1)))
    reach = _reach(arm)
    if distance > reach:
        warnings.warn(
            f"the desired path leaves the workspace of {arm.name}: it goes {distance:.3g} m "
            f"from the first joint, the arm reaches at most {reach:.3g} m; the error cannot "
            "go to zero there: use a smaller --size",
            SimulationWarning,
            stacklevel=2,
        )


__all__ = ["default_trajectory", "start_configuration", "warn_unreachable"]
