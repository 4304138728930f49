"""The ``taskspace`` command line: ``paper``, ``simulate``, ``compare``, ``identify``, ``sweep``.

Every command writes its files under the folder given by ``--out`` and nowhere else.
Errors are one line on stderr, ``taskspace: error: <what is wrong and how to fix it>``,
without a traceback. Exit codes: 0 success; 2 a usage error (bad option or value, missing
or malformed input file, unknown example robot or frame, a mapping the task cannot use,
an output name that would escape ``--out``, an ``--out`` that cannot be created); 1 a
failure of the run itself (simulation diverged, data that cannot determine the parameters,
a file that cannot be written, every mapping of ``compare`` refused).
Progress bars go to stderr, only when it is a terminal and ``--quiet`` is not given.
``python -m taskspace`` runs the same program.
"""

from __future__ import annotations

import argparse
import csv
import glob
import os
import re
import sys
import textwrap
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import (
    ControlWarning,
    ExampleNotFoundError,
    FrameNotFoundError,
    IdentificationError,
    SimulationError,
    SingularJacobianError,
    TaskspaceError,
    UrdfError,
    ViewerError,
)
from ._paths import default_trajectory, start_configuration, warn_unreachable

PROG = "taskspace"
RUNTIME_ERRORS = (SimulationError, IdentificationError, SingularJacobianError, ViewerError)
"""Errors of the run itself (exit code 1); every other :class:`TaskspaceError` is a usage
error (exit code 2): something on the command line or in an input file must change."""
MAPPING_CHOICES = ("inverse", "pinv", "dls", "transpose")
TASK_CHOICES = ("xy", "position", "pose")
TRAJECTORY_CHOICES = ("circle", "line", "fixed")

EPILOG = """\
examples:
  taskspace paper --out results/paper
  taskspace simulate --example ur5 --mapping transpose --trajectory circle --out results/ur5
  taskspace simulate --urdf my_arm.urdf --ee tool0 --task position --out results/mine
  taskspace compare --example panda --out results/compare
  taskspace identify --two-link --csv samples.csv --out results/identified
  taskspace sweep --mapping inverse transpose --link-error 0 0.02 0.05 --seeds 10 --out results

Run `taskspace COMMAND --help` for the options of one command.
"""


PAPER_EPILOG = """\
examples:
  taskspace paper --out results/                  # l2 = 5 m and 0.5 m
  taskspace paper --out results/ --l2 0.5 --save-results

writes into --out:
  fig5_desired_x1_l2_*.png ... fig10_inverse_vs_transpose_l2_*.png   Figs. 5-10 per l2
  paper_table.md, paper_table.csv     peak and RMS tracking error of every run
  run_*.npz                           every run (with --save-results; taskspace.Result.load)
"""

SIMULATE_EPILOG = """\
examples:
  taskspace simulate --two-link --out results/two_link
  taskspace simulate --example ur5 --mapping transpose --trajectory circle --out results/ur5
  taskspace simulate --urdf my_arm.urdf --ee tool0 --task position --motors --out results/mine

writes into --out:
  NAME.npz   every time series (load with taskspace.Result.load)
  NAME.csv   the same as a table, one row per control period: t, q0.., v0.., x0..,
             x_des0.., error0.., torque0.., voltage0.., current0.., det_j, ...
  NAME.png   task position and error, joint angles, torques or voltages and currents
"""

COMPARE_EPILOG = """\
examples:
  taskspace compare --example panda --out results/compare
  taskspace compare --two-link --mappings inverse transpose --out results/compare

writes into --out:
  NAME.md, NAME.csv   one row per mapping (a refused mapping is reported, not fatal)
"""

IDENTIFY_EPILOG = """\
examples:
  taskspace identify --two-link --csv samples.csv --out results/identified
  taskspace identify --example ur5 --csv ur5_samples.csv --out results/ur5 --name ur5_fit

writes into --out:
  NAME.urdf          the identified arm (load with taskspace.Arm.from_urdf)
  NAME_report.txt    estimates, standard errors, rank, condition number, residual RMS
"""

