"""Cost of the controller's joint limits per step, as a ratio to the step without them.

Run: ``python benchmarks/limits.py``. For each arm and mapping the same
``TaskSpaceController.step`` is timed with ``limits=False`` (the step as it was before the
controller had limits) and ``limits=True`` in two states, all in the same run, interleaved, best of
several repeats:

* ``idle``: a configuration inside the limits, slow, a 1 mm error: the limits only check
  (one ABA and a few vector operations);
* ``active``: a joint at 99 % of its speed limit, accelerated, next to a position limit:
  the acceleration clamp (CRBA, RNEA, a solve) and the effort clip act.
"""

from __future__ import annotations

import sys
import timeit
import warnings
from pathlib import Path

import numpy as np

import taskspace as ts
from taskspace.controller_base import Measurement
from taskspace.limits import JointLimits
from taskspace.start import start_configuration
from taskspace.trajectories import Reference

NUMBER, REPEAT = 500, 15
IIWA = Path(__file__).resolve().parents[2] / "shared" / "urdf-zoo" / "iiwa14_no_collision.urdf"


def _arms() -> list[ts.Arm]:
    arms = [ts.Arm.two_link(), ts.Arm.from_example("ur5"), ts.Arm.from_example("panda")]
    if IIWA.is_file():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arms.append(ts.Arm.from_urdf(IIWA))
    return arms


def _states(arm: ts.Arm) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    q = start_configuration(arm)
    lim = JointLimits.from_arm(arm)
    idle = (q, np.full(arm.nv, 0.01))
    theta = arm.angles(q)
    j = int(np.flatnonzero(np.isfinite(lim.upper))[0])
    theta[j] = lim.upper[j] - 0.01
    v = np.full(arm.nv, 0.01)
    v[j] = 0.99 * min(lim.velocity[j], 10.0)
    return {"idle": idle, "active": (arm.q_from_angles(theta), v)}


def bench(arm: ts.Arm, mapping: str) -> dict[str, float]:
    """Best µs per step: without limits and with limits idle / active."""
    pid = ts.gains.suggest(arm, mapping, dt=1e-3)
    plant = ts.Plant(arm)
    cases = {}
    for state, (q, v) in _states(arm).items():
        x = arm.task_position(q)
        step = 0.05 if state == "active" else 0.001  # idle: no torque near effort
        ref = Reference(x + step, np.zeros(arm.task_dim), np.zeros(arm.task_dim))
        meas = Measurement(0.0, q, v, x)
        for limits in (False, True):
            gains = ts.PID(pid.kp, pid.ki, pid.kd)
            ctrl = ts.TaskSpaceController(arm, gains, mapping, limits=limits)
            ctrl.reset(plant)
            cases[(state, limits)] = lambda c=ctrl, m=meas, r=ref: c.step(m, r, 1e-3)
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(REPEAT):
        for key, fn in cases.items():
            best[key] = min(best[key], timeit.timeit(fn, number=NUMBER) / NUMBER * 1e6)
    return {
        "off": best[("idle", False)],
        "idle": best[("idle", True)],
        "active": best[("active", True)],
        "off_active": best[("active", False)],
    }


def main() -> int:
    print(
        "| arm | mapping | no limits [µs] | limits idle [µs] | ratio | limits active [µs] | ratio |"
    )
    print("|---|---|---|---|---|---|---|")
    for arm in _arms():
        for mapping in ("transpose", "dls"):
            b = bench(arm, mapping)
            print(
                f"| {arm.name} | {mapping} | {b['off']:.1f} | {b['idle']:.1f} | "
                f"{b['idle'] / b['off']:.2f} | {b['active']:.1f} | "
                f"{b['active'] / b['off_active']:.2f} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
