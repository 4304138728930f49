"""How cost grows with the number of joints and with the sweep size (the tables of docs/scaling.md).

1. Joints: Jacobian, g(q), ABA per call (raw Pinocchio, taskspace next to it where it wraps
   the call), the Jᵀ controller step, a 1 kHz closed loop (Jᵀ PD + g(q), ideal torques,
   1 kHz physics: real-time factor) and a kinematic identification from 300 poses, for
   the two-link arm (2 joints), SO-101 (5), UR5 (6), Panda and xArm7 (7) and synthetic
   serial chains of N joints written as URDF and loaded with ``Arm.from_urdf``.
2. Sweep size: wall time of ``ts.sweep`` over the PMDC paper case for a growing number of
   runs: serial, the local process pool (2 workers, started by each ``ts.sweep`` call) and
   a ``distributed.LocalCluster`` (2 worker processes on loopback TCP, started once; its
   start-up time is given apart). Medians of ``--sweep-repeat`` sweeps, interleaved.

Per-call figures are medians of CPU time (``calls.py``'s timing: robust on a shared
machine); sweep figures are wall-clock (parallelism is the point) and depend on the load.

    python benchmarks/scaling.py [--chain 2 4 8 16 32 64] [--sweep 8 32 128 512] [--repeat 5]
                                 [--sweep-repeat 3]
"""

# ruff: noqa: E402  (the BLAS thread count must be set before numpy is imported)
from __future__ import annotations

import os

# One BLAS thread unless the caller says otherwise (set before numpy loads OpenBLAS): on the
# 2-core machine OpenBLAS's own threads made the 300-pose Panda fit 3× slower in wall time
# (192 vs 66 ms) and inflate CPU time by spinning; one thread also makes CPU time = wall time.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import taskspace as ts

HERE = Path(__file__).resolve().parent


sys.path.insert(0, str(HERE))  # the folder is not a package: run.py loads the other scripts
import calls as bench_run

bench_identify = bench_run.bench_identify
CHAIN_ARMATURE = 0.05
"""Reflected rotor inertia [kg·m²] per joint of the synthetic chains, SO-101 and xArm7
(geared joints): without it their light distal links make the explicit 1 kHz loop with
2 N·m·s/rad of joint damping unstable (it diverges within 10 ms)."""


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


def arm_set(chain: list[int]) -> list[tuple[str, ts.Arm, np.ndarray]]:
    """(name, arm, start configuration): the example arms, then the chains."""
    out = [(name, arm, q) for name, (arm, q) in bench_run.arms().items()]
    for name in ("so101", "xarm7"):  # light wrists: geared joints, as for the chains
        arm = ts.Arm.from_example(name)
        arm = arm.with_armature(np.full(arm.nv, CHAIN_ARMATURE))
        out.append((name, arm, arm.random_configuration(0)))
    out.sort(key=lambda item: item[1].nv)
    tmp = Path(tempfile.mkdtemp(prefix="chain_"))
    for n in chain:
        path = tmp / f"chain{n}.urdf"
        path.write_text(chain_urdf(n))
        arm = ts.Arm.from_urdf(path, ee="tip", task="position")
        out.append((f"chain{n}", arm.with_armature(np.full(n, CHAIN_ARMATURE)), np.full(n, 0.3)))
    return out


