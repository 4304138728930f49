"""The arm options (``--urdf``, ``--example``, ``--two-link``) of simulate, compare, identify."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import (
    UrdfError,
)
from ._common import TASK_CHOICES, UsageError, input_file

if TYPE_CHECKING:
    from ..arm import Arm


def add_arm_options(p: argparse.ArgumentParser) -> None:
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


def load_arm(args: argparse.Namespace, default_example: str | None = None) -> Arm:
    from ..arm import Arm

    if args.two_link:
        return Arm.two_link(l1=args.l1, l2=args.l2, task=args.task)
    if args.urdf:
        path = input_file(args.urdf, "--urdf")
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
