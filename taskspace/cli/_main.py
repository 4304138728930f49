"""The ``taskspace`` program: the parser of every subcommand, and errors as one line."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence

import numpy as np

from .._files import out_lock
from ..errors import (
    ExampleNotFoundError,
    FrameNotFoundError,
    IdentificationError,
    SimulationError,
    SingularJacobianError,
    TaskspaceDeprecationWarning,
    TaskspaceError,
)
from . import compare, examples, identify, paper, simulate, sweep
from ._common import (
    PROG,
    RUNTIME_ERRORS,
    HelpFormatter,
    Parser,
    UsageError,
    cli_syntax,
    fail,
    make_out,
)
from ._config import CONFIG_COMMANDS, config_defaults, given_on_command_line
from ._isolation import isolate_matplotlib, string_problem

EPILOG = """\
examples:
  taskspace paper --out results/paper
  taskspace simulate --example ur5 --mapping transpose --trajectory circle --out results/ur5
  taskspace simulate --urdf my_arm.urdf --ee tool0 --task position --out results/mine
  taskspace compare --example panda --out results/compare
  taskspace identify --two-link --csv samples.csv --out results/identified
  taskspace sweep --mapping inverse transpose --length-error 0 0.02 0.05 --seeds 10 --out results

Run `taskspace COMMAND --help` for the options of one command.
"""


COMMANDS = (paper, simulate, compare, identify, sweep, examples)
"""The subcommands, in the order of ``taskspace --help``: each has ``add_parser`` and ``run``."""


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of the ``taskspace`` command."""
    from .._version import __version__

    parser = Parser(
        prog=PROG,
        description="Task-space control of serial robot arms (J⁻¹, pseudo-inverse, damped "
        "least squares, Jᵀ) on PMDC motors, built on Pinocchio.",
        epilog=EPILOG,
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    for name in CONFIG_COMMANDS:
        sub.choices[name].add_argument(
            "--config",
            metavar="TOML",
            help="read options from a TOML file (keys: the long option names; the command "
            "line overrides them)",
        )
    return parser


def _config_path(argv: Sequence[str]) -> str | None:
    """The value of ``--config`` in ``argv`` (``--config F`` or ``--config=F``), if any."""
    for k, word in enumerate(argv):
        if word == "--config" and k + 1 < len(argv):
            return argv[k + 1]
        if word.startswith("--config="):
            return word.split("=", 1)[1]
    return None


def apply_config(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    """Make the ``--config`` file's values the defaults of its command (the command line wins).

    A required option (``--out``) that the file gives is no longer required.
    """
    path = _config_path(argv)
    command = next((w for w in argv if not w.startswith("-")), None)
    if path is None or command not in CONFIG_COMMANDS:
        return
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    command_parser = sub.choices[command]
    values = config_defaults(
        command_parser, command, path, given_on_command_line(command_parser, argv)
    )
    for action in command_parser._actions:
        if action.dest in values:
            action.required = False
    command_parser.set_defaults(**values)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``taskspace``; returns the exit code (0 ok, 1 run failed, 2 usage).

    Set the environment variable ``TASKSPACE_TRACEBACK=1`` to get the Python traceback
    of an error instead of its one-line message.
    """
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    try:
        apply_config(parser, words)
    except UsageError as err:
        return fail(2, str(err))
    with warnings.catch_warnings():  # deprecated spellings: one warning line each
        warnings.showwarning = _show_warning
        warnings.simplefilter("always", TaskspaceDeprecationWarning)
        args = parser.parse_args(words)  # exits 2 on a usage error
    if args.command is None:
        parser.print_help()
        return 2
    if "task" in args and args.command != "sweep" and args.task is None:
        args.task = "xy" if args.two_link else "position"
    problem = string_problem(args) or _number_problem(args)
    if problem:
        return fail(2, problem)
    isolate_matplotlib()
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        warnings.simplefilter("always", TaskspaceDeprecationWarning)
        return _run(args)


def _locked(args: argparse.Namespace) -> int:
    """Run the command holding the lock of its ``--out`` (a second writer is refused)."""
    if not getattr(args, "out", None):
        return int(args.func(args))
    with out_lock(make_out(args.out)):
        return int(args.func(args))


def _run(args: argparse.Namespace) -> int:
    """Run the command; turn errors into one line and an exit code."""
    if os.environ.get("TASKSPACE_TRACEBACK") == "1":
        return _locked(args)
    try:
        return _locked(args)
    except UsageError as err:
        return fail(2, str(err))
    except TaskspaceError as err:
        message = cli_syntax(str(err))
        return fail(1 if isinstance(err, RUNTIME_ERRORS) else 2, message + _hint(err))
    except OSError as err:
        return fail(1, f"{err.strerror or err} ({err.filename or 'file system'})")
    except UnicodeError as err:  # e.g. a lone surrogate reaching a UTF-8 file
        return fail(2, f"text that is not valid Unicode: {err}")
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # a bug: still no traceback unless asked for
        return fail(
            1,
            f"unexpected {type(err).__name__}: {err} -- this is a bug in taskspace; rerun with "
            "TASKSPACE_TRACEBACK=1 for the traceback and report it",
        )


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


def _show_warning(
    message: Warning | str, category: type[Warning], *_: object, **__: object
) -> None:
    """Warnings as one ``taskspace: warning: ...`` line (no source file and line)."""
    line = "; ".join(p.strip().removeprefix("- ") for p in str(message).splitlines() if p.strip())
    print(f"{PROG}: warning: {cli_syntax(line.replace(':; ', ': '))}", file=sys.stderr)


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
    ("--placement-std", True, "a σ [m] (0 for an exact true arm)"),
    ("--length-error", True, "a relative std (0.02 = 2 %)"),
    ("--noise", True, "a camera noise std [m]"),
    ("--kp", True, "a gain"),
    ("--ki", True, "a gain"),
    ("--kd", True, "a gain"),
    ("--joint-damping", True, "a damping D [N·m·s/rad]"),
    ("--seed", True, "a seed"),
    ("--first-seed", True, "a seed"),
    ("--seeds", False, "a count"),
    ("--max-samples", False, "a count of samples"),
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
