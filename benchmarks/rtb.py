"""The ideal-drive closed loops in roboticstoolbox-python, where it is installed.

The robots are read from the same URDF files as taskspace's arms (example-robot-data's,
and the two-link URDF taskspace writes); joints taskspace locks (the Panda's fingers)
are made fixed, and ``package://example-robot-data/`` paths resolved in the text
(roboticstoolbox's own model classes download their files, which fails offline).

:func:`run` is the loop of ``lean.py`` written with ``fkine``/``jacob0``/``gravload``/
``accel``: the same PID, gravity term, joint damping, pre-sampled references and
midpoint scheme; the plant's URDF damping is applied explicitly (``τ - D_p q̇`` at the
substep's start state, without the trapezoidal ``h/2 D_p`` armature roboticstoolbox has
no slot for), so its trajectory is compared, not asserted. Motor-driven cases are not run.
"""

from __future__ import annotations

import functools
import re
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from cases import Case  # type: ignore[import-not-found]

MISSING = "skipped: roboticstoolbox-python is not installed (pip install 'taskspace[bench]')"


def load() -> dict[str, Any] | None:
    """roboticstoolbox ``Robot`` objects by arm name, or None when it is not installed."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import roboticstoolbox  # noqa: F401
    except ImportError:
        return None
    return {}


def supports(case: Case) -> bool:
    """roboticstoolbox runs the ideal-drive Jᵀ cases (no motor model, no OSC loop here)."""
    return case.plant.motor_arrays is None and case.mapping == "transpose"


def why_not(case: Case) -> str:
    """Why :func:`supports` is False for ``case`` (empty when it is True)."""
    if case.plant.motor_arrays is not None:
        return "no motor model in this roboticstoolbox loop"
    if case.mapping != "transpose":
        return f"no {case.mapping!r} loop written for roboticstoolbox (only Jᵀ)"
    return ""


def _robot(robots: dict[str, Any], case: Case) -> Any:
    if case.name in robots:
        return robots[case.name]
    import roboticstoolbox as rtb
    from roboticstoolbox.models.URDF.URDFRobot import URDF_read

    from taskspace.description.examples import example_urdf
    from taskspace.description.two_link import two_link_urdf

    arm = case.arm
    if arm.name == "two_link":
        path, share = Path(tempfile.mkdtemp(prefix="bench_rtb_")) / "two_link.urdf", ""
        path.write_text(two_link_urdf(1.0, 0.5, 2.0, 1.0))
    else:
        path, _, pkg = example_urdf(arm.name)
        share = pkg[0]
    locked = [j for j in _moving_joints(path.read_text()) if j not in arm.joint_names]
    patch = functools.partial(_patch_urdf, locked=locked, share=share)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        links, name, _ = URDF_read(str(path), patch=patch)
    robot = rtb.Robot(links, name=name)
    robot.gravity = arm.model.gravity.linear.copy()
    robots[case.name] = robot
    return robot


def _moving_joints(urdf: str) -> list[str]:
    return re.findall(r'<joint\s+name="([^"]+)"\s+type="(?:revolute|prismatic|continuous)"', urdf)


def _patch_urdf(text: str, locked: list[str], share: str) -> str:
    for name in locked:
        text = re.sub(rf'(<joint\s+name="{re.escape(name)}"\s+type=)"\w+"', r'\1"fixed"', text)
    if share:
        text = text.replace("package://example-robot-data/", f"{share}/example-robot-data/")
    return text


def run(robots: dict[str, Any], case: Case, duration: float) -> dict[str, np.ndarray]:
    """The case's loop in roboticstoolbox; ``q`` and ``u`` per sample."""
    robot = _robot(robots, case)
    arm, dt = case.arm, case.dt
    ee, h = arm.ee, dt / case.substeps
    n = round(duration / dt)
    rows = list(range(6)) if case.pose else list(arm.task_rows)
    d_plant = np.asarray(case.plant.physics.damping, dtype=float)
    XD, XDD = (np.asarray(r) for r in case.traj.sample_many(np.arange(n + 1) * dt)[:2])
    q, v, integral = case.q0.astype(float).copy(), np.zeros(arm.nv), np.zeros(arm.task_dim)
    Q, U = np.zeros((n + 1, arm.nv)), np.zeros((n + 1, arm.nv))
    a_prev = None
    for k in range(n + 1):
        J = robot.jacob0(q, end=ee)[rows]
        T = robot.fkine(q, end=ee)
        if case.pose:
            e = XD[k] - np.concatenate([T.t, pin.log3(T.R)])
            e[3:] = pin.log3(pin.exp3(XD[k, 3:]) @ T.R.T)
        else:
            e = XD[k] - T.t[rows]
        integral += e * dt
        f = case.kp * e + case.ki * integral + case.kd * (XDD[k] - J @ v)
        u = J.T @ f + robot.gravload(q) - case.damping * v
        Q[k], U[k] = q, u
        if k == n:
            break
        if a_prev is None:
            a_prev = robot.accel(q, v, u - d_plant * v)
        for _ in range(case.substeps):
            a_prev = robot.accel(q + 0.5 * h * v, v + 0.5 * h * a_prev, u - d_plant * v)
            v_new = v + h * a_prev
            q, v = q + 0.5 * h * (v + v_new), v_new
    return {"q": Q, "u": U}
