"""The ``taskspace sweep`` subcommand (registered by :mod:`taskspace.cli`).

::

    taskspace sweep --mapping inverse transpose --length-error 0 0.01 0.02 0.05 0.1 \\
                    --seeds 20 --duration 5 --out out      # out/sweep.jsonl, out/sweep.png
    taskspace sweep ... --scheduler tcp://HOST:8786        # the same on a Dask cluster
    taskspace sweep --kp 1000 2000 --ki 4000 10000 --kd 100   # a gain grid (J⁻¹ or Jᵀ units)

Files go into the ``--out`` folder only: ``NAME.jsonl`` (one row per finished run) and
``NAME.png`` (the summary figure). Interrupt it and run the same command again: the
finished runs are read back from ``NAME.jsonl`` and only the missing ones run.
"""

from __future__ import annotations

import argparse
import itertools
import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ControlWarning, ParameterError, SimulationError, TaskspaceError, warn_renamed
from ..mappings import MAPPING_NAMES
from ..studies.sweep import DEFAULT_OUT, sweep, sweep_grid
from ..studies.sweep_run import TRAJECTORIES, RunSpec

if TYPE_CHECKING:
    import numpy as np

    from ..arm import Arm
from ._common import (
    HelpFormatter,
    Renamed,
    Subparsers,
    UsageError,
    add_motors_option,
    make_out,
    show_progress,
)


