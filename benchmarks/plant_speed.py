"""The plant's stepper against an older version of itself: equal results, time ratios.

Loads ``taskspace/stepper.py`` and ``taskspace/joint_physics.py`` as they were at a git
revision (``--ref``, default the version before the stepper's speed work) into a
throwaway package, builds both steppers on the same plants, runs the cases of
``benchmarks/physics.py`` (iiwa14, 1 ms periods under a constant torque) and:

* checks that the two give the same state after every period (``max |Δ|`` printed: 0 means
  bit-identical);
* times both in the same run, interleaved, best of ``--repeat``, wall and CPU time, and
  prints the ratios old / new.

    python benchmarks/plant_speed.py [--ref REV] [--steps 300] [--repeat 5]
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import physics

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REF = "9e5228c"  # main before the stepper's speed work


def old_stepper_module(ref: str) -> ModuleType:
    """``taskspace.stepper`` at ``ref``, importing its own ``joint_physics`` of ``ref``."""
    tmp = Path(tempfile.mkdtemp(prefix="ts_old_stepper_"))
    pkg = tmp / "ts_old_physics"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for name in ("stepper", "joint_physics"):
        text = subprocess.run(
            ["git", "show", f"{ref}:taskspace/{name}.py"],
            cwd=ROOT,
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        for mod in ("motor", "errors", "_validation"):
            text = text.replace(f"from .{mod} import", f"from taskspace.{mod} import")
        (pkg / f"{name}.py").write_text(text)
    sys.path.insert(0, str(tmp))
    return importlib.import_module("ts_old_physics.stepper")


def build(module: Any, plant: Any, substeps: int) -> Any:
    old_physics = importlib.import_module(module.__name__.replace("stepper", "joint_physics"))
    p = plant.physics
    physics_obj = old_physics.JointPhysics(
        p.damping, p.friction, p.stop_q, p.stop_v, p.lower, p.upper
    )
    return module.Stepper(
        plant.arm.model, plant.motor_arrays, 1e-3 / substeps, substeps, "semi-implicit",
        physics_obj,
    )  # fmt: skip


def run_periods(stepper: Any, state0: Any, steps: int) -> tuple[np.ndarray, float, float]:
    u = np.zeros(len(state0.v))
    stepper.set_state(state0)
    out = np.empty((steps, len(stepper.physical_state())))
    w0, c0 = time.perf_counter(), time.thread_time()
    for k in range(steps):
        out[k] = stepper.advance(u)
    return out, time.perf_counter() - w0, time.thread_time() - c0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", default=DEFAULT_REF)
    parser.add_argument("--arm", choices=sorted(physics.Q0), default="iiwa")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    old = old_stepper_module(args.ref)
    arm = physics.load(args.arm)
    q0 = np.array(physics.Q0[args.arm])
    print(f"{args.arm}: µs per 1 ms period, stepper at {args.ref} (old) vs this tree (new)")
    print(f"{'case':34s} {'old wall':>9s} {'new wall':>9s} {'wall ×':>7s} {'CPU ×':>7s} max|Δ|")
    for name, plant, q, n in physics.cases(arm, q0):
        state0 = plant.state0(q)
        best = {"old": (np.inf, np.inf), "new": (np.inf, np.inf)}
        outs = {}
        for stepper in (build(old, plant, n), plant.stepper(1e-3 / n, n)):
            run_periods(stepper, state0, 5)  # warm-up (first calls, caches)
        for _ in range(args.repeat):
            for key, stepper in (
                ("old", build(old, plant, n)),
                ("new", plant.stepper(1e-3 / n, n)),
            ):
                out, wall, cpu = run_periods(stepper, state0, args.steps)
                outs[key] = out
                b = best[key]
                best[key] = (min(b[0], wall), min(b[1], cpu))
        diff = float(np.max(np.abs(outs["old"] - outs["new"])))
        (ow, oc), (nw, nc) = best["old"], best["new"]
        scale = 1e6 / args.steps
        print(
            f"{name:34s} {ow * scale:9.1f} {nw * scale:9.1f} {ow / nw:7.2f} {oc / nc:7.2f} "
            f"{diff:.1e}"
        )


if __name__ == "__main__":
    main()
