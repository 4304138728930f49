"""A UR5 (any URDF arm) tracks a circle with the transposed Jacobian, despite link errors."""

from __future__ import annotations

import argparse
import os

import numpy as np
import pinocchio as pin

import taskspace as ts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="a 1 s run (for tests)")
    parser.add_argument("--plot", metavar="PNG", help="save a figure of the run there")
    args = parser.parse_args()
    quick = args.quick or os.environ.get("TASKSPACE_QUICK") == "1"

    model = ts.Arm.from_example("ur5", ee="tool0", task="position")  # what the controller knows
    true_arm = model.with_link_errors(std=(0.005, 0.005), seed=1)  # σ 5 mm / 5 mrad per axis
    print("true-arm placement errors (σ = 5 mm, 5 mrad per axis), unknown to the controller:")
    q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.5708, 0.0])  # start [rad], well away from singularities
    print_link_errors(model, true_arm, q0)

    # Jᵀ gains are task-space: KP [N/m], KI [N/(m·s)], KD [N·s/m], sized from the arm's
    # task-space inertia for a 10 rad/s loop (taskspace.gains.suggest).
    pid = ts.gains.suggest(model, "transpose", bandwidth=10.0, dt=1e-3)
    print(f"gains: KP = {pid.kp:.4g} N/m, KI = {pid.ki:.4g} N/(m·s), KD = {pid.kd:.4g} N·s/m")

    radius = 0.05  # [m]
    duration = 1.0 if quick else 4.0  # [s]
    # The camera measures the true tip; the controller's J(q) and g(q) come from `model`.
    for label, arm in (("true arm = model (no errors)", model), ("true arm with errors", true_arm)):
        circle = ts.trajectories.Circle(
            arm.task_position(q0) - [radius, 0.0, 0.0],  # through the start point of the tip
            radius,
            period=2.0,  # period [s]
            plane="xy",
            ramp_time=0.5,
        )  # smooth start [s], at rest on it
        ctrl = ts.TaskSpaceController(
            model, pid, mapping="transpose", gravity=True, joint_damping=1.0
        )  # D [N·m·s/rad]
        res = ts.simulate(ts.Plant(arm), ctrl, circle, duration=duration, dt=1e-3, q0=q0)
        print(
            f"{label:28s}: peak error {res.max_error() * 1e3:.2f} mm, "
            f"RMS {res.rms_error() * 1e3:.2f} mm, final {res.error_norm[-1] * 1e3:.2f} mm "
            f"over {duration:g} s"
        )
    if args.plot:
        res.plot(args.plot)
        print(f"figure: {args.plot}")


def print_link_errors(model: ts.Arm, true_arm: ts.Arm, q: np.ndarray) -> None:
    """Print the placement errors of ``true_arm`` against ``model`` and their effect at q."""
    for name, a, b in zip(
        [*model.joint_names, model.ee],
        model.link_placements(),
        true_arm.link_placements(),
        strict=True,
    ):
        offset = 1e3 * np.linalg.norm(b.translation - a.translation)  # [mm]
        angle = 1e3 * np.linalg.norm(pin.log3(a.rotation.T @ b.rotation))  # [mrad]
        print(f"  placement of {name:20s} off by {offset:5.2f} mm, {angle:5.2f} mrad")
    tip = 1e3 * np.linalg.norm(true_arm.task_position(q) - model.task_position(q))  # [mm]
    print(f"  so at the start the model's forward kinematics misses the true tool0 by {tip:.1f} mm")


if __name__ == "__main__":
    main()
