"""Wall-clock overhead of a live MeshcatViewer on simulate(): the paper case and the UR5.

Prints, for each case, the median run time without a viewer, with one, and the
overhead fraction (t_viewer - t_plain) / t_plain, and the share of the viewer runs
spent inside ``viewer.update`` (the direct cost, less noisy on a busy machine). simulate() calls
``viewer.update`` every 1/30 s of simulated time; the viewer draws at most 30
frames per wall-clock second and returns at once otherwise.

    python benchmarks/viewer_overhead.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import taskspace as ts


def case_paper() -> tuple[ts.Plant, ts.TaskSpaceController, object, np.ndarray, ts.Arm]:
    arm = ts.Arm.two_link()
    plant = ts.Plant(arm, motors=[ts.DCMotor.paper_default()] * arm.nv)
    ctrl = ts.TaskSpaceController(
        arm, ts.PID(kp=2000.0, ki=10000.0, kd=100.0), mapping="transpose"
    )  # kp [1/s²], ki [1/s³], kd [1/s]
    traj = ts.trajectories.paper_two_link()
    return plant, ctrl, traj, ts.trajectories.paper_two_link_start_q(), arm


def case_ur5() -> tuple[ts.Plant, ts.TaskSpaceController, object, np.ndarray, ts.Arm]:
    arm = ts.Arm.from_example("ur5")
    q0 = np.array([0.3, -1.2, 1.5, -0.8, 1.2, 0.0])
    x0 = arm.task_position(q0)
    plant = ts.Plant(arm)
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp=400.0, ki=0.0, kd=40.0), mapping="transpose")
    return plant, ctrl, x0 + np.array([0.05, -0.05, 0.05]), q0, arm


def timed(case: tuple, duration: float, viewer: object | None) -> float:
    plant, ctrl, traj, q0, _ = case
    start = time.perf_counter()
    ts.simulate(plant, ctrl, traj, duration=duration, dt=1e-3, q0=q0, viewer=viewer)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0, help="simulated time [s]")
    args = parser.parse_args()
    for name, make in (("paper two-link, motors", case_paper), ("UR5, torque", case_ur5)):
        case = make()
        with ts.MeshcatViewer(case[4]) as viewer:
            inside = [0.0]
            update = viewer.update

            def clocked(*a: object, _update=update, _inside=inside) -> bool:
                start = time.perf_counter()
                try:
                    return _update(*a)
                finally:
                    _inside[0] += time.perf_counter() - start

            viewer.update = clocked  # type: ignore[method-assign]
            timed(case, 0.2, viewer)  # warm up both paths
            inside[0] = 0.0
            plain, live = [], []
            for _ in range(args.repeats):  # interleaved, so drifts hit both alike
                plain.append(timed(case, args.duration, None))
                live.append(timed(case, args.duration, viewer))
        t0, t1 = statistics.median(plain), statistics.median(live)
        print(
            f"{name:24s} {args.duration:.1f} s simulated: plain {t0:.3f} s, "
            f"with viewer {t1:.3f} s, overhead {(t1 - t0) / t0:+.1%}; time inside "
            f"viewer.update {inside[0] / sum(live):.1%} of the viewer runs"
        )


if __name__ == "__main__":
    main()