def joint_costs(name: str, arm: ts.Arm, q: np.ndarray, repeat: int) -> dict[str, float]:
    """µs per call, the closed-loop real-time factor and the identification time of one arm."""
    model, data = arm.model, arm.model.createData()
    v, tau = np.zeros(arm.nv), np.zeros(arm.nv)
    lwa, fid = pin.LOCAL_WORLD_ALIGNED, arm.ee_id
    x = arm.task_position(q)
    ref = ts.Reference(x + 0.01, np.zeros(arm.task_dim), np.zeros(arm.task_dim))
    meas = ts.Measurement(0.0, q, v, x)
    ctrl = ts.TaskSpaceController(arm, ts.PID(100.0, 10.0, 10.0), "transpose")
    ctrl.reset(ts.Plant(arm))
    cases = [
        ("jacobian raw", lambda: pin.computeFrameJacobian(model, data, q, fid, lwa)),
        ("jacobian", lambda: arm.jacobian(q)),
        ("gravity raw", lambda: pin.computeGeneralizedGravity(model, data, q)),
        ("gravity", lambda: arm.gravity(q)),
        ("aba raw", lambda: pin.aba(model, data, q, v, tau)),
        ("step transpose", lambda: ctrl.step(meas, ref, 1e-3)),
    ]
    out = bench_run.interleaved_us(cases, 1000, repeat)
    loop = bench_run.ideal_loop(name, arm, q)
    duration = 1.0
    try:
        (t,) = bench_run.median_s(
            max(1, repeat // 2), lambda: bench_run.library_run(loop, duration)
        )
        out["closed loop ×RT"] = duration / t
    except ts.SimulationError:
        out["closed loop ×RT"] = math.nan
    case = bench_identify.kinematics_case(arm)
    out["parameters"] = len(case.fit().names)
    (t_fit,) = bench_run.median_s(max(1, repeat // 2), case.fit)
    out["identify 300 poses [ms]"] = t_fit * 1e3
    return out


COLUMNS = (
    "jacobian raw",
    "jacobian",
    "gravity raw",
    "gravity",
    "aba raw",
    "step transpose",
    "closed loop ×RT",
    "parameters",
    "identify 300 poses [ms]",
)


def joints_table(chain: list[int], repeat: int) -> None:
    """Markdown table: one row per arm, sorted by the number of joints."""
    print("| arm | joints | " + " | ".join(COLUMNS) + " |")
    print("|:---|---:|" + "---:|" * len(COLUMNS))
    for name, arm, q in arm_set(chain):
        c = joint_costs(name, arm, q, repeat)
        cells = [f"{c[k]:.3g}" if k != "parameters" else str(c[k]) for k in COLUMNS]
        print(f"| {name} | {arm.nv} | " + " | ".join(cells) + " |", flush=True)


def sweep_specs(n: int) -> list[ts.RunSpec]:
    """``n`` runs of the PMDC paper case (1 s, 10 kHz physics): J⁻¹ and Jᵀ, ε = 2 %, seeds."""
    return ts.sweep_grid(
        mapping=["inverse", "transpose"],
        link_error=0.02,
        seed=range(n // 2),
        duration=1.0,
        gains=(2000.0, 10000.0, 100.0),
    )


def sweep_table(sizes: list[int], repeat: int) -> None:
    """Markdown table: median wall time of ``repeat`` sweeps per size on each backend."""
    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    cluster = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    )
    client = Client(cluster)
    client.submit(sum, [1]).result()
    startup = time.perf_counter() - t0
    print(
        f"\nsweep of the PMDC paper case (1 s per run, 10 kHz physics); LocalCluster start-up "
        f"{startup:.2f} s (not included); medians of {repeat}; "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print(
        "| runs | serial [s] | 2 processes [s] | LocalCluster 2 workers [s] | "
        "speed-up processes | speed-up LocalCluster | one run inside: serial / processes / "
        "LocalCluster [ms] |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    try:
        ts.sweep(sweep_specs(2), out=None, scheduler=client, progress=False)  # warm the workers
        for n in sizes:
            specs = sweep_specs(n)
            times: list[list[float]] = [[], [], []]
            per_run: list[list[float]] = [[], [], []]
            for _ in range(repeat):  # backends interleaved: a load burst hits all alike
                for j, scheduler in enumerate(("serial", None, client)):
                    t0 = time.perf_counter()
                    res = ts.sweep(specs, out=None, scheduler=scheduler, workers=2, progress=False)
                    times[j].append(time.perf_counter() - t0)
                    per_run[j].append(statistics.mean(res.column("wall_time")))
            serial, procs, dask = (statistics.median(t) for t in times)
            inside = " / ".join(f"{statistics.median(w) * 1e3:.0f}" for w in per_run)
            print(
                f"| {len(specs)} | {serial:.2f} | {procs:.2f} | {dask:.2f} | "
                f"{serial / procs:.2f} | {serial / dask:.2f} | {inside} |",
                flush=True,
            )
    finally:
        client.close()
        cluster.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chain", type=int, nargs="*", default=[2, 4, 8, 16, 32, 64])
    parser.add_argument("--sweep", type=int, nargs="*", default=[8, 32, 128, 512])
    parser.add_argument("--repeat", type=int, default=5, help="repeats per per-call measure")
    parser.add_argument("--sweep-repeat", type=int, default=3, help="repeats per sweep size")
    args = parser.parse_args()
    print(bench_run.machine())
    print(f"taskspace {ts.__version__}, pinocchio {pin.__version__}, numpy {np.__version__}")
    joints_table(args.chain, args.repeat)
    if args.sweep:
        sweep_table(args.sweep, args.sweep_repeat)


if __name__ == "__main__":
    main()
