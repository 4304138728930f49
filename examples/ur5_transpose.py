"""A UR5 (any URDF arm) tracks a circle with the transposed Jacobian, despite link errors."""

from __future__ import annotations

import argparse
import os

import numpy as np

import taskspace as ts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="a 1 s run (for tests)")
    parser.add_argument("--plot", metavar="PNG", help="save a figure of the run there")
    args = parser.parse_args()
    quick = args.quick or os.environ.get("TASKSPACE_QUICK") == "1"

    model = ts.Arm.from_example("ur5", ee="tool0", task="position")  # what the controller knows
    true_arm = model.with_link_errors(std=(0.005, 0.005), seed=1)  # 5 mm / 5 mrad tolerances
    q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.5708, 0.0])  # start [rad], well away from singularities
    x0 = true_arm.task_position(q0)

    # Jᵀ gains are task-space: KP [N/m], KI [N/(m·s)], KD [N·s/m], sized from the arm's
    # task-space inertia for a 10 rad/s loop (taskspace.gains.suggest).
    pid = ts.gains.suggest(model, "transpose", bandwidth=10.0, dt=1e-3)
    print(f"gains: KP = {pid.kp} N/m, KI = {pid.ki} N/(m·s), KD = {pid.kd} N·s/m")
    ctrl = ts.TaskSpaceController(
        model, pid, mapping="transpose", gravity=True, joint_damping=1.0
    )  # D [N·m·s/rad]

    radius = 0.05  # [m]
    circle = ts.trajectories.Circle(
        x0 - [radius, 0.0, 0.0],
        radius,
        period=2.0,  # period [s]
        plane="xy",
        ramp_time=0.5,
    )  # smooth start [s], at rest on it
    duration = 1.0 if quick else 4.0  # [s]
    res = ts.simulate(ts.Plant(true_arm), ctrl, circle, duration=duration, dt=1e-3, q0=q0)
    print(
        f"peak error {res.max_error() * 1e3:.2f} mm, RMS {res.rms_error() * 1e3:.2f} mm, "
        f"final {res.error_norm[-1] * 1e3:.2f} mm over {duration:g} s"
    )
    if args.plot:
        res.plot(args.plot)
        print(f"figure: {args.plot}")


if __name__ == "__main__":
    main()
