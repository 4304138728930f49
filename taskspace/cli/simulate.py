"""``taskspace simulate``: one arm, one mapping, along a circle, line or fixed target."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ControlWarning, SimulationError
from ._arm import add_arm_options, load_arm
from ._common import (
    MAPPING_CHOICES,
    PROG,
    TRAJECTORY_CHOICES,
    HelpFormatter,
    Subparsers,
    add_joint_damping_option,
    add_limits_option,
    add_motors_option,
    add_output_options,
    add_placement_std_option,
    out_dir,
    output_path,
    show_progress,
    warn_large_link_errors,
)
from ._paths import default_trajectory, start_configuration, warn_unreachable

if TYPE_CHECKING:
    from ..arm import Arm
    from ..controller import TaskSpaceController
    from ..motor import DCMotor
    from ..pid import PID
    from ..result import Result
    from ..viewer import MeshcatViewer

SIMULATE_EPILOG = """\
examples:
  taskspace simulate --two-link --out results/two_link
  taskspace simulate --example ur5 --mapping transpose --trajectory circle --out results/ur5
  taskspace simulate --urdf my_arm.urdf --ee tool0 --task position --motors on --out results/mine

writes into --out:
  NAME.npz   every time series (load with taskspace.Result.load)
  NAME.csv   the same as a table, one row per control period: t, q0.., v0.., x0..,
             x_des0.., error0.., torque0.., voltage0.., current0.., det_j, ...
  NAME.png   task position and error, joint angles, torques or voltages and currents
"""


def add_parser(subparsers: Subparsers) -> argparse.ArgumentParser:
    """Add ``taskspace simulate`` to ``subparsers``; return its parser."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate one arm with one mapping along a circle, line or fixed target",
        description="Simulate task-space control of an arm: PID on the task error, mapped to the "
        "joints by --mapping, plus gravity compensation. Gains come from taskspace.gains.suggest "
        "(override with --kp/--ki/--kd). The path starts where the arm starts. Writes NAME.npz, "
        "NAME.csv and NAME.png into --out.",
        epilog=SIMULATE_EPILOG,
        formatter_class=HelpFormatter,
    )
    add_arm_options(p)
    _add_run_options(p)
    add_motors_option(p)
    add_placement_std_option(p, 0.0)
    p.add_argument("--seed", type=int, default=0, help="seed of the link errors (%(default)s)")
    _add_gain_options(p)
    add_joint_damping_option(p)
    add_limits_option(p)
    _add_viewer_options(p)
    add_output_options(p, "simulate")
    p.set_defaults(func=run)
    return p


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """--mapping, --trajectory, --size, --duration, --dt, --max-samples."""
    p.add_argument(
        "--mapping",
        choices=MAPPING_CHOICES,
        default="transpose",
        help="task-to-joint mapping: inverse J⁻¹ (square J only), pinv, dls (damped), "
        "transpose Jᵀ (default)",
    )
    p.add_argument(
        "--trajectory",
        choices=TRAJECTORY_CHOICES,
        default="circle",
        help="circle of radius --size through the start, line of length --size, or a "
        "fixed target --size away; line and fixed head towards the base (default circle)",
    )
    p.add_argument(
        "--size",
        type=float,
        default=0.05,
        help="circle radius / line length / step [m] (%(default)s)",
    )
    p.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (%(default)s)")
    p.add_argument("--dt", type=float, default=1e-3, help="control period [s] (%(default)s)")
    p.add_argument(
        "--max-samples",
        type=int,
        default=None,
        metavar="N",
        help="most samples duration/dt + 1 to log (default 2000000: 33 min at 1 kHz); a longer "
        "run is refused before anything is allocated",
    )


def _add_gain_options(p: argparse.ArgumentParser) -> None:
    """--bandwidth for gains.suggest and the --kp/--ki/--kd overrides."""
    p.add_argument(
        "--bandwidth", type=float, default=10.0, help="ω [rad/s] for gains.suggest (%(default)s)"
    )
    p.add_argument("--kp", type=float, help="override K_P (N/m with transpose, N·m/rad otherwise)")
    p.add_argument(
        "--ki", type=float, help="override K_I (N/(m·s) with transpose, N·m/(rad·s) otherwise)"
    )
    p.add_argument(
        "--kd", type=float, help="override K_D (N·s/m with transpose, N·m·s/rad otherwise)"
    )


def _add_viewer_options(p: argparse.ArgumentParser) -> None:
    """--meshcat and --meshcat-wait."""
    p.add_argument(
        "--meshcat", action="store_true", help="show the run live in meshcat (prints the URL)"
    )
    p.add_argument(
        "--meshcat-wait",
        choices=("auto", "yes", "no"),
        default="auto",
        help="after a --meshcat run, keep the viewer open replaying the run until Ctrl-C: "
        "yes, no, or auto (default: yes when stdin is a terminal)",
    )


