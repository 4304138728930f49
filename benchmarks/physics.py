"""Cost of the plant's joint physics and of the accurate default integration, per step.

One "step" is one 1 ms control period of a torque-driven plant under a constant input
(the plant's share of a simulation step). Every case is timed in the same run as
"before": the plant as it was before URDF physics (no damping, friction or stops; one
semi-implicit substep per 1 ms), and printed as a ratio to it. Cases:

* before: ``Plant(arm, damping=False, friction=False, stops=False)``, 1 substep;
* physics, 1 substep: ``Plant(arm)`` (URDF damping, stops), 1 substep — the physics alone;
* default: ``Plant(arm)``, default substeps (h <= 0.1 ms: 10 per 1 ms);
* default + Coulomb friction 0.05 N·m, sliding (the per-substep friction path);
* default, resting on a stop (an impulse solve every substep);
* default, held by friction (every joint stuck: an impulse solve every substep).

Times are CPU time of this thread (best of ``--repeat``), which other processes on a busy
machine disturb much less than wall time.

    python benchmarks/physics.py [--arm iiwa|two_link] [--steps 300] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

import taskspace as ts
from taskspace.simulate import default_substeps

IIWA = Path(__file__).resolve().parents[2] / "shared" / "urdf-zoo" / "iiwa14_no_collision.urdf"
if not IIWA.is_file():
    IIWA = Path("/work/shared/urdf-zoo/iiwa14_no_collision.urdf")
Q0 = {"iiwa": [0.4, 0.6, -0.3, -1.0, 0.5, 0.8, -0.2], "two_link": [0.3, 0.5]}


def load(name: str) -> ts.Arm:
    if name == "two_link":
        return ts.Arm.two_link()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its meshes are not shipped
        return ts.Arm.from_urdf(IIWA, ee="iiwa_link_7")


def per_step(plant: ts.Plant, q0: np.ndarray, substeps: int, steps: int, repeat: int) -> float:
    """Best CPU time [µs] of one 1 ms period (``steps`` periods per try, fresh state)."""
    best = np.inf
    u = np.zeros(plant.nv)
    for _ in range(repeat):
        s = plant.stepper(1e-3 / substeps, substeps)
        s.set_state(plant.state0(q0))
        s.advance(u)  # prime
        t0 = time.thread_time()
        for _ in range(steps):
            s.advance(u)
        best = min(best, (time.thread_time() - t0) / steps)
    return best * 1e6


def cases(arm: ts.Arm, q0: np.ndarray) -> list[tuple[str, ts.Plant, np.ndarray, int]]:
    before = ts.Plant(arm, damping=False, friction=False, stops=False)
    plant = ts.Plant(arm)
    n = default_substeps(plant, 1e-3)
    sliding = arm.copy()
    sliding.model.friction = np.full(arm.nv, 0.05)
    held = arm.copy()
    held.model.friction = 1.5 * np.abs(arm.gravity(q0)) + 0.1
    on_stop = q0.copy()
    on_stop[1] = arm.model.upperPositionLimit[1]  # gravity pushes joint 2 onto its stop
    return [
        ("before (no physics, 1 substep)", before, q0, 1),
        ("physics, 1 substep", plant, q0, 1),
        (f"default ({n} substeps)", plant, q0, n),
        ("default + sliding friction", ts.Plant(sliding), q0, n),
        ("default, resting on a stop", plant, on_stop, n),
        ("default, held by friction", ts.Plant(held), q0, n),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arm", choices=sorted(Q0), default="iiwa")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    arm = load(args.arm)
    q0 = np.array(Q0[args.arm])
    rows = [
        (name, per_step(plant, q, n, args.steps, args.repeat))
        for name, plant, q, n in cases(arm, q0)
    ]
    base = rows[0][1]
    print(f"{args.arm}: CPU time per 1 ms control period (plant only)")
    print(f"{'case':34s} {'µs/step':>9s} {'× before':>9s}")
    for name, us in rows:
        print(f"{name:34s} {us:9.1f} {us / base:9.2f}")


if __name__ == "__main__":
    main()
