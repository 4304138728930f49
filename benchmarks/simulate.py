"""Real-time factor of ts.simulate next to a plain hand-written Pinocchio loop.

Two cases, each run by the library and by a hand-written loop doing the same work in the
same process (same control law, same physics scheme, same logged series):

* the paper's two-link arm on PMDC motors: 1 kHz control, 10 kHz physics;
* the same arm on an ideal torque drive: 1 kHz control and physics (TaskSpaceController
  line: the reference closed loop);
* Panda (example-robot-data), ideal torque drive: 1 kHz control and physics.

The control law is the paper's eq. (22) with gravity compensation, PD only:
τ = Jᵀ(Kp e + Kd ė) + g(q) - D q̇, turned into voltages v = R i* + Kb N q̇ on motors.
The library is also timed with ts.TaskSpaceController (PID, no hand-written twin).

Real-time factor = simulated seconds per wall-clock second (best of ``--repeat``;
library and hand-written runs interleaved); ``--clock cpu`` divides by the thread's CPU
time instead, which other processes on a busy machine disturb much less.
Goals: paper case >= 60x, Panda >= 80x, library time <= 1.5x the hand-written loop's,
two-link torque-driven TaskSpaceController >= 150x.

    python benchmarks/simulate.py [--duration 2] [--repeat 5] [--clock wall|cpu]
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from typing import cast

import numpy as np
import pinocchio as pin

import taskspace as ts
from taskspace.trajectories import paper_two_link, paper_two_link_start_q

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class LeanPD(ts.Controller):
    """τ = Jᵀ(Kp e + Kd ė) + g(q) - D q̇ (as voltages on a motor plant), e = x_d - meas.x."""

    def __init__(self, arm: ts.Arm, kp: float, kd: float, damping: float = 0.0) -> None:
        self.arm, self.kp, self.kd, self.damping = arm, kp, kd, damping

    def reset(self, plant: ts.Plant) -> None:
        self.output = plant.input_name
        self.model, self.data = self.arm.model, self.arm.model.createData()
        self.rows, self.ee = slice(0, self.arm.task_dim), self.arm.ee_id
        self.volts = _voltage_gains(plant.motor_arrays)

    def step(self, meas: ts.Measurement, ref: ts.Reference, dt: float) -> np.ndarray:
        model, data, q, v = self.model, self.data, meas.q, meas.v
        J = pin.computeFrameJacobian(model, data, q, self.ee, LWA)[self.rows]
        tau = (self.kp * (ref.x - meas.x) + self.kd * (ref.xd - J @ v)) @ J
        tau += pin.computeGeneralizedGravity(model, data, q)
        if self.damping:
            tau -= self.damping * v
        if self.volts is None:
            return tau
        return self.volts[0] * tau + self.volts[1] * v


def _voltage_gains(m: ts.motor.MotorArrays | None) -> tuple[np.ndarray, np.ndarray] | None:
    """``(a, b)`` with the steady-state motor voltage ``u = a τ + b q̇``.

    ``u = R (τ + N² Bm q̇) / (N Km) + Kb N q̇`` (the controller's nominal conversion).
    """
    if m is None:
        return None
    a = m.resistance / m.torque_gain
    return a, a * m.reflected_friction + m.back_emf_gain


def hand_written(
    plant: ts.Plant,
    traj: ts.Trajectory,
    q0: np.ndarray,
    duration: float,
    dt: float,
    substeps: int,
    kp: float,
    kd: float,
    damping: float,
) -> dict[str, np.ndarray]:
    """The same closed loop, written out with Pinocchio and numpy only.

    What a careful user writes by hand: constants computed once, one frame-Jacobian call
    per control step (it also updates the end-effector placement), the Jacobians kept and
    ``det J``, ``sqrt(det(J Jᵀ))`` computed for all samples after the loop. The physics is
    the library's scheme (midpoint, exact in the armature current) written per joint, with
    plain numpy expressions.
    """
    arm = plant.arm
    model, data = arm.model, arm.model.createData()
    ee, rows, nv, m_task = arm.ee_id, slice(0, arm.task_dim), arm.nv, arm.task_dim
    n = round(duration / dt)
    h = dt / substeps
    hh = 0.5 * h
    m = plant.motor_arrays
    volts = _voltage_gains(m)
    Q, V, I, U = (np.zeros((n + 1, nv)) for _ in range(4))
    X, XD = np.zeros((n + 1, m_task)), np.zeros((n + 1, m_task))
    JS = np.zeros((n + 1, m_task, nv))
    q, v, i = q0.copy(), np.zeros(nv), np.zeros(nv)
    if m is not None:
        lam_h = h * m.resistance / m.inductance
        E, F = np.exp(-lam_h), -np.expm1(-lam_h) / lam_h
        tau_i = m.torque_gain * F
        tau_v = -(m.torque_gain * (1 - F) * m.back_emf_gain / m.resistance + m.reflected_friction)
        tau_u = m.torque_gain * (1 - F) / m.resistance
        i_u = (1 - E) / m.resistance  # i⁺ = E i + i_u u - i_v q̇_m
        i_v = i_u * m.back_emf_gain
        vmax = m.max_voltage
        a_prev = pin.aba(model, data, q, v, m.torque_gain * i)
    else:
        a_prev = pin.aba(model, data, q, v, np.zeros(nv))
    for k in range(n + 1):
        t = k * dt
        # measure and control (the paper's law, PD + gravity)
        J = pin.computeFrameJacobian(model, data, q, ee, LWA)[rows]
        x = data.oMf[ee].translation[rows]
        ref = traj.sample(t)
        tau = (kp * (ref.x - x) + kd * (ref.xd - J @ v)) @ J
        tau += pin.computeGeneralizedGravity(model, data, q)
        if damping:
            tau -= damping * v
        if volts is not None:
            u = np.clip(volts[0] * tau + volts[1] * v, -vmax, vmax)
        else:
            u = tau
        Q[k], V[k], I[k], X[k], XD[k], U[k], JS[k] = q, v, i, x, ref.x, u, J
        if k == n:
            break
        # physics: the same midpoint scheme, exact in the armature current
        for _ in range(substeps):
            qm = q + hh * v
            vm = v + hh * a_prev
            if m is not None:
                tau_m = tau_i * i + tau_v * vm + tau_u * u
                i = E * i + i_u * u - i_v * vm
            else:
                tau_m = u
            a = pin.aba(model, data, qm, vm, tau_m)
            v_new = v + h * a
            q = q + hh * (v + v_new)
            v, a_prev = v_new, a
        if not np.isfinite(q).all():
            raise RuntimeError("hand-written loop diverged")
    DET = np.linalg.det(JS) if m_task == nv else np.full(n + 1, math.nan)
    MAN = np.sqrt(np.maximum(np.linalg.det(JS @ JS.transpose(0, 2, 1)), 0.0))
    return {"q": Q, "v": V, "i": I, "x": X, "x_des": XD, "u": U, "det": DET, "manip": MAN}


CLOCK: Callable[[], float] = time.perf_counter
"""The clock ``best_of`` reads: wall time, or this thread's CPU time (``--clock cpu``)."""


def best_of(repeat: int, *fns: Callable[[], object]) -> list[tuple[float, object]]:
    """Best time of each function, runs interleaved so load changes hit all alike."""
    best = [math.inf] * len(fns)
    outs: list[object] = [None] * len(fns)
    for _ in range(repeat):
        for j, fn in enumerate(fns):
            t0 = CLOCK()
            outs[j] = fn()
            best[j] = min(best[j], CLOCK() - t0)
    return list(zip(best, outs, strict=True))


def run_case(
    name: str,
    plant: ts.Plant,
    traj: ts.Trajectory,
    q0: np.ndarray,
    duration: float,
    substeps: int,
    gains: tuple[float, float, float],
    repeat: int,
    goal: float | None,
    extra: ts.Controller | None = None,
    extra_goal: float | None = None,
) -> None:
    kp, kd, damping = gains
    arm = plant.arm
    (lib_time, res), (hand_time, hand) = best_of(
        repeat,
        lambda: ts.simulate(
            plant, LeanPD(arm, kp, kd, damping), traj, duration, q0=q0, substeps=substeps
        ),
        lambda: hand_written(plant, traj, q0, duration, 1e-3, substeps, kp, kd, damping),
    )
    assert isinstance(res, ts.Result) and isinstance(hand, dict)
    gap = float(np.max(np.abs(res.q - hand["q"])))
    ratio = lib_time / hand_time
    substep_us = 1e-3 / substeps * 1e6
    print(f"\n{name}: {duration:g} s simulated, 1 kHz control, {substep_us:.0f} µs physics substep")
    print(f"  library   ts.simulate + LeanPD : {duration / lib_time:7.1f}x real time", end="")
    print("" if goal is None else f"   (goal >= {goal:g}x)")
    print(f"  hand-written Pinocchio loop    : {duration / hand_time:7.1f}x real time")
    print(f"  library / hand-written time    : {ratio:7.2f}        (goal <= 1.5)", end="")
    print(f"   max |Δq| = {gap:.1e} rad")
    if extra is not None:
        ((t_extra, res_extra),) = best_of(
            repeat, lambda: ts.simulate(plant, extra, traj, duration, q0=q0, substeps=substeps)
        )
        print(
            f"  library + TaskSpaceController  : {duration / t_extra:7.1f}x real time   "
            f"(max error {cast(ts.Result, res_extra).max_error():.2e} m)"
            + ("" if extra_goal is None else f"   (goal >= {extra_goal:g}x)")
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument(
        "--clock",
        choices=("wall", "cpu"),
        default="wall",
        help="wall time (default) or this thread's CPU time (steadier on a loaded machine)",
    )
    args = parser.parse_args()
    global CLOCK
    CLOCK = time.thread_time if args.clock == "cpu" else time.perf_counter

    two_link = ts.Arm.two_link()
    plant = ts.Plant(two_link, [ts.DCMotor.paper_default()] * 2)
    paper_pid = ts.TaskSpaceController(two_link, ts.PID(kp=2000, ki=10000, kd=100))
    run_case(
        "paper two-link arm, PMDC motors",
        plant,
        paper_two_link(),
        paper_two_link_start_q(),
        args.duration,
        10,
        (2000.0, 100.0, 0.0),
        args.repeat,
        60.0,
        paper_pid,
    )

    run_case(
        "paper two-link arm, ideal torque drive",
        ts.Plant(two_link),
        paper_two_link(),
        paper_two_link_start_q(),
        args.duration,
        1,
        (2000.0, 100.0, 0.0),
        args.repeat,
        None,
        ts.TaskSpaceController(two_link, ts.PID(kp=2000, ki=10000, kd=100)),
        150.0,
    )

    panda = ts.Arm.from_example("panda", ee="panda_hand")
    q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    x0 = panda.task_position(q0)
    circle = ts.trajectories.Circle(center=x0 - np.array([0.1, 0.0, 0.0]), radius=0.1, period=2.0)
    panda_pid = ts.TaskSpaceController(panda, ts.PID(kp=400, ki=100, kd=40), joint_damping=2.0)
    run_case(
        "Panda, ideal torque drive",
        ts.Plant(panda),
        circle,
        q0,
        args.duration,
        1,
        (400.0, 40.0, 2.0),
        args.repeat,
        80.0,
        panda_pid,
    )


if __name__ == "__main__":
    main()
