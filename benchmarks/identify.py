"""Identification speed: planar fit, 1e5 samples (goal ≤ 50 ms); 7-DOF fit, 300 poses (≤ 1 s).

Ratios are against raw numpy / Pinocchio doing the unavoidable part in the same run:
``numpy.linalg.lstsq`` on the stacked eq. (9) regressor, and one Pinocchio forward-kinematics
pass over the 300 poses (a Levenberg–Marquardt iteration needs at least one).
The 7-DOF fit is also timed with the code of ``BASELINE`` (main before the noise-floor stopping
rule and the single-threaded BLAS), in a subprocess on the same samples, in the same
run: once with the default BLAS threads (what a user got) and once with one BLAS thread.
``run.py`` and ``scaling.py`` time the cases built here. Run: ``python benchmarks/identify.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

import taskspace as ts

BASELINE = "96dd30e"
"""The commit whose ``identify.kinematics`` is "today's" in the comparison."""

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
    compare_with_baseline(t_fit)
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


_BASELINE_SCRIPT = """
import sys, time
sys.path.insert(0, sys.argv[1])
sys.path.insert(1, sys.argv[2])
import identify as bench
import taskspace as ts
assert ts.__file__.startswith(sys.argv[1]), ts.__file__
arm = ts.Arm.from_example("panda", ee="panda_hand")
_, q, x = bench.kinematics_samples(arm)
t0 = time.perf_counter()
try:
    fit = ts.identify.kinematics(arm, q, x)
    print(time.perf_counter() - t0, fit.extra["iterations"])
except Exception as err:
    print(time.perf_counter() - t0, "raised", type(err).__name__, str(err)[:80])
"""


def baseline(one_thread: bool) -> str:
    """Time the ``BASELINE`` commit's 7-DOF fit in a subprocess; '' when git cannot provide it."""
    repo = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp:
        archive = Path(tmp) / "base.tar"
        done = subprocess.run(
            ["git", "-C", str(repo), "archive", "-o", str(archive), BASELINE, "taskspace"],
            capture_output=True,
            check=False,
        )
        if done.returncode != 0:
            return ""
        with tarfile.open(archive) as tar:
            tar.extractall(tmp, filter="data")
        env = dict(os.environ)
        if one_thread:
            env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        out = subprocess.run(
            [sys.executable, "-c", _BASELINE_SCRIPT, tmp, str(Path(__file__).parent)],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
        return out.stdout.strip() or out.stderr.strip().splitlines()[-1]


def compare_with_baseline(t_fit: float) -> None:
    for one_thread in (False, True):
        line = baseline(one_thread)
        label = "1 BLAS thread" if one_thread else "default BLAS threads"
        if not line:
            print(f"   baseline {BASELINE}: not available (no git checkout)")
            return
        seconds, *rest = line.split(maxsplit=1)
        try:
            t_base = float(seconds)
        except ValueError:
            print(f"   baseline {BASELINE} ({label}): failed: {line}")
            continue
        print(
            f"   baseline {BASELINE} ({label}): {t_base * 1e3:7.1f} ms ({' '.join(rest)}"
            f"{' LM iterations' if rest and rest[0].isdigit() else ''}); today / baseline = "
            f"{t_fit / t_base:.2f}"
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
