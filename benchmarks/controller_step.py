"""Controller step, limits, OSC and pose sampling: this tree against a baseline commit.

Run: ``python benchmarks/controller_step.py [--baseline REV] [--quick]``.

The baseline's ``taskspace/`` is extracted with ``git archive`` into a temporary folder as
the package ``taskspace_base`` and imported next to this tree's ``taskspace``, so both are
timed in the same process, interleaved round by round (a burst of load on the machine hits
both alike; the best round of each is kept). Every case is printed with the wall-clock
and the CPU time per call of both sides and their ratios (baseline / this tree: > 1 means
faster now). Each case's outputs are also compared between the two trees over the same
inputs (``same``: bit for bit; the cases are closed-loop style step sequences).

Cases: the Panda position task with Jᵀ (limits off, idle, active), UR5 and Panda 6-D pose
tasks, the Panda OSC pose step, single-sample ``Circle`` / ``Waypoints`` pose references.
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import tarfile
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import taskspace as ts  # noqa: E402  (this tree, ahead of any installed copy)

BASELINE = "9e5228c"
"""main before the controller-side speed work (the commit the ratios refer to)."""


def load_baseline(rev: str, into: Path) -> ModuleType:
    """The package ``taskspace`` at ``rev`` imported as ``taskspace_base``."""
    archive = into / "base.tar"
    with archive.open("wb") as out:
        subprocess.run(["git", "archive", rev, "taskspace"], cwd=ROOT, stdout=out, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    (into / "taskspace").rename(into / "taskspace_base")
    sys.path.insert(0, str(into))
    return importlib.import_module("taskspace_base")


@dataclass
class Case:
    """One measured call: ``make(pkg)`` builds a fresh zero-argument callable per package."""

    name: str
    make: Callable[[ModuleType], Callable[[], object]]
    number: int = 300


def _start(pkg: ModuleType, arm: object) -> np.ndarray:
    return importlib.import_module(pkg.__name__ + ".start").start_configuration(arm)


def _state(pkg: ModuleType, example: str, task: str, active: bool) -> tuple:
    """(arm, q, v, x, ref) at the start pose; ``active``: a joint near its speed/position limit."""
    arm = pkg.Arm.from_example(example, task=task)
    q = _start(pkg, arm)
    v = np.full(arm.nv, 0.01)
    step = 0.001
    if active:
        limits = importlib.import_module(pkg.__name__ + ".limits").JointLimits.from_arm(arm)
        theta = arm.angles(q)
        j = int(np.flatnonzero(np.isfinite(limits.upper))[0])
        theta[j] = limits.upper[j] - 0.01
        v[j] = 0.99 * min(limits.velocity[j], 10.0)
        q, step = arm.q_from_angles(theta), 0.05
    x = arm.task_position(q)
    ref = importlib.import_module(pkg.__name__ + ".trajectories").Reference(
        x + step, np.zeros(arm.task_dim), np.zeros(arm.task_dim)
    )
    return arm, q, v, x, ref


def controller_case(
    example: str, task: str, mapping: str, limits: bool, active: bool = False
) -> Case:
    """A sequence of controller steps on one measurement (the integral keeps moving)."""

    def make(pkg: ModuleType) -> Callable[[], object]:
        arm, q, v, x, ref = _state(pkg, example, task, active)
        meas = importlib.import_module(pkg.__name__ + ".controller_base").Measurement(0.0, q, v, x)
        base = pkg.gains.suggest(arm, mapping, dt=1e-3)
        ctrl = pkg.TaskSpaceController(
            arm, pkg.PID(base.kp, base.ki, base.kd), mapping, limits=limits
        )
        ctrl.reset(pkg.Plant(arm))
        return lambda: ctrl.step(meas, ref, 1e-3)

    state = "active" if active else "idle"
    lim = f"limits {state}" if limits else "limits off"
    return Case(f"step {example} {task} {mapping} {lim}", make)


def sample_case(kind: str) -> Case:
    """One ``Trajectory.sample(t)`` of a 6-D pose reference at successive times."""

    def make(pkg: ModuleType) -> Callable[[], object]:
        arm = pkg.Arm.from_example("ur5", task="pose")
        x0 = arm.task_position(_start(pkg, arm))
        if kind == "circle":
            axes = [[1.0, 0, 0, 0.5, 0, 0], [0, 1.0, 0, 0, 0, 0.5]]  # turns the orientation too
            traj = pkg.trajectories.Circle(x0, radius=0.05, period=2.0, axes=axes)
        else:
            traj = pkg.trajectories.Waypoints([x0, x0 + 0.05, x0 - 0.05], [0.0, 1.0, 2.0])
        clock = iter(np.arange(0.0, 1e4, 1e-4))
        return lambda: traj.sample(next(clock))

    return Case(f"sample {kind} pose", make, number=200)


def cases(quick: bool) -> list[Case]:
    """The measured cases (``quick``: a subset)."""
    out = [
        controller_case("panda", "position", "transpose", False),
        controller_case("panda", "position", "transpose", True),
        controller_case("panda", "position", "transpose", True, active=True),
        controller_case("ur5", "pose", "transpose", False),
        controller_case("ur5", "pose", "dls", True),
        controller_case("panda", "pose", "transpose", True),
        controller_case("panda", "pose", "osc", True),
        sample_case("circle"),
        sample_case("waypoints"),
    ]
    return out[:3] if quick else out


def same_outputs(case: Case, base: ModuleType, n: int = 200) -> bool:
    """True if ``n`` successive calls give bit-identical outputs in both trees."""
    fa, fb = case.make(ts), case.make(base)
    for _ in range(n):
        a, b = fa(), fb()
        for u, w in zip(_arrays(a), _arrays(b), strict=True):
            if not np.array_equal(u, w):
                return False
    return True


def _arrays(out: object) -> list[np.ndarray]:
    return [np.asarray(a) for a in out] if isinstance(out, tuple) else [np.asarray(out)]


def time_case(case: Case, base: ModuleType, repeat: int) -> dict[str, float]:
    """Best wall and CPU µs per call, this tree and the baseline, interleaved rounds."""
    fns = {"new": case.make(ts), "base": case.make(base)}
    best = {f"{k}_{c}": float("inf") for k in fns for c in ("wall", "cpu")}
    for _ in range(repeat):
        for key, fn in fns.items():
            w0, c0 = time.perf_counter(), time.process_time()
            for _ in range(case.number):
                fn()
            w1, c1 = time.perf_counter(), time.process_time()
            best[f"{key}_wall"] = min(best[f"{key}_wall"], (w1 - w0) / case.number * 1e6)
            best[f"{key}_cpu"] = min(best[f"{key}_cpu"], (c1 - c0) / case.number * 1e6)
    return best


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=BASELINE, help="git revision to compare with")
    parser.add_argument("--quick", action="store_true", help="three cases, few rounds")
    parser.add_argument("--only", default="", help="run the cases whose name contains this")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    with tempfile.TemporaryDirectory() as tmp:
        base = load_baseline(args.baseline, Path(tmp))
        repeat = 3 if args.quick else 15
        print(f"baseline {args.baseline} vs this tree; best of {repeat} interleaved rounds")
        print(
            f"{'case':46s} {'base wall':>10s} {'new wall':>9s} {'ratio':>6s}"
            f" {'base cpu':>9s} {'new cpu':>8s} {'ratio':>6s}  same"
        )
        for case in cases(args.quick):
            if args.only not in case.name:
                continue
            r = time_case(case, base, repeat)
            same = same_outputs(case, base)
            print(
                f"{case.name:46s} {r['base_wall']:8.1f}µs {r['new_wall']:7.1f}µs"
                f" {r['base_wall'] / r['new_wall']:5.2f}× {r['base_cpu']:7.1f}µs"
                f" {r['new_cpu']:6.1f}µs {r['base_cpu'] / r['new_cpu']:5.2f}×  {same}"
            )


if __name__ == "__main__":
    main()