def run(args: argparse.Namespace) -> int:
    """Simulate one run; write NAME.npz, NAME.csv and NAME.png into ``--out``. Exit code 0."""
    from ..motor import DCMotor
    from ..plant import Plant
    from ..simulate import simulate

    out = out_dir(args.out)
    stem = output_path(out, args.name)
    arm = load_arm(args)
    warn_large_link_errors(arm, args.placement_std)
    true_arm = (
        arm.with_link_errors(std=args.placement_std, seed=args.seed) if args.placement_std else arm
    )
    motors = [DCMotor.paper_default()] * arm.nv if args.motors == "on" else None
    pid = _pid(args, arm, motors)
    q0 = start_configuration(arm)
    ctrl = _controller(args, arm, motors, pid, q0)
    x0 = true_arm.task_position(q0)
    traj = default_trajectory(args.trajectory, arm, x0, args.size, args.duration, q0)
    warn_unreachable(arm, traj, args.duration)
    viewer = _viewer(arm) if args.meshcat else None
    try:
        res = simulate(
            Plant(true_arm, motors),
            ctrl,
            traj,
            duration=args.duration,
            dt=args.dt,
            q0=q0,
            viewer=viewer,
            progress=show_progress(args),
            max_samples=args.max_samples,
        )
        if viewer is not None:
            _keep_viewer_open(viewer, res, args.meshcat_wait)
    finally:
        if viewer is not None:
            viewer.close()
    files = [res.save(stem.with_suffix(".npz")), res.to_csv(stem.with_suffix(".csv"))]
    res.plot(stem.with_suffix(".png"))
    files.append(stem.with_suffix(".png"))
    summary = f"{'PMDC motors' if motors else 'torque drive'}, {pid!r}"
    return _report(res, arm, args.mapping, summary, files)


def _report(res: Result, arm: Arm, mapping: str, drive: str, files: list[Path]) -> int:
    """Print the run's summary, errors, verdict and files; SimulationError if it diverged."""
    print(f"arm {arm.name}, ee {arm.ee}, task {arm.task}, mapping {mapping}, {drive}")
    print(
        f"peak error {res.max_error():.4g}, RMS error {res.rms_error():.4g}, "
        f"final error {res.error_norm[-1]:.4g} (task units: m, rad)"
    )
    verdict = res.verdict()
    print(f"status: {verdict.status} — {verdict.message}")
    for f in files:
        print(f"wrote {f}")
    if verdict.status == "diverged":  # the files are kept; the exit status says it failed
        raise SimulationError(f"the run {verdict.message} (its files were written)")
    return 0


def _controller(
    args: argparse.Namespace, arm: Arm, motors: list[DCMotor] | None, pid: PID, q0: np.ndarray
) -> TaskSpaceController:
    """The controller of --mapping with ``pid``, --joint-damping (default: gains.joint_damping
    at ``q0``) and the joint limits unless --no-limits."""
    from .. import gains
    from ..controller import TaskSpaceController

    damping = (
        gains.joint_damping(arm, args.dt, q0, motors=motors, pid=pid, mapping=args.mapping)
        if args.joint_damping is None
        else args.joint_damping
    )
    return TaskSpaceController(
        arm, pid, mapping=args.mapping, joint_damping=damping, limits=not args.no_limits
    )


def _pid(args: argparse.Namespace, arm: Arm, motors: list[DCMotor] | None) -> PID:
    """The PID: gains.suggest for the arm, mapping, motors and --bandwidth; --kp/--ki/--kd
    override single gains (a lowered bandwidth is reported in command-line terms)."""
    from .. import gains
    from ..pid import PID

    with warnings.catch_warnings():  # said below in CLI terms (--bandwidth, --dt)
        warnings.filterwarnings("ignore", "gains.suggest: bandwidth", ControlWarning)
        pid = gains.suggest(arm, args.mapping, motors=motors, dt=args.dt, bandwidth=args.bandwidth)
    if args.kp is None or args.ki is None or args.kd is None:
        _warn_lowered_bandwidth(arm, args.mapping, pid, motors, args.bandwidth, args.dt)
    if args.kp is None and args.ki is None and args.kd is None:
        return pid
    return PID(
        pid.kp if args.kp is None else args.kp,
        pid.ki if args.ki is None else args.ki,
        pid.kd if args.kd is None else args.kd,
    )


def _warn_lowered_bandwidth(
    arm: Arm, mapping: str, pid: PID, motors: list[DCMotor] | None, bandwidth: float, dt: float
) -> None:
    """Say so when gains.suggest had to lower ω below --bandwidth (sampling / motor limits)."""
    from ..gains import task_modes

    modes = task_modes(arm, mapping, motors=motors)
    kp = np.broadcast_to(np.asarray(pid.kp, dtype=float), (arm.task_dim,))
    used = min(float(np.sqrt(kp[b[0]] * lo)) for b, lo in zip(modes.blocks, modes.low, strict=True))
    if used < 0.999 * bandwidth:
        print(
            f"{PROG}: warning: --bandwidth {bandwidth:g} rad/s lowered to {used:.3g} rad/s by "
            f"gains.suggest: with --dt {dt:g} s the fastest mode of this arm and mapping would "
            "be unstable (λ_peak k_d dt ≤ 1"
            + (", and ω L/R ≤ 0.3 for the motors" if motors else "")
            + "); a smaller --dt allows more, or set --kp/--ki/--kd",
            file=sys.stderr,
        )


def _keep_viewer_open(viewer: MeshcatViewer, res: Result, wait: str) -> None:
    """After the run: replay it in the viewer until Ctrl-C (``--meshcat-wait``)."""
    if wait == "no" or (wait == "auto" and not sys.stdin.isatty()):
        print("meshcat: run finished, viewer closed (--meshcat-wait yes keeps it open)")
        return
    print(f"meshcat: run finished; replaying it at {viewer.url}, Ctrl-C to close", flush=True)
    try:
        while True:
            viewer.play(res)
    except KeyboardInterrupt:
        print("meshcat: closed")


def _viewer(arm: Arm) -> MeshcatViewer:
    from ..viewer import MeshcatViewer

    viewer = MeshcatViewer(arm)
    print(f"meshcat: open {viewer.url} in a browser", flush=True)
    return viewer
