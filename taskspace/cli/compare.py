"""``taskspace compare``: the four mappings on one arm near a singularity, with link errors."""

from __future__ import annotations

import argparse
import csv
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING

from .._files import atomic_write, write_text
from ..errors import (
    ControlWarning,
)
from ._arm import add_arm_options, load_arm
from ._common import (
    MAPPING_CHOICES,
    HelpFormatter,
    Renamed,
    Subparsers,
    add_joint_damping_option,
    add_limits_option,
    add_motors_option,
    add_output_options,
    add_placement_std_option,
    cli_syntax,
    fail,
    out_dir,
    output_path,
    show_progress,
    warn_large_link_errors,
)
from ._paths import start_configuration

if TYPE_CHECKING:
    from ..arm import Arm
    from ..studies.compare import Comparison

COMPARE_EPILOG = """\
examples:
  taskspace compare --example panda --out results/compare
  taskspace compare --two-link --mapping inverse transpose --out results/compare

writes into --out:
  NAME.md, NAME.csv   one row per mapping (a refused mapping is reported, not fatal)
"""


def add_parser(subparsers: Subparsers) -> argparse.ArgumentParser:
    """Add ``taskspace compare`` to ``subparsers``; return its parser."""
    p = subparsers.add_parser(
        "compare",
        help="compare J⁻¹, pinv, dls and Jᵀ on one arm near a singularity, with link errors",
        description="Run the four mappings on one arm (default ur5) along a path that passes "
        "near a singularity, the true arm having link errors the controller does not know. "
        "Tabulates "
        "peak/RMS error, peak joint speed, minimum manipulability and controller time per step "
        "into NAME.md and NAME.csv.",
        epilog=COMPARE_EPILOG,
        formatter_class=HelpFormatter,
    )
    add_arm_options(p)
    p.add_argument(
        "--mapping",
        "--mappings",
        action=Renamed,
        old=("--mappings",),
        nargs="+",
        choices=MAPPING_CHOICES,
        default=None,
        metavar="MAPPING",
        help=f"mappings to compare, among {' '.join(MAPPING_CHOICES)} (default all but osc; "
        "inverse only when J is square, i.e. the task has as many rows as the arm has joints; "
        "--mappings: deprecated spelling)",
    )
    p.add_argument("--duration", type=float, default=4.0, help="simulated time [s] (%(default)s)")
    p.add_argument("--dt", type=float, default=1e-3, help="control period [s] (%(default)s)")
    add_placement_std_option(p, 0.005)
    p.add_argument("--seed", type=int, default=0, help="seed of the link errors (%(default)s)")
    add_motors_option(p)
    add_joint_damping_option(p)
    add_limits_option(p)
    add_output_options(p, "compare")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Compare the mappings; write NAME.md and NAME.csv. Exit code 1 if all were refused."""
    from ..studies.compare import COLUMNS, MAPPINGS

    out = out_dir(args.out)
    stem = output_path(out, args.name)
    arm = load_arm(args, default_example="ur5")
    mappings = args.mapping
    if mappings is None:  # default: every mapping the task's Jacobian admits
        mappings = [m for m in MAPPINGS if m != "inverse" or arm.task_dim == arm.nv]
        if "inverse" not in mappings:
            print(
                f"inverse: not applicable, J is {arm.task_dim}x{arm.nv} (J⁻¹ needs a square "
                "J; not run; pass --mapping inverse ... to see the refusal)"
            )
    warn_large_link_errors(arm, args.placement_std)
    with warnings.catch_warnings():  # one controller per mapping: say it once
        warnings.filterwarnings("once", category=ControlWarning)
        comp = _compare(args, arm, mappings)
    md = stem.with_suffix(".md")
    write_text(md, comp.to_markdown())
    path = stem.with_suffix(".csv")
    with atomic_write(path, "w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        for row in comp.rows:
            writer.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in row])
    print(comp.to_markdown())
    print(f"wrote {md}\nwrote {path}")
    if all(row.status.startswith("refused") for row in comp.rows):
        reasons = "; ".join(f"{row.mapping} {row.status} {row.message}" for row in comp.rows)
        reasons = cli_syntax(reasons)
        return fail(1, f"no mapping ran: {reasons}")
    return 0


def _compare(args: argparse.Namespace, arm: Arm, mappings: Sequence[str]) -> Comparison:
    from ..studies.compare import compare_mappings

    return compare_mappings(
        arm,
        mappings=mappings,
        q0=start_configuration(arm),
        duration=args.duration,
        dt=args.dt,
        link_error_std=args.placement_std,
        seed=args.seed,
        motors=args.motors == "on",
        joint_damping=args.joint_damping,
        progress=show_progress(args),
        limits=not args.no_limits,
    )