SWEEP_EPILOG = """\
examples:
  taskspace sweep --link-error 0 0.02 0.05 --seeds 5 --duration 1 --out results/sweep
  taskspace sweep --mapping inverse transpose --kp 1000 2000 --ki 4000 10000 --kd 100 \\
                  --out results/gains
  taskspace sweep --arm ur5 --mapping dls transpose --noise 0 1e-4 --out results/ur5

writes into --out:
  NAME.jsonl   one row per finished run (rerun the same command to resume)
  NAME.png     tracking error against link error per mapping (unless --no-plot)
"""


def _describe_sweep(p: argparse.ArgumentParser) -> None:
    """Examples and outputs in ``taskspace sweep``'s --help (option helps: sweep_cli.py)."""
    p.epilog = SWEEP_EPILOG
    p.formatter_class = _HelpFormatter
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``taskspace sweep``: check the arm first (a bad name is a usage error), then run."""
    from ..studies.sweep_run import nominal_arm, start_and_path
    from .sweep import run_sweep_command, specs_from_args

    args.quiet = not _progress(args)  # no bar unless stderr is a terminal
    _make_out(args.out)  # a path that cannot be a folder: a one-line usage error
    _positive_option("--duration", args.duration)
    _positive_option("--dt", args.dt)
    try:
        specs = specs_from_args(args)
        spec = specs[0].resolved()
        arm = nominal_arm(spec)  # raises for an unknown --arm, --ee or --task, before any run
        start_and_path(spec, arm)  # --trajectory paper on another arm
    except TaskspaceError as err:  # in command-line terms: RunSpec.link_error -> --link-error
        raise UsageError(
            re.sub(r"RunSpec\.(\w+)", lambda m: "--" + m[1].replace("_", "-"), str(err))
            .replace("trajectory='", "--trajectory '")
            .replace("'circle' or 'hold'", "circle or hold")
        ) from err
    if "inverse" in args.mapping and arm.task_dim != arm.nv:
        raise UsageError(
            f"--mapping inverse needs a square Jacobian; arm {arm.name} with task {spec.task} "
            f"has J {arm.task_dim}x{arm.nv}: drop inverse, or choose a task with {arm.nv} rows"
        )
    if arm.task_dim > arm.nv:  # once here, not once per run (runs in workers cannot show it)
        from ..controller import _underactuated_message

        warnings.warn(_underactuated_message(arm), ControlWarning, stacklevel=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ControlWarning)
        return run_sweep_command(args)


class UsageError(Exception):
    """A command-line mistake: reported with exit code 2."""


class _HelpFormatter(argparse.HelpFormatter):
    """Wrap prose lines of descriptions and epilogs; keep indented lines (examples) as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        lines = []
        for line in text.splitlines():
            if not line.strip() or line.startswith(" "):
                lines.append(indent + line)
            else:
                lines.append(
                    textwrap.fill(line, width, initial_indent=indent, subsequent_indent=indent)
                )
        return "\n".join(lines)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``taskspace: error: ...; see `taskspace CMD --help```."""

    def error(self, message: str) -> Any:  # argparse's signature is NoReturn
        self.exit(2, f"{PROG}: error: {message}; see `{self.prog} --help`\n")


# --------------------------------------------------------------------------- paths
def _out_dir(value: str) -> Path:
    """The resolved ``--out`` folder (created)."""
    out = _make_out(value)
    _refuse_links_out(out, out.iterdir())
    return out


def _make_out(value: str) -> Path:
    """Create the ``--out`` folder; a path that cannot be a folder is a usage error."""
    out = Path(value).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {value!r} exists and is not a folder; pick a folder name")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UsageError(
            f"--out {value!r}: cannot create this folder ({err.strerror or err}: "
            f"{err.filename or value}); give a folder path you can write to, e.g. --out results"
        ) from err
    return out


def _refuse_links_out(out: Path, paths: Iterable[Path]) -> None:
    """Refuse symbolic links in ``out`` that lead outside it (writing would follow them)."""
    for path in paths:
        if path.is_symlink() and not path.resolve().is_relative_to(out):
            raise UsageError(
                f"{str(path)!r} is a symbolic link to {str(path.resolve())!r}, outside --out "
                f"{str(out)!r}; outputs would be written through it: remove it or pick "
                "another --out"
            )


def output_path(out: Path, name: str) -> Path:
    """``out / name`` resolved; refuse a name that leaves ``out`` (``../``, absolute paths).

    Also refused: an existing ``name.*`` that is a symbolic link leading outside ``out``.
    """
    target = (out / name).resolve()
    if target == out or not target.is_relative_to(out):
        raise UsageError(
            f"output name {name!r} would write outside --out {str(out)!r}; "
            "give a plain file name such as 'run' (no '..', no absolute path)"
        )
    target.parent.mkdir(parents=True, exist_ok=True)
    _refuse_links_out(out, target.parent.glob(glob.escape(target.name) + ".*"))
    return target


def _input_file(value: str, what: str) -> Path:
    path = Path(value).expanduser()
    if path.is_dir():
        raise UsageError(f"{what} {value!r} is a folder; give the file inside it")
    if not path.is_file():
        raise UsageError(
            f"{what} {value!r} does not exist (relative to {str(Path.cwd())!r}); check the path"
        )
    return path


# --------------------------------------------------------------------------- the arm
def _add_arm_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("the arm (choose one)")
    src = g.add_mutually_exclusive_group()
    src.add_argument("--urdf", metavar="PATH", help="URDF file of the arm (use with --ee)")
    src.add_argument(
        "--example",
        metavar="NAME",
        help="a robot shipped by example-robot-data, e.g. ur5, panda (list: `taskspace examples`)",
    )
    src.add_argument(
        "--two-link",
        action="store_true",
        help="the paper's planar two-link arm (task xy); sizes from --l1, --l2",
    )
    g.add_argument(
        "--ee", metavar="FRAME", help="end-effector frame (default: the robot's tool frame)"
    )
    g.add_argument(
        "--task",
        choices=TASK_CHOICES,
        default=None,
        help="what is controlled: xy (planar X1, X2), position (3 rows), pose (position + "
        "orientation, 6 rows); default position (xy for --two-link)",
    )
    g.add_argument(
        "--l1", type=float, default=1.0, help="two-link: first link length [m] (%(default)s)"
    )
    g.add_argument(
        "--l2", type=float, default=0.5, help="two-link: second link length [m] (%(default)s)"
    )


def _load_arm(args: argparse.Namespace, default_example: str | None = None) -> Any:
    from ..arm import Arm

    if args.two_link:
        return Arm.two_link(l1=args.l1, l2=args.l2, task=args.task)
    if args.urdf:
        path = _input_file(args.urdf, "--urdf")
        try:
            arm = Arm.from_urdf(path, ee=args.ee, task=args.task)
        except UrdfError as err:
            if args.ee is None and "every joint would be locked" in str(err):
                raise UsageError(
                    f"{err} (without --ee the end effector is the URDF's last link); pass --ee "
                    "with a link at the tip of a chain: "
                    f"{', '.join(_tip_links(path)) or '(none found)'}"
                ) from err
            raise
        if args.ee is None:
            print(f"end effector: {arm.ee} (the URDF's last link; choose another with --ee)")
        return arm
    name = args.example or default_example
    if name is None:
        raise UsageError("choose the arm: --urdf PATH --ee FRAME, --example NAME or --two-link")
    return Arm.from_example(name, ee=args.ee, task=args.task)


def _tip_links(path: Path) -> list[str]:
    """Links at the tip of a chain (no child frame) that at least one joint moves."""
    import pinocchio as pin

    try:
        model = pin.buildModelFromUrdf(str(path))
    except Exception:  # the loader's own error was reported already
        return []
    parents = {f.parentFrame for f in model.frames}
    return [
        f.name
        for i, f in enumerate(model.frames)
        if f.type == pin.BODY and f.parentJoint > 0 and i not in parents
    ]


# --------------------------------------------------------------------------- commands
def _progress(args: argparse.Namespace) -> bool:
    """Show progress bars? Not with ``--quiet``, nor when stderr is not a terminal."""
    return not args.quiet and _stderr_is_terminal()


def _stderr_is_terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False


def cmd_paper(args: argparse.Namespace) -> int:
    from ..studies.paper import run_paper_study

    out = _out_dir(args.out)
    study = run_paper_study(
        out,
        l2_values=args.l2,
        duration=args.duration,
        hold=args.hold,
        dt=args.dt,
        save_results=args.save_results,
        progress=_progress(args),
    )
    print(study.to_markdown())
    print(f"wrote {len(study.files)} files to {out}")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from .. import gains
    from ..controller import TaskSpaceController
    from ..motor import DCMotor
    from ..pid import PID
    from ..plant import Plant
    from ..simulate import simulate

    out = _out_dir(args.out)
    stem = output_path(out, args.name)
    arm = _load_arm(args)
    _warn_large_link_errors(arm, args.link_errors)
    true_arm = (
        arm.with_link_errors(std=args.link_errors, seed=args.seed) if args.link_errors else arm
    )
    motors = [DCMotor.paper_default()] * arm.nv if args.motors else None
    pid = gains.suggest(arm, args.mapping, motors=motors, dt=args.dt, bandwidth=args.bandwidth)
    if args.kp is None or args.ki is None or args.kd is None:
        _warn_lowered_bandwidth(arm, args.mapping, pid, motors, args.bandwidth, args.dt)
    if args.kp is not None or args.ki is not None or args.kd is not None:
        pid = PID(
            pid.kp if args.kp is None else args.kp,
            pid.ki if args.ki is None else args.ki,
            pid.kd if args.kd is None else args.kd,
        )
    q0 = start_configuration(arm)
    damping = (
        gains.joint_damping(arm, args.dt, q0, motors=motors, pid=pid, mapping=args.mapping)
        if args.joint_damping is None
        else args.joint_damping
    )
    ctrl = TaskSpaceController(arm, pid, mapping=args.mapping, gravity=True, joint_damping=damping)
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
            progress=_progress(args),
        )
        if viewer is not None:
            _keep_viewer_open(viewer, res, args.meshcat_wait)
    finally:
        if viewer is not None:
            viewer.close()
    files = [res.save(stem.with_suffix(".npz")), res.to_csv(stem.with_suffix(".csv"))]
    res.plot(stem.with_suffix(".png"))
    files.append(stem.with_suffix(".png"))
    print(
        f"arm {arm.name}, ee {arm.ee}, task {arm.task}, mapping {args.mapping}, "
        f"{'PMDC motors' if motors else 'torque drive'}, {pid!r}"
    )
    print(
        f"peak error {res.max_error():.4g}, RMS error {res.rms_error():.4g}, "
        f"final error {res.error_norm[-1]:.4g} (task units: m, rad)"
    )
    for f in files:
        print(f"wrote {f}")
    return 0


def _warn_lowered_bandwidth(
    arm: Any, mapping: str, pid: Any, motors: Any, bandwidth: float, dt: float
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


def _keep_viewer_open(viewer: Any, res: Any, wait: str) -> None:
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


def _viewer(arm: Any) -> Any:
    from ..viewer import MeshcatViewer

    viewer = MeshcatViewer(arm)
    print(f"meshcat: open {viewer.url} in a browser", flush=True)
    return viewer


def cmd_compare(args: argparse.Namespace) -> int:
    from ..studies.compare import COLUMNS

    out = _out_dir(args.out)
    stem = output_path(out, args.name)
    arm = _load_arm(args, default_example="ur5")
    _positive_option("--duration", args.duration)
    _positive_option("--dt", args.dt)
    mappings = args.mappings
    if mappings is None:  # default: every mapping the task's Jacobian admits
        mappings = [m for m in MAPPING_CHOICES if m != "inverse" or arm.task_dim == arm.nv]
        if "inverse" not in mappings:
            print(
                f"inverse: not applicable, J is {arm.task_dim}x{arm.nv} (J⁻¹ needs a square "
                "J; not run; pass --mappings inverse ... to see the refusal)"
            )
    _warn_large_link_errors(arm, args.link_errors)
    with warnings.catch_warnings():  # one controller per mapping: say it once
        warnings.filterwarnings("once", category=ControlWarning)
        comp = _compare(args, arm, mappings)
    md = stem.with_suffix(".md")
    md.write_text(comp.to_markdown(), encoding="utf-8")
    path = stem.with_suffix(".csv")
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        for row in comp.rows:
            writer.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in row])
    print(comp.to_markdown())
    print(f"wrote {md}\nwrote {path}")
    if all(row.status.startswith("refused") for row in comp.rows):
        reasons = "; ".join(f"{row.mapping} {row.status}" for row in comp.rows)
        reasons = _cli_syntax(reasons).replace("--mapping ", "--mappings ")
        return _fail(1, f"no mapping ran: {reasons}")
    return 0


def _compare(args: argparse.Namespace, arm: Any, mappings: Sequence[str]) -> Any:
    from ..studies.compare import compare_mappings

    return compare_mappings(
        arm,
        mappings=mappings,
        q0=start_configuration(arm),
        duration=args.duration,
        dt=args.dt,
        link_error_std=args.link_errors,
        seed=args.seed,
        motors=args.motors,
        joint_damping=args.joint_damping,
        progress=_progress(args),
    )


def _warn_large_link_errors(arm: Any, std: float) -> None:
    """Warn when the --link-errors σ [m] exceeds the arm's median link length."""
    lengths = [float(np.linalg.norm(p.translation)) for p in arm.link_placements()]
    typical = float(np.median([v for v in lengths if v > 1e-9] or [np.inf]))
    if std > typical:
        warnings.warn(
            f"--link-errors {std:g} is an absolute σ [m] (and [rad]) larger than the typical "
            f"link length of {arm.name} ({typical:.3g} m, the median): the true arm is another "
            "robot, not a slightly wrong one; typical values are 0.001-0.01",
            UserWarning,
            stacklevel=2,
        )


