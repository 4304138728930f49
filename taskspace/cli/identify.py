"""Samples for ``taskspace identify``: the CSV of joint angles and positions, checked.

The CSV has a header naming joint columns ``q0, q1, …`` [rad] (the model's joint order)
and position columns ``x0, x1[, x2]`` [m] (world frame), one sample per line. Every
mistake is a :class:`~taskspace.cli.UsageError` that names the file, line and column.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from . import UsageError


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


def identify_samples(args: argparse.Namespace, arm: Any, q: np.ndarray, x: np.ndarray) -> Any:
    """Check the CSV's columns against the arm and task; the joint configurations (N, nq).

    One column per joint in the model's order (``arm.joint_names``); for an arm with
    continuous joints (nq > nv) either the nv joint angles or the nq configuration
    values (cos θ, sin θ per continuous joint).
    """
    import pinocchio as pin

    csv_name = f"--csv {args.csv!r}"
    rows = np.asarray(arm.task_rows)
    if args.two_link and args.task != "xy":
        raise UsageError(
            f"--two-link identify fits L1, L2 to the positions X1, X2 (eq. 10): --task must be "
            f"xy, got {args.task}"
        )
    if np.any(rows >= 3):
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


def _wrong_joint_columns(csv_name: str, arm: Any, columns: int) -> NoReturn:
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


__all__ = ["identify_samples", "read_samples_csv"]
