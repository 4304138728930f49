"""Pose tasks and redundancy: SO(3) references, a null-space posture, operational space."""

# Makes the figures of docs/guide/pose-tasks.md (PNG files in --out, default
# docs/img/pose-tasks) and prints the numbers quoted there:
# 1. UR5 wrist turn (0.6 rad in 2 s from a tool rotation vector near π): the reference on the
#    SO(3) geodesic with the true ω against the old linear rotation-vector interpolation.
# 2. Panda tracing three circles: joint drift with joint damping alone against a posture task.
# 3. iiwa14 pose step: position and orientation errors with Jᵀ and with operational space.

from __future__ import annotations

import argparse
import os
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

import taskspace as ts

DT = 1e-3  # control period [s]
ZOO = Path("/work/shared/urdf-zoo")


def wrist_turn(out: Path, quick: bool) -> None:
    arm = ts.Arm.from_example("ur5", ee="tool0", task="pose")
    q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.5708, 0.0])
    M0 = arm.frame_placement(q0)
    end = pin.SE3(M0.rotation @ pin.exp3(np.array([0.0, 0.0, 0.6])), M0.translation)
    T = 0.5 if quick else 2.0
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for orientation, style in ((False, "--"), (None, "-")):
        traj = ts.trajectories.MinJerk(M0, end, T, orientation=orientation)
        for mapping in ("dls", "transpose"):
            pid = ts.gains.suggest(arm, mapping, dt=DT)
            ctrl = ts.TaskSpaceController(arm, pid, mapping=mapping)
            res = ts.simulate(ts.Plant(arm), ctrl, traj, duration=T + 0.3, dt=DT, q0=q0)
            err = np.degrees(np.linalg.norm(res.error[:, 3:], axis=1))
            label = f"{mapping}, {'geodesic, true ω' if orientation is None else 'linear θ, dθ/dt'}"
            print(f"UR5 wrist turn, {label}: peak orientation error {err.max():.3f}°")
            ax.semilogy(res.t, np.maximum(err, 1e-4), style, label=label)
    ax.set(xlabel="t [s]", ylabel="orientation error [deg]", title="UR5: 0.6 rad wrist turn")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "ur5_wrist_turn.png", dpi=110)
    plt.close(fig)


def panda_circles(out: Path, quick: bool) -> None:
    arm = ts.Arm.from_example("panda", task="position")
    q0 = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.785])
    x0 = arm.task_position(q0)
    period, ramp = (1.0, 0.5) if quick else (2.0, 1.0)
    axes = [[0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
    center = x0 + np.array([0.0, 0.1, 0.0])
    circle = ts.trajectories.Circle(center, 0.1, period, axes=axes, ramp_time=ramp)
    laps = 1 if quick else 3
    duration = ramp / 2 + laps * period
    pid = ts.gains.suggest(arm, "transpose", dt=DT)
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.5), sharey=True)
    options = {
        "joint damping D = 2": {"joint_damping": 2.0},
        "posture (kp 20, kd 5)": {"nullspace": ts.Posture(q0, kp=20.0, kd=5.0)},
    }
    for ax, (label, kw) in zip(axs, options.items(), strict=True):
        ctrl = ts.TaskSpaceController(arm, pid, mapping="transpose", **kw)  # type: ignore[arg-type]
        res = ts.simulate(ts.Plant(arm), ctrl, circle, duration=duration + DT, dt=DT, q0=q0)
        back = [round((ramp / 2 + k * period) / DT) for k in range(1, laps + 1)]
        drift = np.abs(res.q[back] - q0).max()
        print(
            f"Panda {laps} circles, {label}: joint drift {drift:.4f} rad, "
            f"peak task error {res.max_error() * 1e3:.2f} mm"
        )
        ax.plot(res.t, res.q - q0)
        ax.set(xlabel="t [s]", title=f"{label}\ndrift {drift:.3f} rad")
    axs[0].set_ylabel("q − q0 [rad]")
    fig.tight_layout()
    fig.savefig(out / "panda_drift.png", dpi=110)
    plt.close(fig)


def iiwa_osc(out: Path, quick: bool) -> None:
    urdf = ZOO / "iiwa14_no_collision.urdf"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.UrdfWarning)  # the zoo has no meshes
        arm = (
            ts.Arm.from_urdf(urdf, ee="iiwa_link_ee", task="pose")
            if urdf.exists()
            else ts.Arm.from_example("panda", task="pose")
        )
    q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
    M0 = arm.frame_placement(q0)
    target = pin.SE3(
        M0.rotation @ pin.exp3(np.array([0.05, -0.05, 0.08])),
        M0.translation + np.array([0.02, -0.015, 0.01]),
    )
    duration = 0.3 if quick else 1.0
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.5), sharey=True)
    for ax, mapping in zip(axs, ("transpose", "osc"), strict=True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ts.ControlWarning)
            pid = ts.gains.suggest(arm, mapping, dt=DT)
        ctrl = ts.TaskSpaceController(
            arm, pid, mapping=mapping, nullspace=ts.Posture(q0, kp=5.0, kd=2.0)
        )
        res = ts.simulate(ts.Plant(arm), ctrl, target, duration=duration, dt=DT, q0=q0)
        pos = np.linalg.norm(res.error[:, :3], axis=1)
        ori = np.linalg.norm(res.error[:, 3:], axis=1)
        k = int(0.3 / DT) if not quick else -1
        print(
            f"{arm.name} pose step, {mapping}: error left at t = {res.t[k]:.2f} s: position "
            f"{pos[k] / pos[0]:.3f}, orientation {ori[k] / ori[0]:.3f} (of the initial)"
        )
        ax.plot(res.t, pos / pos[0], label="position")
        ax.plot(res.t, ori / ori[0], label="orientation")
        ax.set(xlabel="t [s]", title=f"{arm.name}, mapping {mapping!r}")
        ax.legend()
    axs[0].set_ylabel("|e(t)| / |e(0)|")
    fig.tight_layout()
    fig.savefig(out / "iiwa_osc.png", dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="short runs (for tests)")
    default_out = Path(__file__).resolve().parent.parent / "docs" / "img" / "pose-tasks"
    parser.add_argument("--out", type=Path, default=default_out, help="figure folder")
    args = parser.parse_args()
    quick = args.quick or os.environ.get("TASKSPACE_QUICK") == "1"
    args.out.mkdir(parents=True, exist_ok=True)
    wrist_turn(args.out, quick)
    panda_circles(args.out, quick)
    iiwa_osc(args.out, quick)
    print(f"figures in {args.out}")


if __name__ == "__main__":
    main()
