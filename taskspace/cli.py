"""The ``taskspace`` command line: ``paper``, ``simulate``, ``compare``, ``identify``.

Every command writes its files under the folder given by ``--out`` and nowhere else.
Exit codes: 0 success; 2 usage error (bad option, missing file, an output name that would
escape ``--out``); 1 a :class:`~taskspace.TaskspaceError` (its message on stderr, no
traceback). ``python -m taskspace`` runs the same program.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import TaskspaceError

PROG = "taskspace"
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


class UsageError(Exception):
    """A command-line mistake: reported with exit code 2."""


# --------------------------------------------------------------------------- paths
def _out_dir(value: str) -> Path:
    """The resolved ``--out`` folder (created)."""
    out = Path(value).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {value!r} exists and is not a folder; pick a folder name")
    out.mkdir(parents=True, exist_ok=True)
    return out


def output_path(out: Path, name: str) -> Path:
    """``out / name`` resolved; refuse a name that leaves ``out`` (``../``, absolute paths)."""
    target = (out / name).resolve()
    if target == out or not target.is_relative_to(out):
        raise UsageError(
            f"output name {name!r} would write outside --out {str(out)!r}; "
            "give a plain file name such as 'run' (no '..', no absolute path)"
        )
    target.parent.mkdir(parents=True, exist_ok=True)
    return target


def _input_file(value: str, what: str) -> Path:
    path = Path(value).expanduser()
    if not path.is_file():
        raise UsageError(f"{what} {value!r} does not exist or is not a file")
    return path


# --------------------------------------------------------------------------- the arm
def _add_arm_options(p: argparse.ArgumentParser, default_task: str | None = "position") -> None:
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
        default=default_task,
        help="what is controlled: xy (planar X1, X2), position (3 rows), pose (position + "
        "orientation, 6 rows); default %(default)s (xy for --two-link)",
    )
    g.add_argument(
        "--l1", type=float, default=1.0, help="two-link: first link length [m] (%(default)s)"
    )
    g.add_argument(
        "--l2", type=float, default=0.5, help="two-link: second link length [m] (%(default)s)"
    )


def _load_arm(args: argparse.Namespace, default_example: str | None = None) -> Any:
    from .arm import Arm

    if args.two_link:
        return Arm.two_link(l1=args.l1, l2=args.l2)
    if args.urdf:
        return Arm.from_urdf(_input_file(args.urdf, "--urdf"), ee=args.ee, task=args.task)
    name = args.example or default_example
    if name is None:
        raise UsageError("choose the arm: --urdf PATH --ee FRAME, --example NAME or --two-link")
    return Arm.from_example(name, ee=args.ee, task=args.task)


def _start_configuration(arm: Any) -> np.ndarray:
    """A well-conditioned start: preset, paper start (two-link), neutral, or the best of 32."""
    from .compare import START_CONFIGURATIONS
    from .trajectories import paper_two_link_start_q

    if arm.name == "two_link":
        lengths = [float(np.linalg.norm(p.translation)) for p in arm.link_placements()[1:]]
        return paper_two_link_start_q(lengths[0], lengths[1])
    preset = START_CONFIGURATIONS.get(arm.name.lower())
    if preset is not None and len(preset) == arm.nq:
        return np.array(preset)
    q = arm.neutral()
    if arm.manipulability(q) > 1e-3:
        return q
    rng = np.random.default_rng(0)
    candidates = [arm.random_configuration(rng) for _ in range(32)]
    return max(candidates, key=arm.manipulability)


# --------------------------------------------------------------------------- commands
def _progress(args: argparse.Namespace) -> bool:
    return not args.quiet


def cmd_paper(args: argparse.Namespace) -> int:
    from .paper import run_paper_study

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


def _directions(arm: Any, x0: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Unit task vectors: ``u`` from the start towards the base, ``v`` ⟂ ``u`` (linear rows)."""
    linear = np.flatnonzero(np.asarray(arm.task_rows) < 3)
    if len(linear) < (2 if kind == "circle" else 1):
        raise UsageError(
            f"--trajectory {kind} needs {2 if kind == 'circle' else 1} linear task rows; the "
            f"task has rows {list(arm.task_rows)}"
        )
    p = -x0[linear]
    p = p / np.linalg.norm(p) if np.linalg.norm(p) > 1e-9 else np.eye(len(linear))[0]
    if len(linear) == 3:
        w = np.cross([0.0, 0.0, 1.0], p)
        w = w if np.linalg.norm(w) > 1e-6 else np.cross([1.0, 0.0, 0.0], p)
    elif len(linear) == 2:
        w = np.array([-p[1], p[0]])
    else:
        w = np.zeros(1)
    u, v = np.zeros(arm.task_dim), np.zeros(arm.task_dim)
    u[linear], v[linear] = p, w / max(float(np.linalg.norm(w)), 1e-12)
    return u, v


