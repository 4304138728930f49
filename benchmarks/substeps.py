"""Convergence of the closed loop in the physics substeps of a motor-driven plant.

The semi-implicit scheme integrates the armature current exactly for the speed held over a
substep (:mod:`taskspace.plant`), so the electrical time constant ``L/R`` does not limit the
substep; the arm's mechanics (second order in ``h``) does. This study runs the same closed
loop with ``substeps`` = 1, 2, 4, 10, 20, 50 per 1 ms control period and compares each run
with a reference of 200 substeps (h = 5 µs):

* peak and RMS task error ``|x_d - x|`` [m] and their change against the reference;
* the largest deviation from the reference run over the whole run, of the task position
  ``max_t |Δx(t)|`` [m] and of the joints ``max_t |Δq(t)|`` [rad], and ``|Δq|`` at the end;
* wall and CPU time of the run, as a ratio to the 10-substep run (the old default) timed in
  the same process.

Cases:

* ``paper``: the paper's two-link arm (l₂ = 5 m, paper motors, exact model), gain set 2
  with Jᵀ and g(q), the library's motor model (the ``taskspace paper`` run
  ``l2_5m/g_model/set2_transpose/exact/path``), and the literal ``V = u`` reading of J⁻¹
  (``nog_u/set2_inverse``: the motor's current lag acts on the loop) — 6 s each;
* ``panda``: the Panda (7 joints) with a paper motor on every joint, a 5 cm circle at
  0.5 Hz with Jᵀ + g(q), 2 s;
* ``torque`` (not in the default set): the same circle on the torque-driven Panda (URDF
  damping and stops, gains of ``ts.gains.suggest``), for the torque plant's substep.

    python benchmarks/substeps.py [--cases paper,panda] [--substeps 1,2,4,10,20,50]
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

import taskspace as ts
from taskspace.studies.paper_runs import RunSpec, make_controller, start_q
from taskspace.trajectories import paper_two_link

REFERENCE = 200  # substeps of the reference run (h = 5 µs at 1 ms)
SUBSTEPS = (1, 2, 4, 10, 20, 50)


class Run(NamedTuple):
    peak: float  #: peak |x_d - x| [m]
    rms: float  #: RMS |x_d - x| [m]
    q: np.ndarray  #: joint angles at every sample [rad]
    x: np.ndarray  #: task position at every sample [m]
    wall: float  #: [s]
    cpu: float  #: [s]


Case = Callable[[int], Run]


def _timed(simulate: Callable[[], ts.Result]) -> Run:
    w0, c0 = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.SimulationWarning)  # saturation: same in every run
        res = simulate()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    e = res.error_norm
    return Run(float(e.max()), float(np.sqrt(np.mean(e**2))), res.q.copy(), res.x.copy(), wall, cpu)


def paper_case(reading: str, case: str) -> Case:
    """The study's run ``l2_5m/<reading>/<case>/exact/path`` with ``substeps`` substeps."""
    spec = RunSpec(5.0, case, reading, "exact", 0.0, duration=5.0, hold=1.0, dt=1e-3)
    arm = ts.Arm.two_link(1.0, 5.0, 2.0, 1.0)
    traj = paper_two_link(1.0, 5.0, 5.0)
    q0 = start_q(spec, traj)

    def run(substeps: int) -> Run:
        plant = ts.Plant(arm, motors=[ts.DCMotor.paper_default()] * 2)
        ctrl, _ = make_controller(arm, spec)
        return _timed(lambda: ts.simulate(plant, ctrl, traj, 6.0, 1e-3, q0, substeps=substeps))

    return run


def panda_case() -> Case:
    """Panda, paper motors on all 7 joints, Jᵀ + g(q) on a 5 cm circle, 2 s."""
    arm = ts.Arm.from_example("panda")
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    x0 = arm.task_position(q0)
    circle = ts.trajectories.Circle(
        center=x0 - [0.05, 0.0, 0.0], radius=0.05, period=2.0, plane="xy", ramp_time=0.5
    )
    motors = [ts.DCMotor.paper_default()] * arm.nv

    def run(substeps: int) -> Run:
        plant = ts.Plant(arm, motors=motors)
        pid = ts.PID(2000.0, 10000.0, 100.0)
        ctrl = ts.TaskSpaceController(arm, pid, "transpose", joint_damping=2.0, motors=motors)
        return _timed(lambda: ts.simulate(plant, ctrl, circle, 2.0, 1e-3, q0, substeps=substeps))

    return run


def panda_torque_case() -> Case:
    """Panda, ideal torque drive with its URDF physics, Jᵀ + g(q) on the circle, 2 s."""
    arm = ts.Arm.from_example("panda")
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    x0 = arm.task_position(q0)
    circle = ts.trajectories.Circle(
        center=x0 - [0.05, 0.0, 0.0], radius=0.05, period=2.0, plane="xy", ramp_time=0.5
    )
    pid = ts.gains.suggest(arm, "transpose")

    def run(substeps: int) -> Run:
        ctrl = ts.TaskSpaceController(arm, pid, "transpose", joint_damping=2.0)
        plant = ts.Plant(arm)
        return _timed(lambda: ts.simulate(plant, ctrl, circle, 2.0, 1e-3, q0, substeps=substeps))

    return run


CASES: dict[str, list[tuple[str, Case]]] = {
    "paper": [
        ("paper g_model/set2_transpose", paper_case("g_model", "set2_transpose")),
        ("paper nog_u/set2_inverse", paper_case("nog_u", "set2_inverse")),
    ],
    "panda": [("panda 7 motors, Jᵀ circle", panda_case())],
    "torque": [("panda torque drive, Jᵀ circle", panda_torque_case())],
}


def study(name: str, case: Case, substeps: list[int]) -> list[str]:
    ref = case(REFERENCE)
    runs = {n: case(n) for n in substeps}
    base = runs.get(10)
    lines = [
        f"\n{name}: reference {REFERENCE} substeps, peak {ref.peak:.6g} m, RMS {ref.rms:.6g} m",
        "| substeps | h [µs] | peak [m] | Δpeak | RMS [m] | ΔRMS | max Δx(t) [m] "
        "| max Δq(t) [rad] | Δq_end [rad] | wall / 10 | CPU / 10 |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n, r in runs.items():
        d_peak = (r.peak - ref.peak) / ref.peak
        d_rms = (r.rms - ref.rms) / ref.rms
        dx = float(np.max(np.linalg.norm(r.x - ref.x, axis=1)))
        dq = float(np.max(np.abs(r.q - ref.q)))
        dq_end = float(np.max(np.abs(r.q[-1] - ref.q[-1])))
        wall = f"{r.wall / base.wall:.2f}" if base else "-"
        cpu = f"{r.cpu / base.cpu:.2f}" if base else "-"
        lines.append(
            f"| {n} | {1e3 / n:.0f} | {r.peak:.6g} | {d_peak:+.2e} | {r.rms:.6g} | {d_rms:+.2e} "
            f"| {dx:.2e} | {dq:.2e} | {dq_end:.2e} | {wall} | {cpu} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="paper,panda")
    parser.add_argument("--substeps", default=",".join(map(str, SUBSTEPS)))
    args = parser.parse_args()
    substeps = [int(s) for s in args.substeps.split(",")]
    for key in args.cases.split(","):
        for name, case in CASES[key]:
            print("\n".join(study(name, case, substeps)), flush=True)


if __name__ == "__main__":
    main()
