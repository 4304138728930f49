"""How cost grows with the number of joints and with the sweep size (numbers for docs/scaling.md).

1. Joints: Jacobian, gravity, ABA (µs per call, raw Pinocchio next to taskspace), the
   Jᵀ controller step (µs) and a 1 kHz closed loop (real-time factor, ideal torques,
   1 kHz physics) for the two-link arm (2), UR5 (6), Panda (7) and a synthetic serial
   chain of N links generated as URDF and loaded with ``Arm.from_urdf``.
2. Sweep size: wall time of ``ts.sweep`` over the PMDC paper case (0.5 s runs) for a
   growing number of runs, serial vs the local process pool (2 workers).

Per-call figures are medians of CPU time (robust on a shared machine, see run.py);
the sweep figures are wall-clock (parallelism is the point) and depend on the load.

    python benchmarks/scaling.py [--chain 2 4 8 16 32 64] [--sweep 4 16 64]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import taskspace as ts

HERE = Path(__file__).resolve().parent


def _run_module():  # benchmarks/run.py: timing helpers and the arm set
    spec = importlib.util.spec_from_file_location("bench_run", HERE / "run.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


bench_run = _run_module()


def chain_urdf(n: int, reach: float = 1.0, mass: float = 1.0) -> str:
    """A chain of ``n`` revolute joints (axes alternating y, z), uniform rods, ``reach`` [m]."""
    length, m = reach / n, mass / n
    ixx = m * length**2 / 12.0
    parts = [f'<robot name="chain{n}">', '<link name="base"/>']
    parent = "base"
    for i in range(n):
        axis = "0 1 0" if i % 2 == 0 else "0 0 1"
        z = 0.0 if i == 0 else length
        parts += [
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="0 0 {z}"/><axis xyz="{axis}"/>'
            '<limit lower="-3.14" upper="3.14" effort="1000" velocity="10"/></joint>',
            f'<link name="l{i}"><inertial><origin xyz="0 0 {length / 2}"/><mass value="{m}"/>'
            f'<inertia ixx="{ixx}" iyy="{ixx}" izz="{0.01 * ixx}" ixy="0" ixz="0" iyz="0"/>'
            "</inertial></link>",
        ]
        parent = f"l{i}"
    parts += [
        f'<joint name="tip_joint" type="fixed"><parent link="{parent}"/><child link="tip"/>'
        f'<origin xyz="0 0 {length}"/></joint>',
        '<link name="tip"/>',
        "</robot>",
    ]
    return "\n".join(parts)


def joint_costs(name: str, arm: ts.Arm, q: np.ndarray, repeat: int) -> dict[str, float]:
    """µs per call and the closed-loop real-time factor of one arm."""
    us = bench_run.median_us
    model, data = arm.model, arm.model.createData()
    v, tau = np.zeros(arm.nv), np.zeros(arm.nv)
    number = 2000
    out = {
        "jacobian raw": us(
            lambda: pin.computeFrameJacobian(model, data, q, arm.ee_id, pin.LOCAL_WORLD_ALIGNED),
            number,
            repeat,
        ),
        "jacobian": us(lambda: arm.jacobian(q), number, repeat),
        "gravity raw": us(lambda: pin.computeGeneralizedGravity(model, data, q), number, repeat),
        "gravity": us(lambda: arm.gravity(q), number, repeat),
        "aba raw": us(lambda: pin.aba(model, data, q, v, tau), number, repeat),
    }
    x = arm.task_position(q)
    ref = ts.Reference(x + 0.01, np.zeros(arm.task_dim), np.zeros(arm.task_dim))
    meas = ts.Measurement(0.0, q, v, x)
    plant = ts.Plant(arm)
    ctrl = ts.TaskSpaceController(arm, ts.PID(100.0, 10.0, 10.0), "transpose")
    ctrl.reset(plant)
    out["step transpose"] = us(lambda: ctrl.step(meas, ref, 1e-3), number, repeat)
    kp, kd, damping = bench_run._pd_gains(arm)
    loop = ts.TaskSpaceController(arm, ts.PID(kp, 0.0, kd), "transpose", joint_damping=damping)
    traj = bench_run._path(name, arm, q)
    duration = 1.0
    try:
        (t,) = bench_run.median_time(
            max(1, repeat // 2),
            lambda: ts.simulate(plant, loop, traj, duration, q0=q, substeps=1),
        )
        out["closed loop ×RT"] = duration / t
    except ts.SimulationError:
        out["closed loop ×RT"] = float("nan")
    return out


def joints_table(chain: list[int], repeat: int) -> None:
    arms = [(name, arm.nv, arm, q) for name, (arm, q) in bench_run.arms().items()]
    tmp = Path(tempfile.mkdtemp(prefix="chain_"))
    for n in chain:
        path = tmp / f"chain{n}.urdf"
        path.write_text(chain_urdf(n))
        # geared joints: 0.05 kg·m² of reflected rotor inertia each keeps the light distal
        # links from making the 1 kHz loop stiff
        arm = ts.Arm.from_urdf(path, ee="tip", task="position").with_armature(np.full(n, 0.05))
        arms.append((f"chain{n}", n, arm, np.full(n, 0.3)))
    cols = [
        "jacobian raw",
        "jacobian",
        "gravity raw",
        "gravity",
        "aba raw",
        "step transpose",
        "closed loop ×RT",
    ]
    print("| arm | joints | " + " | ".join(cols) + " |")
    print("|" + "---|" * (len(cols) + 2))
    for name, n, arm, q in arms:
        c = joint_costs(name, arm, q, repeat)
        cells = [f"{c[k]:.3g}" for k in cols]
        print(f"| {name} | {n} | " + " | ".join(cells) + " |", flush=True)


def sweep_table(sizes: list[int]) -> None:
    print(f"\nsweep of the PMDC paper case (0.5 s per run), load average {os.getloadavg()[0]:.1f}")
    print("| runs | serial [s] | 2 processes [s] | speed-up | runs/s (processes) |")
    print("|---|---|---|---|---|")
    for n in sizes:
        specs = ts.sweep_grid(
            mapping=["inverse", "transpose"],
            link_error=0.02,
            seed=range(n // 2),
            duration=0.5,
            gains=(2000.0, 10000.0, 100.0),
        )
        times = []
        for scheduler in ("serial", None):
            t0 = time.perf_counter()
            ts.sweep(specs, out=None, scheduler=scheduler, workers=2, progress=False)
            times.append(time.perf_counter() - t0)
        print(
            f"| {len(specs)} | {times[0]:.2f} | {times[1]:.2f} | {times[0] / times[1]:.2f} | "
            f"{len(specs) / times[1]:.1f} |",
            flush=True,
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chain", type=int, nargs="*", default=[2, 4, 8, 16, 32, 64])
    parser.add_argument("--sweep", type=int, nargs="*", default=[4, 16, 64])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    joints_table(args.chain, args.repeat)
    if args.sweep:
        sweep_table(args.sweep)


if __name__ == "__main__":
    main()