def _trajectory(kind: str, arm: Any, x0: np.ndarray, size: float, duration: float) -> Any:
    """Circle through the start, line or step of ``size`` [m] towards the base."""
    from .trajectories import Circle, Fixed, Line

    u, v = _directions(arm, x0, kind)
    if kind == "fixed":
        return Fixed(x0 + size * u)
    if kind == "line":
        return Line(x0, x0 + size * u, duration)
    period = max(duration / 2.0, 1.0)
    return Circle(x0 + size * u, size, period, axes=(-u, v), ramp_time=min(1.0, period / 2))


def cmd_simulate(args: argparse.Namespace) -> int:
    from . import gains
    from .controller import TaskSpaceController
    from .motor import DCMotor
    from .pid import PID
    from .plant import Plant
    from .simulate import simulate

    out = _out_dir(args.out)
    stem = output_path(out, args.name)
    arm = _load_arm(args)
    true_arm = (
        arm.with_link_errors(std=args.link_errors, seed=args.seed) if args.link_errors else arm
    )
    motors = [DCMotor.paper_default()] * arm.nv if args.motors else None
    pid = gains.suggest(arm, args.mapping, motors=motors, dt=args.dt, bandwidth=args.bandwidth)
    if args.kp is not None or args.ki is not None or args.kd is not None:
        pid = PID(
            pid.kp if args.kp is None else args.kp,
            pid.ki if args.ki is None else args.ki,
            pid.kd if args.kd is None else args.kd,
        )
    ctrl = TaskSpaceController(
        arm, pid, mapping=args.mapping, gravity=True, joint_damping=args.joint_damping
    )
    q0 = _start_configuration(arm)
    traj = _trajectory(args.trajectory, arm, true_arm.task_position(q0), args.size, args.duration)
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
    finally:
        if viewer is not None:
            viewer.close()
    files = [res.save(stem.with_suffix(".npz")), res.to_csv(stem.with_suffix(".csv"))]
    res.plot(stem.with_suffix(".png"))
    files.append(stem.with_suffix(".png"))
    print(
        f"arm {arm.name}, task {args.task if not args.two_link else 'xy'}, mapping {args.mapping}, "
        f"{'PMDC motors' if motors else 'torque drive'}, {pid!r}"
    )
    print(
        f"peak error {res.max_error():.4g}, RMS error {res.rms_error():.4g}, "
        f"final error {res.error_norm[-1]:.4g} (task units: m, rad)"
    )
    for f in files:
        print(f"wrote {f}")
    return 0


def _viewer(arm: Any) -> Any:
    from .viewer import MeshcatViewer

    viewer = MeshcatViewer(arm)
    print(f"meshcat: open {viewer.url} in a browser", flush=True)
    return viewer


def cmd_compare(args: argparse.Namespace) -> int:
    from .compare import COLUMNS, compare_mappings

    out = _out_dir(args.out)
    stem = output_path(out, args.name)
    arm = _load_arm(args, default_example="ur5")
    comp = compare_mappings(
        arm,
        mappings=args.mappings,
        duration=args.duration,
        dt=args.dt,
        link_error_std=args.link_errors,
        seed=args.seed,
        motors=args.motors,
        progress=_progress(args),
    )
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
    return 0