def cmd_identify(args: argparse.Namespace) -> int:
    out = _out_dir(args.out)
    stem = output_path(out, args.name)
    from ..identify import kinematics, link_lengths
    from .identify import identify_samples, read_samples_csv

    q, x = read_samples_csv(_input_file(args.csv, "--csv"))
    arm = _load_arm(args)
    q = identify_samples(args, arm, q, x)
    if args.two_link:
        fit = link_lengths(q, x)
    else:
        fit = kinematics(arm, q, x)
    urdf = fit.arm.to_urdf(stem.with_suffix(".urdf"))
    report = stem.with_name(stem.name + "_report.txt")
    report.write_text(fit.summary() + "\n", encoding="utf-8")
    print(fit.summary())
    print(f"wrote {urdf}\nwrote {report}")
    return 0


# --------------------------------------------------------------------------- parser
JOINT_DAMPING_HELP = (
    "D [N·m·s/rad]: -D q̇ on the joint torques, damps a redundant arm's self-motion; "
    "default auto (taskspace.gains.joint_damping: 0 if the task has as many rows as the arm "
    "has joints, else min(1, 0.5 λ_min(M) / dt), stable on light arms such as so101)"
)


def _joint_damping_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--joint-damping", type=float, default=None, metavar="D", help=JOINT_DAMPING_HELP
    )


