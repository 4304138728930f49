"""The simulate loop against an older version of the library, same cases, same run.

``git archive`` puts the package as it was at ``--ref`` in a temporary folder; each case
is then timed in fresh subprocesses, alternating old and new tree ``--repeat`` times (best
wall and CPU time of each), and the logged ``q`` and ``x`` of both are compared
(``max |Δ|``: 0 means bit-identical). Cases (1 kHz, 1 s, Panda, Jᵀ + g on a 5 cm circle):
position task, 6-D pose task (torque drive, 2 substeps), and the position task with paper
motors (default substeps of each tree).

    python benchmarks/loop_speed.py [--ref REV] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REF = "a9c7916"  # main before the simulate loop's single kinematic pass

CASE = r"""
import json, sys, time, warnings
import numpy as np
import taskspace as ts
task, motors, out = sys.argv[1], sys.argv[2] == "motors", sys.argv[3]
arm = ts.Arm.from_example("panda", task=task)
q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
x0 = arm.task_position(q0)
centre = x0.copy()
centre[0] -= 0.05
circle = ts.trajectories.Circle(centre[:3], 0.05, 2.0, plane="xy", ramp_time=0.5)
if task == "pose":
    circle = ts.trajectories.Circle(centre, 0.05, 2.0, plane="xy", ramp_time=0.5)
m = [ts.DCMotor.paper_default()] * arm.nv if motors else None
pid = ts.PID(2000.0, 10000.0, 100.0) if motors else ts.gains.suggest(arm, "transpose")
ctrl = ts.TaskSpaceController(arm, pid, "transpose", joint_damping=2.0, motors=m)
plant = ts.Plant(arm, motors=m)
substeps = None if motors else 2
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    ts.simulate(plant, ctrl, circle, 0.05, q0=q0, substeps=substeps)
    w, c = time.perf_counter(), time.process_time()
    res = ts.simulate(plant, ctrl, circle, 1.0, q0=q0, substeps=substeps)
    w, c = time.perf_counter() - w, time.process_time() - c
np.savez(out, q=res.q, x=res.x)
print(json.dumps({"wall": w, "cpu": c, "substeps": res.meta["substeps"]}))
"""


def old_tree(ref: str) -> Path:
    tmp = Path(tempfile.mkdtemp(prefix="ts_old_tree_"))
    archive = subprocess.run(
        ["git", "archive", ref, "taskspace"], cwd=ROOT, check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive, check=True)
    return tmp


def run(tree: Path, task: str, drive: str, out: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run(
        [sys.executable, "-c", CASE, task, drive, str(out)],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", default=DEFAULT_REF)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    trees = {"old": old_tree(args.ref), "new": ROOT}
    tmp = Path(tempfile.mkdtemp(prefix="ts_loop_speed_"))
    print(f"Panda, 1 s at 1 kHz: taskspace at {args.ref} (old) vs this tree (new)")
    print(f"{'case':24s} {'old wall':>9s} {'new wall':>9s} {'wall ×':>7s} {'CPU ×':>7s} max|Δ|")
    for task, drive in (("position", "torque"), ("pose", "torque"), ("position", "motors")):
        best = {k: [np.inf, np.inf] for k in trees}
        for _ in range(args.repeat):
            for key, tree in trees.items():
                t = run(tree, task, drive, tmp / f"{key}.npz")
                best[key] = [min(best[key][0], t["wall"]), min(best[key][1], t["cpu"])]
        a, b = np.load(tmp / "old.npz"), np.load(tmp / "new.npz")
        diff = max(float(np.max(np.abs(a[f] - b[f]))) for f in ("q", "x"))
        (ow, oc), (nw, nc) = best["old"], best["new"]
        print(
            f"{task + ', ' + drive:24s} {ow:8.3f}s {nw:8.3f}s {ow / nw:7.2f} {oc / nc:7.2f} "
            f"{diff:.1e}"
        )


if __name__ == "__main__":
    main()
