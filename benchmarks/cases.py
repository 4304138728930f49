"""The closed-loop benchmark cases, and how taskspace runs them.

Each :class:`Case` fixes everything a loop needs (plant, model arm, trajectory, start,
PID gains, joint damping, control period and substeps), so that the taskspace run
(:func:`taskspace_run`), the lean hand-written loop (``lean.py``) and the C++ floor
(``floor.py``) do the same work:

* ``two_link``: the paper's two-link arm, ideal torque drive, the paper's path, PID of
  ``ts.gains.suggest`` (Jᵀ), 1 kHz control and physics;
* ``panda``: Panda (example-robot-data), position task, a 10 cm circle, PID of
  ``gains.suggest``, 2 N·m·s/rad of controller joint damping for the self-motion, the
  URDF's joint damping in the plant, 1 kHz physics;
* ``ur5_pose``: UR5, the 6-D pose task (orientation held along a 10 cm circle), PID of
  ``gains.suggest`` per row, 1 kHz physics;
* ``pmdc``: the PMDC paper case, the two-link arm on the paper's motors, PID (2000,
  10000, 100), voltages through the nominal motor model (clipped at ±max_voltage, with
  the PID's conditional anti-windup), ``default_substeps`` (10 kHz physics);
* ``panda_osc``: the Panda position task of ``panda`` through the operational-space
  mapping (``mapping="osc"``: ``τ = Jᵀ Λ (ẍ_d + PID − J̇ q̇) + C q̇ + D_urdf q̇ + g``, the
  controller's joint damping on the self-motion only), PID of ``gains.suggest(arm,
  "osc")``, 1 kHz physics.

Every case runs with ``limits=False``: a hand-written loop has no joint-limit shaping;
``run.py`` also times the default (``limits=True``) Python loop on its own row.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

import taskspace as ts
from taskspace.simulate import default_substeps
from taskspace.trajectories import paper_two_link

HOME = {
    "ur5": np.array([0.0, -1.2, 1.5, -1.9, -1.5708, 0.0]),
    "panda": np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
}
"""Well-conditioned start poses (the neutral poses of these arms are singular)."""


class Case(NamedTuple):
    """One closed loop: ``mapping`` of the task PID + g(q) - D q̇ on ``plant`` along ``traj``."""

    name: str
    label: str
    plant: ts.Plant
    arm: ts.Arm  # the controller's model arm
    traj: ts.Trajectory
    q0: np.ndarray
    kp: np.ndarray  # (task_dim,)
    ki: np.ndarray
    kd: np.ndarray
    damping: np.ndarray  # controller joint damping D (nv,) [N·m·s/rad]
    dt: float
    substeps: int
    goal: float  # × real time
    mapping: str = "transpose"  # "transpose" (Jᵀ) or "osc"

    @property
    def pose(self) -> bool:
        """Are the last three task rows an orientation (rotation vector)?"""
        return bool(self.arm.rows.angular.size == 3)


def _rows(value: object, m: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (m,)).copy()


def _suggested(
    name: str,
    label: str,
    arm: ts.Arm,
    traj: ts.Trajectory,
    q0: np.ndarray,
    damping: float,
    goal: float,
    mapping: str = "transpose",
) -> Case:
    pid = ts.gains.suggest(arm, mapping)
    m = arm.task_dim
    return Case(
        name,
        label,
        ts.Plant(arm),
        arm,
        traj,
        q0,
        _rows(pid.kp, m),
        _rows(pid.ki, m),
        _rows(pid.kd, m),
        np.full(arm.nv, damping),
        1e-3,
        1,
        goal,
        mapping,
    )


def _circle_about(arm: ts.Arm, q0: np.ndarray) -> ts.trajectories.Circle:
    """A 10 cm circle in the world xy plane through x(q0) (orientation held for a pose)."""
    x0 = arm.task_position(q0)
    center = x0.copy()
    center[0] -= 0.1
    return ts.trajectories.Circle(center=center, radius=0.1, period=2.0, plane="xy")


def cases() -> list[Case]:
    """The benchmark cases (goals: 150×, 80×, none stated for the pose task, 60×, 80×).

    The OSC case takes the Panda's 80× goal: the issue states goals per arm, not per
    mapping.
    """
    two = ts.Arm.two_link()
    q_two = paper_two_link().start_q()
    panda = ts.Arm.from_example("panda")
    ur5 = ts.Arm.from_example("ur5", task="pose")
    out = [
        _suggested("two_link", "two-link, 1 kHz", two, paper_two_link(), q_two, 0.0, 150.0),
        _suggested(
            "panda",
            "Panda position, 1 kHz",
            panda,
            _circle_about(panda, HOME["panda"]),
            HOME["panda"].copy(),
            2.0,
            80.0,
        ),
        _suggested(
            "ur5_pose",
            "UR5 6-D pose, 1 kHz",
            ur5,
            _circle_about(ur5, HOME["ur5"]),
            HOME["ur5"].copy(),
            0.0,
            float("nan"),
        ),
    ]
    plant = ts.Plant(two, [ts.DCMotor.paper_default()] * two.nv)
    out.append(
        Case(
            "pmdc",
            "PMDC paper case",
            plant,
            two,
            paper_two_link(),
            q_two,
            _rows(2000.0, 2),
            _rows(10000.0, 2),
            _rows(100.0, 2),
            np.zeros(2),
            1e-3,
            default_substeps(plant, 1e-3),
            60.0,
        )
    )
    out.append(
        _suggested(
            "panda_osc",
            "Panda OSC position, 1 kHz",
            panda,
            _circle_about(panda, HOME["panda"]),
            HOME["panda"].copy(),
            2.0,
            80.0,
            "osc",
        )
    )
    return out


def case_named(name: str) -> Case:
    """The case of :func:`cases` called ``name`` (e.g. ``"panda_osc"``)."""
    for case in cases():
        if case.name == name:
            return case
    raise KeyError(f"no benchmark case {name!r}")


def controller(case: Case, limits: bool = False) -> ts.TaskSpaceController:
    """The case's ``TaskSpaceController`` (its mapping, g(q), joint damping; limits off)."""
    pid = ts.PID(case.kp.copy(), case.ki.copy(), case.kd.copy(), anti_windup="conditional")
    return ts.TaskSpaceController(
        case.arm, pid, case.mapping, joint_damping=case.damping.copy(), limits=limits
    )


def taskspace_run(case: Case, duration: float, limits: bool = False, **kwargs: object) -> ts.Result:
    """The case through ``ts.simulate`` (``kwargs`` e.g. ``loop="compiled"``)."""
    return ts.simulate(
        case.plant,
        controller(case, limits),
        case.traj,
        duration,
        case.dt,
        q0=case.q0,
        substeps=case.substeps,
        **kwargs,  # type: ignore[arg-type]
    )
