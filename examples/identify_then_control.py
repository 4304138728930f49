"""Identify, then control: nominal vs offline- vs online-identified models; a 7-DOF calibration."""

from __future__ import annotations

import argparse
import os
from typing import Any

import numpy as np

import taskspace as ts

CAMERA_NOISE = 0.5e-3  # [m] σ of the two-link camera
UPDATE_EVERY = 10  # control periods between two model updates of the online case


class EncoderFeedback(ts.Controller):
    """Run ``ctrl`` with the camera hidden: x is the model's forward kinematics of q.

    The camera still reaches ``online`` (if given), which identifies the link lengths
    recursively and hands the controller its current arm every ``UPDATE_EVERY`` periods
    (``TaskSpaceController.set_arm``): the paper's on-line Jacobian identification.
    """

    def __init__(
        self,
        ctrl: ts.TaskSpaceController,
        online: ts.identify.OnlineLinkLengths | None = None,
        camera_in_loop: bool = False,
    ) -> None:
        self.ctrl, self.online, self.camera_in_loop = ctrl, online, camera_in_loop
        self.nominal = ctrl.arm
        self.k = 0
        self.history: list[tuple[float, np.ndarray]] = []  # (t [s], link lengths [m])

    def reset(self, plant: ts.Plant) -> None:
        self.k = 0
        self.history = []
        if self.online is not None:
            self.online.reset()
            self.ctrl.set_arm(self.nominal)
        self.ctrl.reset(plant)
        self.output = self.ctrl.output

    def step(self, meas: ts.Measurement, ref: Any, dt: float) -> np.ndarray:
        if self.online is not None:
            self.online.update(meas.q, meas.x)
            self.k += 1
            if self.k % UPDATE_EVERY == 0:
                self.ctrl.set_arm(self.online.arm())
                self.history.append((meas.t, self.online.lengths))
        if not self.camera_in_loop:
            meas = meas._replace(x=np.full_like(meas.x, np.nan))  # NaN: use the model FK
        return self.ctrl.step(meas, ref, dt)


def two_link(quick: bool) -> None:
    nominal = ts.Arm.two_link(l1=1.0, l2=0.5)  # what the drawings say [m]
    true_arm = nominal.with_link_errors(length_scale=[1.03, 0.98])  # +3 % / −2 %: 1.03, 0.49 m
    print("two-link arm: true l1 = 1.03 m, l2 = 0.49 m; nominal 1.0 m, 0.5 m")

    # Offline: 20 configurations, camera noise σ = 0.5 mm, least squares on eq. (9).
    rng = np.random.default_rng(0)
    Q = np.array([true_arm.random_configuration(rng) for _ in range(20)])
    X = np.array([true_arm.task_position(q) for q in Q])
    fit = ts.identify.link_lengths(Q, X + rng.normal(0.0, CAMERA_NOISE, X.shape))
    (l1, l2), (s1, s2) = fit.parameters, fit.std_errors
    print(
        f"offline fit from {fit.n_samples} samples: l1 = {l1:.5f} ± {s1:.1e} m, "
        f"l2 = {l2:.5f} ± {s2:.1e} m (condition number {fit.condition_number:.3g})"
    )

    # The paper's motion and gain set 2 with J⁻¹ (KP 2000 N·m/rad, KI 10000 N·m/(rad·s),
    # KD 100 N·m·s/rad), PMDC motors; the camera noise is in every measurement.
    duration = 2.0 if quick else 5.0  # [s]
    traj = ts.trajectories.paper_two_link(l1=1.0, l2=0.5)
    q0 = traj.start_q()
    motors = [ts.DCMotor.paper_default()] * true_arm.nv

    def run(model: ts.Arm, camera_in_loop: bool, online: bool = False) -> ts.Result:
        ctrl = ts.TaskSpaceController(model, ts.PID(kp=2000.0, ki=10000.0, kd=100.0), "inverse")
        rls = (
            ts.identify.OnlineLinkLengths(forgetting=0.999, initial=[1.0, 0.5])  # memory ≈ 1 s
            if online
            else None
        )
        wrapped = EncoderFeedback(ctrl, rls, camera_in_loop)
        sensors = ts.Sensors(camera_noise=CAMERA_NOISE, seed=1)
        res = ts.simulate(
            ts.Plant(true_arm, motors), wrapped, traj, duration, 1e-3, q0, sensors=sensors
        )
        if rls is not None and not camera_in_loop:
            truth = np.array([1.03, 0.49])
            errors = ", ".join(
                f"{t + 1e-3:g} s: {1e3 * np.abs(lengths - truth).max():.3f}"
                for t, lengths in wrapped.history
                if any(abs(t + 1e-3 - s) < 5e-4 for s in (0.01, 0.05, 0.1, 1.0, 5.0))
            )
            print(f"online RLS, largest link-length error [mm] at {errors}")
        return res

    models = [("nominal", nominal, False), ("offline fit", fit.arm, False)]
    models.append(("online RLS", nominal, True))
    rows = []
    for label, model, online in models:
        row = [label]
        for camera_in_loop in (False, True):
            res = run(model, camera_in_loop, online)
            late = res.t >= 1.0  # after the first second (the start offset has gone)
            row += [res.rms_error(), float(res.error_norm[late].max()), res.error_norm[-1]]
        rows.append(row)
    print(f"\ntracking error of the true tip [mm], J⁻¹ with gain set 2, {duration:g} s:")
    print("| model | encoders: RMS | peak t≥1 s | final | camera: RMS | peak t≥1 s | final |")
    print("| --- | --: | --: | --: | --: | --: | --: |")
    for label, *vals in rows:
        print(f"| {label} | " + " | ".join(f"{1e3 * v:.2f}" for v in vals) + " |")


