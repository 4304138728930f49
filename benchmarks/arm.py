"""µs per call of Arm.jacobian, gravity, rnea and task_position next to the raw Pinocchio calls.

Both are measured in the same run (medians over repeats), and the ratio is what
counts: these machines are noisy. Goal: the wrapper costs ≤ 1.5× the raw calls.

    python benchmarks/arm.py
"""

from __future__ import annotations

import timeit
from collections.abc import Callable

import numpy as np
import pinocchio as pin

import taskspace as ts


def median_us(fn: Callable[[], object], number: int = 2000, repeat: int = 15) -> float:
    """Median over ``repeat`` runs of the time per call [µs]."""
    times = timeit.repeat(fn, number=number, repeat=repeat)
    return float(np.median(times)) / number * 1e6


def raw_calls(arm: ts.Arm, q: np.ndarray) -> dict[str, Callable[[], object]]:
    """The Pinocchio calls each wrapper method makes, written by hand."""
    model, data, fid, rows = arm.model, arm.model.createData(), arm.ee_id, slice(0, arm.task_dim)
    lwa = pin.LOCAL_WORLD_ALIGNED
    v, a = _velocity_acceleration(arm)

    def task_position() -> np.ndarray:
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, fid).translation[:3]

    return {
        "jacobian": lambda: pin.computeFrameJacobian(model, data, q, fid, lwa)[rows],
        "gravity": lambda: pin.computeGeneralizedGravity(model, data, q),
        "rnea": lambda: pin.rnea(model, data, q, v, a),
        "task_position": task_position,
    }


def wrapped_calls(arm: ts.Arm, q: np.ndarray) -> dict[str, Callable[[], object]]:
    """The taskspace methods, same keys as :func:`raw_calls`."""
    v, a = _velocity_acceleration(arm)
    return {
        "jacobian": lambda: arm.jacobian(q),
        "gravity": lambda: arm.gravity(q),
        "rnea": lambda: arm.rnea(q, v, a),
        "task_position": lambda: arm.task_position(q),
    }


def _velocity_acceleration(arm: ts.Arm) -> tuple[np.ndarray, np.ndarray]:
    """The joint velocity [rad/s] and acceleration [rad/s²] the RNEA calls use."""
    return np.full(arm.nv, 0.1), np.full(arm.nv, 0.2)


def main() -> None:
    arms = {
        "two_link": ts.Arm.two_link(),
        "ur5": ts.Arm.from_example("ur5"),
        "panda": ts.Arm.from_example("panda"),
    }
    print(
        f"{'arm':10s} {'call':14s} {'taskspace µs':>13s} {'raw µs':>8s} {'ratio':>6s}  goal ≤ 1.5"
    )
    worst = 0.0
    for name, arm in arms.items():
        q = arm.random_configuration(0)
        raw, wrapped = raw_calls(arm, q), wrapped_calls(arm, q)
        for call in raw:
            t_raw = median_us(raw[call])
            t_ts = median_us(wrapped[call])
            worst = max(worst, t_ts / t_raw)
            print(f"{name:10s} {call:14s} {t_ts:13.2f} {t_raw:8.2f} {t_ts / t_raw:6.2f}")
    print(f"worst ratio {worst:.2f} (goal ≤ 1.5): {'met' if worst <= 1.5 else 'NOT met'}")


if __name__ == "__main__":
    main()
