"""A redundant Panda (3×7 position Jacobian): J⁻¹ is refused, J⁺, DLS and Jᵀ track a line."""

from __future__ import annotations

import argparse
import os

import numpy as np

import taskspace as ts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="a short run (for tests)")
    args = parser.parse_args()
    quick = args.quick or os.environ.get("TASKSPACE_QUICK") == "1"

    arm = ts.Arm.from_example("panda", task="position")  # J is 3×7: 4 joints of self-motion
    q0 = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.785])  # start [rad]
    x0 = arm.task_position(q0)
    print(f"task Jacobian {arm.jacobian(q0).shape}, start x0 = {np.round(x0, 3)} m")
    try:
        ts.TaskSpaceController(arm, ts.PID(100.0, 0.0, 10.0), mapping="inverse").step(
            ts.Measurement(0.0, q0, np.zeros(7), x0), ts.trajectories.Fixed(x0).sample(0.0), 1e-3
        )
    except ts.MappingError as err:
        print(f"J⁻¹: {err}")

    duration = 1.0 if quick else 3.0  # [s]
    end = x0 + np.array([0.0, 0.15, -0.1])  # [m]
    line = ts.trajectories.Line(x0, end, duration=0.8 * duration)  # [s]
    for mapping in ("pinv", "dls", "transpose"):
        # Units: KP [N/m] with Jᵀ, [N·m/rad] with J⁺ / DLS (and KI, KD likewise per s / ·s).
        pid = ts.gains.suggest(arm, mapping, bandwidth=10.0, dt=1e-3)
        # joint damping D [N·m·s/rad]: the task PID cannot see the self-motion, D damps it.
        ctrl = ts.TaskSpaceController(arm, pid, mapping=mapping, joint_damping=2.0)
        res = ts.simulate(ts.Plant(arm), ctrl, line, duration=duration, dt=1e-3, q0=q0)
        print(
            f"{mapping:9s}: KP = {float(np.ravel(pid.kp)[0]):8.1f}, peak error "
            f"{res.max_error() * 1e3:6.2f} mm, final {res.error_norm[-1] * 1e3:6.3f} mm, "
            f"final joint speed {np.abs(res.v[-1]).max():.3g} rad/s"
        )


if __name__ == "__main__":
    main()
