"""What every ``taskspace`` subcommand shares: usage errors, help formatting, ``--out``.

Outputs go under ``--out`` only (:func:`output_path` refuses names that leave it);
errors are one line on stderr (:func:`fail`).
"""

from __future__ import annotations

import argparse
import glob
import re
import sys
import textwrap
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TypeAlias

import numpy as np

from ..errors import (
    IdentificationError,
    OutputError,
    SimulationError,
    SingularJacobianError,
    ViewerError,
    warn_renamed,
)
from ..mappings import MAPPING_NAMES

PROG = "taskspace"

if TYPE_CHECKING:
    from ..arm import Arm

Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"
"""What ``add_parser(subparsers)`` of each subcommand module takes."""


RUNTIME_ERRORS = (
    SimulationError,
    IdentificationError,
    SingularJacobianError,
    ViewerError,
    OutputError,
)
"""Errors of the run itself (exit code 1); every other :class:`TaskspaceError` is a usage
error (exit code 2): something on the command line or in an input file must change."""


MAPPING_CHOICES = MAPPING_NAMES
TASK_CHOICES = ("xy", "position", "pose")
TRAJECTORY_CHOICES = ("circle", "line", "fixed")


class UsageError(Exception):
    """A command-line mistake: reported with exit code 2."""


class HelpFormatter(argparse.HelpFormatter):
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


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``taskspace: error: ...; see `taskspace CMD --help```."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{PROG}: error: {message}; see `{self.prog} --help`\n")


def out_dir(value: str) -> Path:
    """The resolved ``--out`` folder (created)."""
    out = make_out(value)
    _refuse_links_out(out, out.iterdir())
    return out


def make_out(value: str) -> Path:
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


def input_file(value: str, what: str) -> Path:
    path = Path(value).expanduser()
    if path.is_dir():
        raise UsageError(f"{what} {value!r} is a folder; give the file inside it")
    if not path.is_file():
        raise UsageError(
            f"{what} {value!r} does not exist (relative to {str(Path.cwd())!r}); check the path"
        )
    return path


def show_progress(args: argparse.Namespace) -> bool:
    """Show progress bars? Not with ``--quiet``, nor when stderr is not a terminal."""
    return not args.quiet and stderr_is_terminal()


def stderr_is_terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False


def fail(code: int, message: str) -> int:
    """Print ``taskspace: error: message`` as one line on stderr; return ``code``."""
    line = "; ".join(part.strip() for part in message.splitlines() if part.strip())
    print(f"{PROG}: error: {line}", file=sys.stderr)
    return code


def cli_syntax(message: str) -> str:
    """Library spelling to command-line spelling: mapping='dls' -> --mapping dls."""
    message = re.sub(r"(mapping|task)='(\w+)'", r"--\1 \2", message)
    return re.sub(rf"'({'|'.join(MAPPING_NAMES)})'", r"\1", message)


class Renamed(argparse.Action):
    """Store an option's value; warn when it was given by a deprecated spelling.

    ``p.add_argument("--new", "--old", action=Renamed, old=("--old",))``: ``--old`` keeps
    working for one release with a ``taskspace: warning: --old is deprecated ...`` line.
    ``const`` with ``nargs="?"`` is honoured (a bare option stores ``const``).
    """

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        self.old: tuple[str, ...] = tuple(kwargs.pop("old", ()))
        self.instead: str | None = kwargs.pop("instead", None)
        super().__init__(option_strings, dest, **kwargs)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        if option_string in self.old:
            new = self.instead or next(o for o in self.option_strings if o not in self.old)
            warn_renamed(option_string, new, stacklevel=2)
        setattr(namespace, self.dest, values)


def warn_large_link_errors(arm: Arm, std: float) -> None:
    """Warn when the --placement-std σ [m] exceeds the arm's median link length."""
    lengths = [float(np.linalg.norm(p.translation)) for p in arm.link_placements()]
    typical = float(np.median([v for v in lengths if v > 1e-9] or [np.inf]))
    if std > typical:
        warnings.warn(
            f"--placement-std {std:g} is an absolute σ [m] (and [rad]) larger than the typical "
            f"link length of {arm.name} ({typical:.3g} m, the median): the true arm is another "
            "robot, not a slightly wrong one; typical values are 0.001-0.01",
            UserWarning,
            stacklevel=2,
        )


JOINT_DAMPING_HELP = (
    "D [N·m·s/rad]: -D q̇ on the joint torques, damps a redundant arm's self-motion; "
    "default auto (taskspace.gains.joint_damping: 0 if the task has as many rows as the arm "
    "has joints, else min(1, 0.5 λ_min(M) / dt), stable on light arms such as so101)"
)


def add_limits_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--no-limits",
        action="store_true",
        help="let the controller ignore the URDF's effort, velocity and position limits "
        "(default: it respects them; see TaskSpaceController(limits=...))",
    )


def add_joint_damping_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--joint-damping", type=float, default=None, metavar="D", help=JOINT_DAMPING_HELP
    )


def add_motors_option(p: argparse.ArgumentParser, default: str = "off") -> None:
    """``--motors on|off`` (``auto`` too for sweep); a bare ``--motors`` means on."""
    choices = ("auto", "on", "off") if default == "auto" else ("on", "off")
    p.add_argument(
        "--motors",
        nargs="?",
        const="on",
        default=default,
        choices=choices,
        help="drive every joint through a PMDC motor (DCMotor.paper_default) instead of ideal "
        f"torques: {' | '.join(choices)} (default {default}; a bare --motors means on)",
    )


def add_placement_std_option(p: argparse.ArgumentParser, default: float) -> None:
    """``--placement-std STD``: σ [m] and [rad] of the true arm's placement errors."""
    p.add_argument(
        "--placement-std",
        "--link-errors",
        action=Renamed,
        old=("--link-errors",),
        type=float,
        default=default,
        metavar="STD",
        help=f"σ [m] (and [rad]) of random placement errors of the true arm (default {default:g}); "
        "the controller keeps the nominal arm. An absolute σ, unlike sweep's relative "
        "--length-error. (--link-errors: deprecated spelling)",
    )


def add_output_options(p: argparse.ArgumentParser, name: str) -> None:
    p.add_argument(
        "--out", required=True, metavar="DIR", help="folder for every file written (created)"
    )
    p.add_argument(
        "--name",
        default=name,
        help="base name of the output files inside --out (default %(default)s)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
