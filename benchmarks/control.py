"""µs per controller step (FK + J + PID + mapping + g) per arm and mapping, next to raw Pinocchio.

Run: ``python benchmarks/control.py``. Everything is measured in the same run; the
figures are the best of several repeats (least disturbed by other processes).
Goals: Panda Jᵀ step ≤ 6 µs; Jᵀ ≥ 20× cheaper than the pinv mapping.
"""

from __future__ import annotations

import timeit
from collections.abc import Callable

import numpy as np
import pinocchio as pin

import taskspace as ts
from taskspace.controller_base import Measurement
from taskspace.trajectories import Reference

MAPPINGS = ("transpose", "inverse", "pinv", "dls")
NUMBER, REPEAT = 2000, 25
RAW = "raw pinocchio: frame J (+FK) + g(q)"


def best_us(cases: list[tuple[str, Callable[[], object]]]) -> dict[str, float]:
    """Best per-call time [µs] of each case over REPEAT rounds of NUMBER calls.

    The rounds interleave the cases, so a burst of load on the machine hits all of them
    alike and the minimum over rounds filters it out.
    """
    best = dict.fromkeys((label for label, _ in cases), float("inf"))
    for _ in range(REPEAT):
        for label, fn in cases:
            best[label] = min(best[label], timeit.timeit(fn, number=NUMBER) / NUMBER * 1e6)
    return best


def bench_arm(arm: ts.Arm) -> dict[str, float]:
    """µs per call of each case for one arm."""
    rng = np.random.default_rng(0)
    q = arm.random_configuration(rng)
    v = rng.normal(size=arm.nv) * 0.1
    x = arm.task_position(q)
    ref = Reference(x + 0.01, np.zeros(arm.task_dim), np.zeros(arm.task_dim))
    meas = Measurement(0.0, q, v, x)
    model, data, fid = arm.model, arm.data, arm.ee_id
    lwa = pin.LOCAL_WORLD_ALIGNED

    def raw() -> None:  # the Pinocchio calls one step needs: FK + frame J, and g(q)
        pin.computeFrameJacobian(model, data, q, fid, lwa)
        pin.computeGeneralizedGravity(model, data, q)

    cases: list[tuple[str, Callable[[], object]]] = [(RAW, raw)]
    J = arm.jacobian(q)
    f = np.ones(arm.task_dim)
    for name in MAPPINGS:
        if name == "inverse" and arm.task_dim != arm.nv:
            continue
        mapping = ts.make_mapping(name)
        cases.append((f"mapping only: {name}", lambda m=mapping: m.task_to_joint(J, f)))
    plant = ts.Plant(arm)
    for name in MAPPINGS:
        if name == "inverse" and arm.task_dim != arm.nv:
            continue
        ctrl = ts.TaskSpaceController(arm, ts.PID(100.0, 10.0, 10.0), name)
        ctrl.reset(plant)
        cases.append((f"controller step: {name}", lambda c=ctrl: c.step(meas, ref, 1e-3)))
    return best_us(cases)


def main() -> None:
    arms = [ts.Arm.two_link(), ts.Arm.from_example("ur5"), ts.Arm.from_example("panda")]
    for arm in arms:
        rows = bench_arm(arm)
        raw = rows[RAW]
        print(f"\n{arm.name}  task {arm.task!r}  J {arm.task_dim}x{arm.nv}")
        for label, us in rows.items():
            print(f"  {label:40s} {us:7.2f} µs   {us / raw:5.2f}× raw")
        step_t = rows["controller step: transpose"]
        step_p = rows["controller step: pinv"]
        map_t, map_p = rows["mapping only: transpose"], rows["mapping only: pinv"]
        ratio = map_p / map_t
        verdict = "meets" if ratio >= 20.0 else "misses"
        print(
            f"  goal Jᵀ ≥ 20× cheaper than pinv: mapping {ratio:5.1f}× ({verdict}); "
            f"whole step {step_p / step_t:4.1f}× (FK, J, g, PID are shared by both)"
        )
        if arm.name == "panda":
            verdict = "meets" if step_t <= 6.0 else "misses"
            print(f"  goal Panda Jᵀ step ≤ 6 µs: {step_t:.2f} µs ({verdict})")


if __name__ == "__main__":
    main()
