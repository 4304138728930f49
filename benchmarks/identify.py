"""Identification speed: planar fit, 1e5 samples (goal ≤ 50 ms); 7-DOF fit, 300 poses (≤ 1 s).

Ratios are against raw numpy / Pinocchio doing the unavoidable part in the same run:
``numpy.linalg.lstsq`` on the stacked eq. (9) regressor, and one Pinocchio forward-kinematics
pass over the 300 poses (a Levenberg–Marquardt iteration needs at least one).
``run.py`` and ``scaling.py`` time the cases built here. Run: ``python benchmarks/identify.py``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import pinocchio as pin

import taskspace as ts

PLANAR_GOAL_S, KINEMATICS_GOAL_S = 0.05, 1.0
"""Goals of the identification issue [s]: planar fit of 1e5 samples, 7-DOF fit of 300 poses."""


class Case(NamedTuple):
    """An identification to time: the fit and the raw numpy / Pinocchio floor next to it."""

    fit: Callable[[], object]
    raw: Callable[[], object]


def best_of(fn: Callable[[], object], repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def planar_case(n: int = 100_000, seed: int = 0) -> Case:
    """``link_lengths`` on ``n`` samples of a two-link arm (L = 1.03, 0.49 m, 0.1 mm noise).

    Raw floor: ``numpy.linalg.lstsq`` on the stacked eq. (9) regressor [cos θ; sin θ].
    """
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    th = np.cumsum(q, axis=1)
    L = np.array([1.03, 0.49])
    x = np.column_stack([np.cos(th) @ L, np.sin(th) @ L]) + rng.normal(0, 1e-4, (n, 2))

    def raw() -> None:
        t = np.cumsum(q, axis=1)
        A = np.stack([np.cos(t), np.sin(t)], axis=1).reshape(2 * n, 2)
        np.linalg.lstsq(A, x.reshape(-1), rcond=None)

    return Case(lambda: ts.identify.link_lengths(q, x), raw)


def kinematics_samples(
    arm: ts.Arm, n: int = 300, seed: int = 2
) -> tuple[ts.Arm, np.ndarray, np.ndarray]:
    """A true arm (1 mm, 0.1° errors) and ``n`` random poses with its positions (50 µm noise)."""
    true = arm.with_link_errors(std=(1e-3, np.deg2rad(0.1)), seed=1)
    rng = np.random.default_rng(seed)
    q = np.array([arm.random_configuration(rng) for _ in range(n)])
    x = np.array([true.frame_placement(qk).translation for qk in q])
    return true, q, x + rng.normal(0, 5e-5, x.shape)


def kinematics_case(arm: ts.Arm, n: int = 300) -> Case:
    """``identify.kinematics`` of ``arm`` from ``n`` poses; raw floor: one Pinocchio FK pass."""
    _, q, x = kinematics_samples(arm, n)
    model, data = arm.model, arm.model.createData()

    def fk_pass() -> None:
        for qk in q:
            pin.forwardKinematics(model, data, qk)
            pin.updateFramePlacement(model, data, arm.ee_id)

    return Case(lambda: ts.identify.kinematics(arm, q, x), fk_pass)


def planar() -> None:
    case = planar_case()
    t_fit, t_raw = best_of(case.fit), best_of(case.raw)
    print(
        f"planar link_lengths, N = 1e5:  {t_fit * 1e3:7.1f} ms  (goal ≤ 50 ms: "
        f"{t_fit / PLANAR_GOAL_S:.2f} of budget)  vs numpy lstsq {t_raw * 1e3:.1f} ms  "
        f"(ratio {t_fit / t_raw:.2f})"
    )


def seven_dof() -> None:
    arm = ts.Arm.from_example("panda", ee="panda_hand")
    true, q, x = kinematics_samples(arm)
    case = kinematics_case(arm)
    fit = ts.identify.kinematics(arm, q, x)
    t_fit = best_of(case.fit, repeat=3)
    t_fk = best_of(case.raw)
    iters = fit.extra["iterations"]
    print(
        f"7-DOF kinematics (panda), 300 poses: {t_fit * 1e3:7.1f} ms  (goal ≤ 1 s: "
        f"{t_fit / KINEMATICS_GOAL_S:.2f} of budget), {iters} LM iterations, "
        f"rank {fit.rank}/{len(fit.names)}; one Pinocchio FK pass {t_fk * 1e3:.2f} ms "
        f"(fit = {t_fit / t_fk:.0f} FK passes)"
    )
    rngh = np.random.default_rng(3)
    qh = np.array([arm.random_configuration(rngh) for _ in range(200)])
    err = np.array(
        [
            fit.arm.frame_placement(qk).translation - true.frame_placement(qk).translation
            for qk in qh
        ]
    )
    print(
        f"   held-out position RMS {np.sqrt(np.mean(np.sum(err**2, 1))) * 1e3:.4f} mm "
        "(goal < 0.1 mm)"
    )


def online() -> None:
    est = ts.identify.OnlineLinkLengths()
    q, x = np.array([0.3, 1.0]), np.array([1.2, 0.9])
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        est.update(q, x)
    per = (time.perf_counter() - t0) / n
    print(
        f"OnlineLinkLengths.update: {per * 1e6:.1f} µs per control period "
        f"({per / 1e-3:.3f} of a 1 ms period)"
    )


if __name__ == "__main__":
    planar()
    seven_dof()
    online()