def add_sweep_parser(subparsers: Subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an ``argparse`` subparsers object; return its parser."""
    p = subparsers.add_parser(
        "sweep",
        help="gain grids and Monte Carlo over link-length errors and camera noise",
        description="Run a grid of closed-loop simulations (every combination of the listed "
        "values) and summarise tracking error against model error per mapping. Rows are "
        "written to --out as runs finish; rerunning resumes. Model error here is --length-error, "
        "a *relative* std of the link lengths (0.02 = 2 %), unlike the --placement-std σ [m] "
        "of simulate and compare.",
    )
    src = p.add_argument_group(
        "the arm (choose one; default --two-link)"
    ).add_mutually_exclusive_group()
    src.add_argument("--urdf", metavar="PATH", help="URDF file of the arm")
    src.add_argument(
        "--example", metavar="NAME", help="a robot of example-robot-data (`taskspace examples`)"
    )
    src.add_argument("--two-link", action="store_true", help="the paper's two-link arm (default)")
    src.add_argument(
        "--arm",
        action=Renamed,
        old=("--arm",),
        instead="--two-link, --example NAME or --urdf PATH",
        default=None,
        help="deprecated: two_link, an example name or a URDF path",
    )
    _task_options(p)
    _grid_options(p)
    _run_options(p)
    _output_options(p)
    p.set_defaults(func=run_sweep_command)
    return p


def _task_options(p: argparse.ArgumentParser) -> None:
    """``--ee``, ``--task``: the end effector and the task rows."""
    p.add_argument("--ee", default=None, help="end-effector frame (default: the arm's)")
    p.add_argument(
        "--task",
        default=None,
        help="xy | position | pose (default: xy for two_link, else position)",
    )


def _grid_options(p: argparse.ArgumentParser) -> None:
    """The axes of the grid: mappings, length errors, seeds, noise, then the gains."""
    p.add_argument(
        "--mapping",
        nargs="+",
        default=["inverse", "transpose"],
        choices=MAPPING_NAMES,
        metavar="MAPPING",
        help=f"task-to-joint mappings to run: {' | '.join(MAPPING_NAMES)} "
        "(default: inverse transpose)",
    )
    p.add_argument(
        "--length-error",
        "--link-error",
        action=Renamed,
        old=("--link-error",),
        nargs="+",
        type=float,
        default=[0.0, 0.01, 0.02, 0.05, 0.1],
        metavar="EPS",
        help="relative std of the true link lengths: L_true = L (1 + ε N(0, 1)), 0.02 = 2 %% "
        "(not the σ [m] of simulate/compare --placement-std) (default: 0 0.01 0.02 0.05 0.1; "
        "--link-error: deprecated spelling)",
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=10,
        help="Monte Carlo draws of the link errors and noise per grid point (%(default)s)",
    )
    p.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="seed of the first draw (%(default)s); draws use first-seed … + seeds - 1",
    )
    p.add_argument(
        "--noise",
        nargs="+",
        type=float,
        default=[0.0],
        metavar="M",
        help="camera noise std [m] (default 0)",
    )
    _gain_grid_options(p)


def _gain_grid_options(p: argparse.ArgumentParser) -> None:
    """--kp, --ki, --kd: the gain axes of the grid (default: gains.suggest per mapping)."""
    p.add_argument(
        "--kp",
        nargs="+",
        type=float,
        help="PID kp values (with --ki, --kd): a gain grid (N/m with transpose, N·m/rad "
        "otherwise; default: taskspace.gains.suggest per mapping)",
    )
    p.add_argument(
        "--ki",
        nargs="+",
        type=float,
        help="PID ki values of the gain grid (N/(m·s) with transpose, N·m/(rad·s) otherwise)",
    )
    p.add_argument(
        "--kd",
        nargs="+",
        type=float,
        help="PID kd values of the gain grid (N·s/m with transpose, N·m·s/rad otherwise)",
    )


def _run_options(p: argparse.ArgumentParser) -> None:
    """One run: duration, period, motors, trajectory, damping; where the runs go."""
    p.add_argument(
        "--duration", type=float, default=2.0, help="simulated time per run [s] (%(default)s)"
    )
    p.add_argument("--dt", type=float, default=1e-3, help="control period [s] (%(default)s)")
    add_motors_option(p, "auto")  # auto: on for two_link, off otherwise
    p.add_argument(
        "--trajectory",
        choices=TRAJECTORIES,
        type=_trajectory,
        default="auto",
        help="desired motion: paper (two-link only), circle of radius --amplitude, fixed "
        "(a step of --amplitude on the first task row), or auto (default: paper for "
        "two_link, else circle; hold: deprecated spelling of fixed)",
    )
    p.add_argument(
        "--amplitude", type=float, default=0.05, help="circle radius / step [m] (%(default)s)"
    )
    p.add_argument(
        "--joint-damping",
        type=float,
        default=None,
        metavar="D",
        help="D [N·m·s/rad] on joint speeds; default auto, as simulate and compare "
        "(taskspace.gains.joint_damping: 0 for two_link, whose task uses every joint)",
    )
    p.add_argument(
        "--scheduler",
        default="processes",
        help="processes | serial | a Dask scheduler address tcp://HOST:PORT (default %(default)s)",
    )
    p.add_argument("--workers", type=int, default=None, help="local processes (default: cores)")


def _output_options(p: argparse.ArgumentParser) -> None:
    """Files and what they show: ``--out``, ``--name``, ``--no-plot``, ``--value``."""
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="folder for NAME.jsonl and NAME.png (created)",
    )
    p.add_argument(
        "--name",
        default=DEFAULT_OUT.stem,
        help="base name of the files in --out (default %(default)s)",
    )
    p.add_argument("--no-plot", action="store_true", help="do not write NAME.png")
    p.add_argument(
        "--value",
        default="rms_error",
        choices=["max_error", "rms_error", "final_error", "late_max_error"],
        help="error measure in the table and the figure (default %(default)s)",
    )
    p.add_argument("--no-resume", action="store_true", help="overwrite --out instead of resuming")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _option(match: re.Match[str]) -> str:
    """``RunSpec.link_error`` -> ``--length-error`` (the command-line spelling of a field)."""
    return {"link_error": "--length-error"}.get(match[1], "--" + match[1].replace("_", "-"))


def _arm(args: argparse.Namespace) -> str:
    """The RunSpec arm: ``two_link``, an example name or a URDF path."""
    if getattr(args, "two_link", False):
        return "two_link"
    return getattr(args, "example", None) or getattr(args, "urdf", None) or args.arm or "two_link"


def _trajectory(value: str) -> str:
    """``--trajectory``: ``hold`` is the deprecated spelling of ``fixed``."""
    if value == "hold":
        warn_renamed("--trajectory hold", "--trajectory fixed", stacklevel=2)
        return "fixed"
    return value


def _gains(args: argparse.Namespace) -> list[tuple[float, float, float]] | None:
    given = [g is not None for g in (args.kp, args.ki, args.kd)]
    if not any(given):
        return None
    if not all(given):
        raise ParameterError("a gain grid needs all of --kp, --ki and --kd")
    return [tuple(g) for g in itertools.product(args.kp, args.ki, args.kd)]  # type: ignore[misc]


def specs_from_args(args: argparse.Namespace) -> list[RunSpec]:
    """The :class:`~taskspace.studies.sweep_run.RunSpec` list a parsed command line describes."""
    if args.seeds < 1:
        raise ParameterError(f"--seeds must be >= 1, got {args.seeds}")
    gains = _gains(args)
    damping = getattr(args, "joint_damping", None)
    specs = sweep_grid(
        arm=_arm(args),
        ee=args.ee,
        task=args.task,
        duration=args.duration,
        dt=args.dt,
        motors={"auto": None, "on": True, "off": False}[args.motors],
        trajectory=args.trajectory,
        amplitude=args.amplitude,
        joint_damping=0.0 if damping is None else damping,
        mapping=list(args.mapping),
        gains=[None] if gains is None else gains,
        noise=list(args.noise),
        link_error=list(args.length_error),
        seed=range(args.first_seed, args.first_seed + args.seeds),
    )
    if damping is None and specs:  # auto, as simulate and compare: gains.joint_damping
        from dataclasses import replace

        from ..studies.sweep_run import nominal_arm, start_and_path

        spec = specs[0].resolved()
        arm = nominal_arm(spec)
        q0 = start_and_path(spec, arm)[0]
        grid: list[tuple[float, float, float] | None] = [None] if gains is None else list(gains)
        d = min(_auto_damping(arm, spec, q0, m, g) for m in args.mapping for g in grid)
        specs = [replace(s, joint_damping=d) for s in specs]
    return specs


def _auto_damping(
    arm: Arm,
    spec: RunSpec,
    q0: np.ndarray,
    mapping: str,
    gains: tuple[float, float, float] | None,
) -> float:
    """gains.joint_damping for one mapping and its gains (suggested unless a grid is given)."""
    from ..errors import MappingError
    from ..gains import joint_damping, suggest
    from ..pid import PID

    try:
        pid = PID(*gains) if gains is not None else suggest(arm, mapping, dt=spec.dt)
    except MappingError:  # e.g. J⁻¹ of a rectangular J: that run fails on its own
        return joint_damping(arm, spec.dt, q0)
    return joint_damping(arm, spec.dt, q0, pid=pid, mapping=mapping)


def run_sweep_command(args: argparse.Namespace) -> int:
    """Run the sweep a parsed command line describes; print the summary table. Exit code."""
    specs = specs_from_args(args)
    if Path(args.name).name != args.name or args.name in ("", ".", ".."):
        raise ParameterError(f"--name {args.name!r} must be a plain file name (no folders)")
    out = Path(args.out).expanduser()
    out.mkdir(parents=True, exist_ok=True)
    rows_path, plot_path = out / f"{args.name}.jsonl", out / f"{args.name}.png"
    scheduler = None if args.scheduler == "processes" else args.scheduler
    res = sweep(
        specs,
        out=rows_path,
        scheduler=scheduler,
        workers=args.workers,
        resume=not args.no_resume,
        progress=not args.quiet,
    )
    by = ["mapping", "noise", "link_error"]
    if _gains(args) is not None:
        by.insert(1, "gains")
    print(res.table(by, args.value))
    status = [r.get("status") for r in res.rows]
    counts = {k: status.count(k) for k in dict.fromkeys(["ok", "diverged", "failed", *status])}
    print(f"{len(status)} runs: " + ", ".join(f"{v} {k}" for k, v in counts.items()))
    print(f"wrote {rows_path.resolve()}")
    failed = [r for r in res.rows if r.get("status") == "failed"]
    if failed and len(failed) == len(res.rows):
        raise SweepFailedError(
            f"all {len(failed)} runs failed; the first: {failed[0].get('message', '?')} "
            f"(every row's message is in {rows_path.resolve()})"
        )
    if not args.no_plot:
        res.plot(plot_path, args.value)
        print(f"wrote {plot_path.resolve()}")
    return 0


SWEEP_EPILOG = """\
examples:
  taskspace sweep --length-error 0 0.02 0.05 --seeds 5 --duration 1 --out results/sweep
  taskspace sweep --mapping inverse transpose --kp 1000 2000 --ki 4000 10000 --kd 100 \\
                  --out results/gains
  taskspace sweep --example ur5 --mapping dls transpose --noise 0 1e-4 --out results/ur5

writes into --out:
  NAME.jsonl   one row per finished run (rerun the same command to resume)
  NAME.png     tracking error against link error per mapping (unless --no-plot)
"""


def add_parser(subparsers: Subparsers) -> argparse.ArgumentParser:
    """Add ``taskspace sweep`` to ``subparsers`` (its options: :func:`add_sweep_parser`)."""
    p = add_sweep_parser(subparsers)
    p.epilog = SWEEP_EPILOG
    p.formatter_class = HelpFormatter
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """``taskspace sweep``: check the arm first (a bad name is a usage error), then run."""
    from ..studies.sweep_run import nominal_arm, start_and_path

    args.quiet = not show_progress(args)  # no bar unless stderr is a terminal
    make_out(args.out)  # a path that cannot be a folder: a one-line usage error
    try:
        specs = specs_from_args(args)
        spec = specs[0].resolved()
        arm = nominal_arm(spec)  # raises for an unknown --arm, --ee or --task, before any run
        start_and_path(spec, arm)  # --trajectory paper on another arm
    except TaskspaceError as err:  # in command-line terms: RunSpec.link_error -> --length-error
        raise UsageError(
            re.sub(r"RunSpec\.(\w+)", _option, str(err))
            .replace("trajectory='", "--trajectory '")
            .replace("'circle' or 'fixed'", "circle or fixed")
        ) from err
    if "inverse" in args.mapping and arm.task_dim != arm.nv:
        raise UsageError(
            f"--mapping inverse needs a square Jacobian; arm {arm.name} with task {spec.task} "
            f"has J {arm.task_dim}x{arm.nv}: drop inverse, or choose a task with {arm.nv} rows"
        )
    if arm.task_dim > arm.nv:  # once here, not once per run (runs in workers cannot show it)
        from .._controller_setup import underactuated_message

        warnings.warn(underactuated_message(arm), ControlWarning, stacklevel=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ControlWarning)
        return run_sweep_command(args)


class SweepFailedError(SimulationError):
    """Every run of a sweep failed (exit code 1 on the command line)."""


__all__ = ["add_parser", "add_sweep_parser", "run", "run_sweep_command", "specs_from_args"]