def read_samples_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles ``q0, q1, …`` [rad] and positions ``x0, x1, …`` [m] from a CSV with a header."""
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"cannot read --csv {str(path)!r}: {err}") from err
    if len(rows) < 2:
        raise UsageError(f"--csv {str(path)!r} needs a header line and at least one sample")
    head = [h.strip() for h in rows[0]]

    def columns(prefix: str) -> list[int]:
        found = {int(h[1:]): k for k, h in enumerate(head) if h[:1] == prefix and h[1:].isdigit()}
        return [found[i] for i in range(len(found)) if i in found]

    qi, xi = columns("q"), columns("x")
    if not qi or not xi:
        raise UsageError(
            f"--csv {str(path)!r}: the header must name joint columns q0, q1, … and position "
            f"columns x0, x1[, x2]; found {head}"
        )
    try:
        data = np.array([[float(r[k]) for k in qi + xi] for r in rows[1:] if r], dtype=float)
    except (ValueError, IndexError) as err:
        raise UsageError(
            f"--csv {str(path)!r}: every sample needs numbers in all columns ({err})"
        ) from err
    return data[:, : len(qi)], data[:, len(qi) :]


def _identify_functions() -> tuple[Any, Any]:
    try:
        from .identify import kinematics, link_lengths  # type: ignore[attr-defined]
    except ImportError:
        from .identify.kinematic import kinematics
        from .identify.planar import link_lengths
    return kinematics, link_lengths


def cmd_identify(args: argparse.Namespace) -> int:
    out = _out_dir(args.out)
    stem = output_path(out, args.name)
    q, x = read_samples_csv(_input_file(args.csv, "--csv"))
    kinematics, link_lengths = _identify_functions()
    if args.two_link:
        fit = link_lengths(q, x)
    else:
        fit = kinematics(_load_arm(args), q, x)
    urdf = fit.arm.to_urdf(stem.with_suffix(".urdf"))
    report = stem.with_name(stem.name + "_report.txt")
    report.write_text(fit.summary() + "\n", encoding="utf-8")
    print(fit.summary())
    print(f"wrote {urdf}\nwrote {report}")
    return 0


# --------------------------------------------------------------------------- parser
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
    from . import __version__

    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Task-space control of serial robot arms (J⁻¹, pseudo-inverse, damped "
        "least squares, Jᵀ) on PMDC motors, built on Pinocchio.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "paper",
        help="reproduce the paper's two-link study: Figs. 5-10 and a table of errors",
        description="Simulate the two-link arm of Fateh & Farhangfard (section 6) on PMDC motors "
        "with the paper's gains (set 1 and 2 with J⁻¹, set 2 with Jᵀ) and write Figs. 5-10 "
        "(PNG) and paper_table.md / .csv into --out. Takes a few seconds.",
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
        epilog="example:\n  taskspace simulate --example ur5 --mapping transpose "
        "--trajectory circle --out out/",
        formatter_class=argparse.RawDescriptionHelpFormatter,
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
        "fixed target --size away; line and step head towards the base (default circle)",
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
        help="σ [m] of random link errors of the true arm; the controller keeps the nominal one",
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
    p.add_argument(
        "--joint-damping",
        type=float,
        default=1.0,
        help="D [N·m·s/rad] on joint speeds (%(default)s)",
    )
    p.add_argument(
        "--meshcat", action="store_true", help="show the run live in meshcat (prints the URL)"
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
    )
    _add_arm_options(p)
    p.add_argument(
        "--mappings",
        nargs="+",
        choices=MAPPING_CHOICES,
        default=list(MAPPING_CHOICES),
        help="mappings to compare (default all four)",
    )
    p.add_argument("--duration", type=float, default=4.0, help="simulated time [s] (%(default)s)")
    p.add_argument("--dt", type=float, default=1e-3, help="control period [s] (%(default)s)")
    p.add_argument(
        "--link-errors",
        type=float,
        default=0.005,
        metavar="STD",
        help="σ [m] (and [rad]) of the true arm's placement errors (%(default)s)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the link errors (%(default)s)")
    p.add_argument("--motors", action="store_true", help="drive the joints through PMDC motors")
    _common(p, "compare")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser(
        "identify",
        help="identify an arm's link parameters from measured joint angles and positions",
        description="Fit the arm's kinematic parameters to samples of joint angles and measured "
        "end-effector positions (least squares, paper section 3) and write the identified arm as "
        "NAME.urdf plus NAME_report.txt into --out. The CSV needs a header naming joint columns "
        "q0, q1, … [rad] and position columns x0, x1[, x2] [m], one sample per line, e.g.\n"
        "  q0,q1,x0,x1\n  0.1,0.5,1.28,0.58\n"
        "With --two-link the link lengths of eq. (10) are fitted directly; otherwise the nominal "
        "arm (--urdf/--example) is corrected.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_arm_options(p)
    p.add_argument("--csv", required=True, metavar="PATH", help="the samples (see above)")
    _common(p, "identified")
    p.set_defaults(func=cmd_identify)

    from .sweep_cli import add_sweep_parser

    add_sweep_parser(sub)

    p = sub.add_parser(
        "examples",
        help="list the example robots usable with --example",
        description="List the robots of example-robot-data that --example accepts.",
    )
    p.set_defaults(func=cmd_examples)
    return parser


def cmd_examples(args: argparse.Namespace) -> int:
    from .examples import EXAMPLES

    for name in sorted(EXAMPLES):
        print(f"{name:28s} {EXAMPLES[name].description} (ee {EXAMPLES[name].ee})")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``taskspace``; returns the exit code (0 ok, 1 taskspace error, 2 usage)."""
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 on a usage error
    if args.command is None:
        parser.print_help()
        return 2
    if getattr(args, "two_link", False) and args.task == "position":
        args.task = "xy"
    try:
        return int(args.func(args))
    except UsageError as err:
        print(f"{PROG} {args.command}: error: {err}", file=sys.stderr)
        return 2
    except TaskspaceError as err:
        print(f"{PROG} {args.command}: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


__all__ = ["UsageError", "build_parser", "main", "output_path", "read_samples_csv"]