def _common(p: argparse.ArgumentParser, name: str) -> None:
    p.add_argument(
        "--out", required=True, metavar="DIR", help="folder for every file written (created)"
    )
    p.add_argument(
        "--name",
        default=name,
        help="base name of the output files inside --out (default %(default)s)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of the ``taskspace`` command."""
    from .. import __version__

    parser = _Parser(
        prog=PROG,
        description="Task-space control of serial robot arms (J⁻¹, pseudo-inverse, damped "
        "least squares, Jᵀ) on PMDC motors, built on Pinocchio.",
        epilog=EPILOG,
        formatter_class=_HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser(
        "paper",
        help="reproduce the paper's two-link study: Figs. 5-10 and a table of errors",
        description="Simulate the two-link arm of Fateh & Farhangfard (section 6) on PMDC motors "
        "with the paper's gains (set 1 and 2 with J⁻¹, set 2 with Jᵀ) and write Figs. 5-10 "
        "(PNG) and paper_table.md / .csv into --out. Takes about 4 s on 2 idle cores, "
        "5-11 s under load.",
        epilog=PAPER_EPILOG,
        formatter_class=_HelpFormatter,
    )
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the figures and tables")
    p.add_argument(
        "--l2",
        type=float,
        nargs="+",
        default=[5.0, 0.5],
        metavar="M",
        help="second link length(s) [m] (default: 5 0.5, the paper's 5 m and its likely "
        "meaning 0.5 m)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=5.0,
        help="duration of the desired motion [s] (%(default)s)",
    )
    p.add_argument(
        "--hold",
        type=float,
        default=1.0,
        help="extra simulated time at the end point [s] (%(default)s)",
    )
    p.add_argument("--dt", type=float, default=1e-3, help="control period [s] (%(default)s)")
    p.add_argument("--save-results", action="store_true", help="also write every run as .npz")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser(
        "simulate",
        help="simulate one arm with one mapping along a circle, line or fixed target",
        description="Simulate task-space control of an arm: PID on the task error, mapped to the "
        "joints by --mapping, plus gravity compensation. Gains come from taskspace.gains.suggest "
        "(override with --kp/--ki/--kd). The path starts where the arm starts. Writes NAME.npz, "
        "NAME.csv and NAME.png into --out.",
        epilog=SIMULATE_EPILOG,
        formatter_class=_HelpFormatter,
    )
    _add_arm_options(p)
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
        "--motors",
        action="store_true",
        help="drive every joint through a PMDC motor (DCMotor.paper_default) instead of "
        "ideal torques",
    )
    p.add_argument(
        "--link-errors",
        type=float,
        default=0.0,
        metavar="STD",
        help="σ [m] (and [rad]) of random placement errors of the true arm; the controller "
        "keeps the nominal one (an absolute σ; sweep's --link-error is relative)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the link errors (%(default)s)")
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
    _joint_damping_option(p)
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
    _common(p, "simulate")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser(
        "compare",
        help="compare J⁻¹, pinv, dls and Jᵀ on one arm near a singularity, with link errors",
        description="Run the four mappings on one arm (default ur5) along a path that passes "
        "near a singularity, the true arm having link errors the controller does not know. "
        "Tabulates "
        "peak/RMS error, peak joint speed, minimum manipulability and controller time per step "
        "into NAME.md and NAME.csv.",
        epilog=COMPARE_EPILOG,
        formatter_class=_HelpFormatter,
    )
    _add_arm_options(p)
    p.add_argument(
        "--mappings",
        nargs="+",
        choices=MAPPING_CHOICES,
        default=None,
        metavar="MAPPING",
        help="mappings to compare, among inverse pinv dls transpose (default all four; "
        "inverse only when J is square, i.e. the task has as many rows as the arm has joints)",
    )
    p.add_argument("--duration", type=float, default=4.0, help="simulated time [s] (%(default)s)")
    p.add_argument("--dt", type=float, default=1e-3, help="control period [s] (%(default)s)")
    p.add_argument(
        "--link-errors",
        type=float,
        default=0.005,
        metavar="STD",
        help="σ [m] (and [rad]) of the true arm's placement errors (%(default)s; an absolute "
        "σ, sweep's --link-error is relative)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the link errors (%(default)s)")
    p.add_argument("--motors", action="store_true", help="drive the joints through PMDC motors")
    _joint_damping_option(p)
    _common(p, "compare")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser(
        "identify",
        help="identify an arm's link parameters from measured joint angles and positions",
        description="Fit the arm's kinematic parameters to samples of joint angles and measured "
        "end-effector positions (least squares, paper section 3) and write the identified arm as "
        "NAME.urdf plus NAME_report.txt into --out. The CSV needs a header naming joint columns "
        "q0, q1, … [rad] and position columns x0, x1[, x2] [m], numbered from 0, one sample "
        "per line, e.g. (two-link, a true arm with L1 = 1.03 m, L2 = 0.49 m)\n"
        "  q0,q1,x0,x1\n  0.1,0.5,1.4293,0.3795\n"
        "Joint columns follow the joint order of the model, base to tip (the order of "
        "Arm.joint_names and of `taskspace simulate`'s q0, q1, … columns); a continuous "
        "joint takes one angle column, or give all nq configuration values (cos θ, sin θ "
        "per continuous joint). Positions are of the end-effector frame (--ee) in the world "
        "frame, which is the URDF's root (base) link frame; x0, x1, x2 = x, y, z (--task "
        "position, default) or x, y (--task xy). Orientation columns are not read, so --task "
        "pose is refused.\n"
        "With --two-link the link lengths of eq. (10) are fitted directly: q0 = q1 of the "
        "paper, the first link's angle from the x axis (X1, horizontal), q1 = q2, the second "
        "link's angle relative to the first; x0, x1 = X1, X2 = L1 cos q1 + L2 cos(q1 + q2), "
        "L1 sin q1 + L2 sin(q1 + q2) (eq. 6) in the vertical plane of motion. Otherwise the "
        "nominal arm (--urdf/--example) is corrected.",
        epilog=IDENTIFY_EPILOG,
        formatter_class=_HelpFormatter,
    )
    _add_arm_options(p)
    p.add_argument("--csv", required=True, metavar="PATH", help="the samples (see above)")
    _common(p, "identified")
    p.set_defaults(func=cmd_identify)

    from .sweep import add_sweep_parser

    _describe_sweep(add_sweep_parser(sub))

    p = sub.add_parser(
        "examples",
        help="list the example robots usable with --example",
        description="List the robots of example-robot-data that --example accepts.",
    )
    p.set_defaults(func=cmd_examples)
    return parser


def cmd_examples(args: argparse.Namespace) -> int:
    from ..description.examples import EXAMPLES

    for name in sorted(EXAMPLES):
        print(f"{name:28s} {EXAMPLES[name].description} (ee {EXAMPLES[name].ee_label})")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``taskspace``; returns the exit code (0 ok, 1 run failed, 2 usage).

    Set the environment variable ``TASKSPACE_TRACEBACK=1`` to get the Python traceback
    of an error instead of its one-line message.
    """
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 on a usage error
    if args.command is None:
        parser.print_help()
        return 2
    if "task" in args and args.command != "sweep" and args.task is None:
        args.task = "xy" if args.two_link else "position"
    problem = _number_problem(args)
    if problem:
        return _fail(2, problem)
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    """Run the command; turn errors into one line and an exit code."""
    if os.environ.get("TASKSPACE_TRACEBACK") == "1":
        return int(args.func(args))
    try:
        return int(args.func(args))
    except UsageError as err:
        return _fail(2, str(err))
    except TaskspaceError as err:
        message = _cli_syntax(str(err))
        return _fail(1 if isinstance(err, RUNTIME_ERRORS) else 2, message + _hint(err))
    except OSError as err:
        return _fail(1, f"{err.strerror or err} ({err.filename or 'file system'})")
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # a bug: still no traceback unless asked for
        return _fail(
            1,
            f"unexpected {type(err).__name__}: {err} -- this is a bug in taskspace; rerun with "
            "TASKSPACE_TRACEBACK=1 for the traceback and report it",
        )


def _cli_syntax(message: str) -> str:
    """Library spelling to command-line spelling: mapping='dls' -> --mapping dls."""
    message = re.sub(r"(mapping|task)='(\w+)'", r"--\1 \2", message)
    return re.sub(r"'(inverse|pinv|dls|transpose)'", r"\1", message)


def _hint(err: TaskspaceError) -> str:
    """What to change on the command line, for the errors whose message cannot say it."""
    if isinstance(err, ExampleNotFoundError):
        return " (`taskspace examples` lists the robots --example accepts)"
    if isinstance(err, FrameNotFoundError):
        return " -- pass one of these links with --ee"
    if type(err) is SimulationError:  # diverged (not a failed sweep)
        return (
            " -- on the command line: a smaller --dt (the physics substeps follow it), a "
            "lower --bandwidth or --kp/--ki/--kd, or a smaller --joint-damping"
        )
    if isinstance(err, SingularJacobianError):
        return " -- on the command line: --mapping dls or --mapping transpose"
    if isinstance(err, IdentificationError) and "lengths must be > 0" in str(err):
        return (
            " -- are the angles in radians and the columns in the model's joint order "
            "(q0 the first joint from the base)?"
        )
    return ""


def _show_warning(message: Warning | str, category: type[Warning], *_: Any, **__: Any) -> None:
    """Warnings as one ``taskspace: warning: ...`` line (no source file and line)."""
    line = "; ".join(p.strip().removeprefix("- ") for p in str(message).splitlines() if p.strip())
    print(f"{PROG}: warning: {_cli_syntax(line.replace(':; ', ': '))}", file=sys.stderr)


NUMBER_OPTIONS: tuple[tuple[str, bool, str], ...] = (
    # (option, zero allowed, what it is [unit]); checked for every command that has it
    ("--duration", False, "a number of seconds"),
    ("--dt", False, "a number of seconds"),
    ("--hold", True, "a number of seconds (the extra time at the end point; 0 for none)"),
    ("--l1", False, "a length [m]"),
    ("--l2", False, "a length [m]"),
    ("--size", False, "a length [m]"),
    ("--amplitude", False, "a length [m]"),
    ("--bandwidth", False, "an angular frequency [rad/s]"),
    ("--link-errors", True, "a σ [m] (0 for an exact true arm)"),
    ("--link-error", True, "a relative std (0.02 = 2 %)"),
    ("--noise", True, "a camera noise std [m]"),
    ("--kp", True, "a gain"),
    ("--ki", True, "a gain"),
    ("--kd", True, "a gain"),
    ("--joint-damping", True, "a damping D [N·m·s/rad]"),
    ("--seed", True, "a seed"),
    ("--first-seed", True, "a seed"),
    ("--seeds", False, "a count"),
    ("--workers", False, "a count"),
)


def _number_problem(args: argparse.Namespace) -> str | None:
    """The first numeric option that is NaN, infinite or out of range, as an error message."""
    for option, zero_ok, what in NUMBER_OPTIONS:
        value = getattr(args, option[2:].replace("-", "_"), None)
        for v in value if isinstance(value, list) else [value]:
            if v is None or (np.isfinite(v) and (v > 0 or (zero_ok and v == 0))):
                continue
            bound = "≥ 0" if zero_ok else "> 0"
            positive = "a positive number of seconds" if what == "a number of seconds" else None
            return (
                f"{option} must be {positive or f'{bound}, {what}'}, got {v:g}; see "
                f"`{PROG} {args.command} --help`"
            )
    return None


def _positive_option(option: str, value: float) -> None:
    """Refuse a negative, zero or non-finite value of a time option (exit code 2)."""
    if not (np.isfinite(value) and value > 0):
        raise UsageError(f"{option} must be a positive number of seconds, got {value:g}")


def _fail(code: int, message: str) -> int:
    """Print ``taskspace: error: message`` as one line on stderr; return ``code``."""
    line = "; ".join(part.strip() for part in message.splitlines() if part.strip())
    print(f"{PROG}: error: {line}", file=sys.stderr)
    return code


__all__ = ["UsageError", "build_parser", "main", "output_path"]