def seven_dof(quick: bool) -> None:
    nominal = ts.Arm.from_example("panda", task="position")
    # the manufactured arm: every joint placement off by ~1 mm and ~0.1°
    true_arm = nominal.with_link_errors(std=(1e-3, np.deg2rad(0.1)), seed=3)
    noise = 0.05e-3  # [m] σ of the camera
    rng = np.random.default_rng(7)
    draws = 2 if quick else 5  # noise draws averaged per design
    print(f"\n7-DOF Panda, placements off by 1 mm / 0.1°, camera σ = {1e3 * noise:g} mm:")

    held_out = np.array([true_arm.random_configuration(rng) for _ in range(200)])
    x_true = np.array([true_arm.task_position(q) for q in held_out])

    def held_out_rms(arm: ts.Arm) -> float:
        x = np.array([arm.task_position(q) for q in held_out])
        return float(np.sqrt(np.mean(np.sum((x - x_true) ** 2, axis=1))))

    print(f"  held-out RMS, nominal model: {1e3 * held_out_rms(nominal):.3f} mm")
    for n_poses in (15, 50):
        designs = {
            "random poses": np.array([nominal.random_configuration(rng) for _ in range(n_poses)]),
            "select_poses": ts.identify.select_poses(nominal, n_poses, candidates=1000, seed=1),
        }
        for label, Q in designs.items():
            X = np.array([true_arm.task_position(q) for q in Q])
            fits = [
                ts.identify.kinematics(nominal, Q, X + rng.normal(0.0, noise, X.shape))
                for _ in range(draws)
            ]
            after = np.mean([held_out_rms(fit.arm) for fit in fits])
            fit = fits[0]
            print(
                f"  {n_poses:3d} {label}: rank {fit.rank} of {len(fit.names)}, observability "
                f"index {fit.observability_index:.3g}, condition number "
                f"{fit.condition_number:.3g}, held-out RMS {1e3 * after:.3f} mm "
                f"(mean of {draws} noise draws)"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="shorter runs (for tests)")
    args = parser.parse_args()
    quick = args.quick or os.environ.get("TASKSPACE_QUICK") == "1"
    two_link(quick)
    seven_dof(quick)


if __name__ == "__main__":
    main()
