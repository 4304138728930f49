"""Step cost and jitter of a 1 kHz control loop of your own (the docs' "real robot" loop).

Two measurements on the UR5 (position task, Jᵀ, gains from ``ts.gains.suggest``):

1. **step cost**: ``ctrl.step(meas, ref, dt)`` alone, and the whole loop body (robot
   read and write through :class:`~taskspace.plants.SimulatedRobot` in lock-step, the
   watchdog, :class:`~taskspace.Recorder`), per call [µs];
2. **jitter**: the same loop paced at 1 kHz on the wall clock (``time.sleep`` until the
   next deadline; the lock-step robot thread steps the physics while the loop sleeps).
   Printed: the p99 lateness of the loop starts against their deadlines, and the period
   jitter ``|t_start,k+1 − t_start,k − dt|`` (p50 / p99 / max). (A busy-wait for the
   last few hundred µs would hold the GIL and starve the robot thread: a real driver
   runs in another process or on the robot.)

On a shared or loaded machine the jitter is the operating system's, not the library's:
compare the p99 with the step cost. Run: ``python benchmarks/own_loop.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import taskspace as ts
from taskspace.plants import SimulatedRobot

Q0 = np.array([0.0, -1.2, 1.5, -1.8, -1.57, 0.0])


def setup() -> tuple[ts.Arm, ts.TaskSpaceController, ts.trajectories.Circle]:
    arm = ts.Arm.from_example("ur5", ee="tool0")
    x0 = arm.task_position(Q0)
    traj = ts.trajectories.Circle(center=x0, radius=0.05, period=2.0, plane="xy")
    return arm, ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose", dt=1e-3)), traj


def step_cost(n: int) -> tuple[float, float]:
    """Median µs per ``ctrl.step`` and per lock-step loop body."""
    arm, ctrl, traj = setup()
    dt = 1e-3
    ctrl.reset(output="torque")
    refs = ts.ReferenceStream(traj, dt, n + 1)
    meas = ts.Measurement(0.0, Q0, np.zeros(6), arm.task_position(Q0))
    times = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        ctrl.step(meas, refs[k], dt)
        times[k] = time.perf_counter() - t0
    step = float(np.median(times)) * 1e6
    dog = ts.Watchdog(ctrl, 2e-3)
    dog.reset(output="torque")
    rec = ts.Recorder(arm, dt)
    refs = ts.ReferenceStream(traj, dt, n + 1)
    with SimulatedRobot(ts.Plant(arm), dt, Q0) as robot:
        for k in range(n):
            t0 = time.perf_counter()
            meas = robot.read()
            u = dog.step(meas, refs[k], dt)
            rec.record(meas, refs[k], u)
            robot.write(u)
            times[k] = time.perf_counter() - t0
    return step, float(np.median(times)) * 1e6


def jitter(n: int, dt: float = 1e-3) -> np.ndarray:
    """Lateness [µs] of each loop start against its 1 kHz deadline."""
    arm, ctrl, traj = setup()
    ctrl.reset(output="torque")
    refs = ts.ReferenceStream(traj, dt, n + 1)
    late = np.empty(n)
    with SimulatedRobot(ts.Plant(arm), dt, Q0) as robot:
        start = time.perf_counter() + dt
        for k in range(n):
            deadline = start + k * dt
            gap = deadline - time.perf_counter()
            if gap > 0:
                time.sleep(gap)
            late[k] = (time.perf_counter() - deadline) * 1e6
            robot.write(ctrl.step(robot.read(), refs[k], dt))
    return late


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="200 samples instead of 5000")
    n = 200 if parser.parse_args().quick else 5000
    step, body = step_cost(n)
    late = jitter(n)
    period = np.abs(np.diff(late))  # |actual period − dt| [µs]
    p50, p99, worst = np.percentile(period, 50), np.percentile(period, 99), period.max()
    print(f"{'measure':<34} {'value':>10}")
    print(f"{'ctrl.step UR5 transpose [µs]':<34} {step:>10.1f}")
    print(f"{'loop body, lock-step [µs]':<34} {body:>10.1f}")
    print(f"{'1 kHz lateness p99 [µs]':<34} {np.percentile(late, 99):>10.1f}")
    print(f"{'1 kHz period jitter p50 [µs]':<34} {p50:>10.1f}")
    print(f"{'1 kHz period jitter p99 [µs]':<34} {p99:>10.1f}")
    print(f"{'1 kHz period jitter max [µs]':<34} {worst:>10.1f}")
    print(f"{'load average (1 min)':<34} {os.getloadavg()[0]:>10.2f}")


if __name__ == "__main__":
    main()
