"""Watch the paper's two-link arm live in meshcat, then replay the run (runs headless too)."""

from __future__ import annotations

import argparse
import os

import taskspace as ts


def main(argv: list[str] | None = None) -> ts.Result:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, help="simulated time [s] (2, quick: 0.5)")
    parser.add_argument("--speed", type=float, help="replay speed, 1 = real time (4, quick: 10)")
    parser.add_argument("--open", action="store_true", help="open the page in a web browser")
    parser.add_argument("--wait", action="store_true", help="keep the page up until Enter")
    parser.add_argument("--quick", action="store_true", help="a 0.5 s run, fast replay (for tests)")
    args = parser.parse_args(argv)
    quick = args.quick or os.environ.get("TASKSPACE_QUICK") == "1"
    duration = (0.5 if quick else 2.0) if args.duration is None else args.duration  # [s]
    speed = (10.0 if quick else 4.0) if args.speed is None else args.speed

    arm = ts.Arm.two_link()  # l1 = 1 m, l2 = 0.5 m, m1 = 2 kg, m2 = 1 kg
    plant = ts.Plant(arm, motors=[ts.DCMotor.paper_default()] * arm.nv)
    # gains: kp [1/s²], ki [1/s³], kd [1/s] on the task error
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp=2000.0, ki=10000.0, kd=100.0), mapping="transpose")
    traj = ts.trajectories.paper_two_link()
    q0 = ts.trajectories.paper_two_link_start_q()

    # The server listens on 127.0.0.1 only; no browser is needed for the script to run.
    with ts.MeshcatViewer(arm, open=args.open) as viewer:
        print(f"meshcat: open {viewer.url} to watch")
        viewer.set_path([traj.sample(t).x for t in traj_times(duration)])
        res = ts.simulate(plant, ctrl, traj, duration=duration, dt=1e-3, q0=q0, viewer=viewer)
        print(f"max task error {res.max_error():.3g} m, rms {res.rms_error():.3g} m")
        viewer.play(res, speed=speed)
        if args.wait:
            input("press Enter to stop the viewer ")
    return res


def traj_times(duration: float, n: int = 200) -> list[float]:
    """Sample times [s] to draw the desired path."""
    return [duration * k / (n - 1) for k in range(n)]


if __name__ == "__main__":
    main()
