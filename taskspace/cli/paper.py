"""``taskspace paper``: the paper's two-link study (Figs. 5-10 and a table of errors)."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import (
    HelpFormatter,
    out_dir,
    show_progress,
)

PAPER_EPILOG = """\
examples:
  taskspace paper --out results/                  # l2 = 5 m and 0.5 m
  taskspace paper --out results/ --l2 0.5 --save-results

writes into --out:
  fig5_desired_x1_l2_*.png ... fig10_inverse_vs_transpose_l2_*.png   Figs. 5-10 per l2
  paper_table.md, paper_table.csv     peak and RMS tracking error of every run
  run_*.npz                           every run (with --save-results; taskspace.Result.load)
"""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``taskspace paper`` to ``subparsers``; return its parser."""
    p = subparsers.add_parser(
        "paper",
        help="reproduce the paper's two-link study: Figs. 5-10 and a table of errors",
        description="Simulate the two-link arm of Fateh & Farhangfard (section 6) on PMDC motors "
        "with the paper's gains (set 1 and 2 with J⁻¹, set 2 with Jᵀ) and write Figs. 5-10 "
        "(PNG) and paper_table.md / .csv into --out. Takes about 4 s on 2 idle cores, "
        "5-11 s under load.",
        epilog=PAPER_EPILOG,
        formatter_class=HelpFormatter,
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
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the paper's study into ``--out``; print the table. Exit code 0."""
    from ..studies.paper import run_paper_study

    out = out_dir(args.out)
    study = run_paper_study(
        out,
        l2_values=args.l2,
        duration=args.duration,
        hold=args.hold,
        dt=args.dt,
        save_results=args.save_results,
        progress=show_progress(args),
    )
    print(study.to_markdown())
    print(f"wrote {len(study.files)} files to {out}")
    return 0
