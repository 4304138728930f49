"""Samples for ``taskspace identify``: the CSV of joint angles and positions, checked.

The CSV has a header naming joint columns ``q0, q1, …`` [rad] (the model's joint order)
and position columns ``x0, x1[, x2]`` [m] (world frame), one sample per line. Every
mistake is a :class:`~taskspace.cli.UsageError` that names the file, line and column.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

import numpy as np

from .._files import write_text
from ._arm import add_arm_options, load_arm
from ._common import (
    HelpFormatter,
    Subparsers,
    UsageError,
    add_output_options,
    input_file,
    out_dir,
    output_path,
)

if TYPE_CHECKING:
    from ..arm import Arm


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
    twice = sorted({h for h in head if h and head.count(h) > 1})
    if twice:
        raise UsageError(
            f"--csv {str(path)!r}: column {twice[0]!r} is duplicated in the header "
            f"(columns {', '.join(str(k + 1) for k, h in enumerate(head) if h == twice[0])}); "
            "each q and x column must appear once: rename or remove the copy"
        )

    def columns(prefix: str) -> list[int]:
        found = {int(h[1:]): k for k, h in enumerate(head) if h[:1] == prefix and h[1:].isdigit()}
        if sorted(found) != list(range(len(found))):
            given = ", ".join(f"{prefix}{i}" for i in sorted(found))
            raise UsageError(
                f"--csv {str(path)!r}: the {prefix} columns must be numbered from 0 without "
                f"gaps ({prefix}0, {prefix}1, …); found {given}"
                + (f": rename them {prefix}0 … {prefix}{len(found) - 1}" if 0 not in found else "")
            )
        return [found[i] for i in range(len(found))]

    qi, xi = columns("q"), columns("x")
    if not qi or not xi:
        raise UsageError(
            f"--csv {str(path)!r}: the header must name joint columns q0, q1, … and position "
            f"columns x0, x1[, x2]; found {head}"
        )
    lines = [(n, r) for n, r in enumerate(rows[1:], start=2) if r]
    try:
        data = np.array([[float(r[k]) for k in qi + xi] for _, r in lines], dtype=float)
    except (ValueError, IndexError) as err:
        raise UsageError(
            f"--csv {str(path)!r}: every sample needs numbers in all columns ({err})"
        ) from err
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        (i, j), value = bad[0], data[tuple(bad[0])]
        raise UsageError(
            f"--csv {str(path)!r} line {lines[i][0]}, column {head[(qi + xi)[j]]}: "
            f"{'NaN' if np.isnan(value) else value} is not a finite number; every sample needs "
            f"finite numbers (remove or fix that sample; {len(bad)} such value(s) in all)"
        )
    return data[:, : len(qi)], data[:, len(qi) :]


def identify_samples(
    args: argparse.Namespace, arm: Arm, q: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """Check the CSV's columns against the arm and task; the joint configurations (N, nq).

    One column per joint in the model's order (``arm.joint_names``); for an arm with
    continuous joints (nq > nv) either the nv joint angles or the nq configuration
    values (cos θ, sin θ per continuous joint).
    """
    import pinocchio as pin

    csv_name = f"--csv {args.csv!r}"
    rows = arm.rows
    if args.two_link and args.task != "xy":
        raise UsageError(
            f"--two-link identify fits L1, L2 to the positions X1, X2 (eq. 10): --task must be "
            f"xy, got {args.task}"
        )
    if rows.has_angular:
        raise UsageError(
            f"identify reads positions only (columns x0, x1[, x2]); --task {args.task} has "
            "orientation rows, which the CSV cannot hold: use --task position (or xy)"
        )
    if q.shape[1] == arm.nq:  # joint columns first: a CSV of another arm fails here
        configurations = q
    elif q.shape[1] == arm.nv:  # joint angles of continuous joints: to (cos θ, sin θ)
        neutral = pin.neutral(arm.model)
        configurations = np.array([pin.integrate(arm.model, neutral, qk) for qk in q])
    else:
        _wrong_joint_columns(csv_name, arm, q.shape[1])
    if x.shape[1] != rows.size:
        columns = f"{csv_name} has {x.shape[1]} position columns (x0 … x{x.shape[1] - 1})"
        if args.two_link:
            raise UsageError(
                f"{columns}, but the two-link arm is planar and measures 2 (x0, x1 = X1, X2; "
                "--two-link takes only --task xy): the CSV is not from a two-link arm; give "
                "its arm with --example NAME or --urdf PATH, or keep only x0, x1"
            )
        fix = {2: "use --task xy", 3: "use --task position"}.get(x.shape[1], "keep x0, x1[, x2]")
        raise UsageError(
            f"{columns}, but --task {args.task} measures {rows.size}; {fix} or fix the columns"
        )
    return configurations


def _wrong_joint_columns(csv_name: str, arm: Arm, columns: int) -> NoReturn:
    """Refuse a CSV whose joint columns do not match the arm's joints (usage error)."""
    joints = ", ".join(arm.joint_names)
    continuous = (
        f" ({arm.nq} configuration values: cos θ, sin θ for each continuous joint, or "
        f"{arm.nv} angles)"
        if arm.nq != arm.nv
        else ""
    )
    raise UsageError(
        f"{csv_name} has {columns} joint columns (q0 … q{columns - 1}), but arm "
        f"{arm.name} has {arm.nv} joints{continuous}, in this order: {joints}; is the CSV "
        "from another arm? (--two-link, --example NAME or --urdf PATH)"
    )


IDENTIFY_EPILOG = """\
examples:
  taskspace identify --two-link --csv samples.csv --out results/identified
  taskspace identify --example ur5 --csv ur5_samples.csv --out results/ur5 --name ur5_fit

writes into --out:
  NAME.urdf          the identified arm (load with taskspace.Arm.from_urdf)
  NAME_report.txt    estimates, standard errors, rank, condition number, residual RMS
"""


def add_parser(subparsers: Subparsers) -> argparse.ArgumentParser:
    """Add ``taskspace identify`` to ``subparsers``; return its parser."""
    p = subparsers.add_parser(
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
        formatter_class=HelpFormatter,
    )
    add_arm_options(p)
    p.add_argument("--csv", required=True, metavar="PATH", help="the samples (see above)")
    add_output_options(p, "identified")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Fit the arm to the CSV samples; write NAME.urdf and NAME_report.txt. Exit code 0."""
    out = out_dir(args.out)
    stem = output_path(out, args.name)
    from ..identify import kinematics, link_lengths

    q, x = read_samples_csv(input_file(args.csv, "--csv"))
    arm = load_arm(args)
    q = identify_samples(args, arm, q, x)
    if args.two_link:
        fit = link_lengths(q, x)
    else:
        fit = kinematics(arm, q, x)
    urdf = fit.arm.to_urdf(stem.with_suffix(".urdf"))
    report = stem.with_name(stem.name + "_report.txt")
    write_text(report, fit.summary() + "\n")
    print(fit.summary())
    print(f"wrote {urdf}\nwrote {report}")
    return 0


__all__ = ["add_parser", "identify_samples", "read_samples_csv", "run"]
