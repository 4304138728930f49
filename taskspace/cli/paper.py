"""``taskspace paper``: the paper's two-link study (figures, the table of runs, the verdicts)."""

from __future__ import annotations

import argparse
import math

from ._common import HelpFormatter, Subparsers, UsageError, input_file, out_dir, show_progress

PAPER_EPILOG = """\
examples:
  taskspace paper --out results/                  # l2 = 5 m (primary) and 0.5 m (sensitivity)
  taskspace paper --out results/ --l2 5 --readings nog_u g_model --save-results
  taskspace paper --out docs/img/paper --docs docs/paper.md   # regenerate the docs page

readings (--readings): nog_model, nog_u (no g(q): Figs. 2-3), g_model, g_u (g(q): Fig. 4);
  *_model: voltages from the inverse motor model; *_u: the joint-space law u applied as volts

writes into --out:
  fig5_desired_x1_l2_*.png, fig6_desired_x2_l2_*.png, fig7_det_j_l2_*.png   Figs. 5-7
  fig8_9_10_readings_l2_*.png   ‖e‖ of the three controllers under every reading
  offset_l2_*.png               the same from q0 + --offset
  stability_l2_*.png            frozen-pose rate of the sampled loop along the path
  identification_l2_*.png       nominal J, eq. (10) J and online J (link errors, camera noise)
  paper_table.md                the report: runs, stability, identification, verdicts
  paper_table.csv               every run, one row each
  run_*.npz                     every run (with --save-results; taskspace.Result.load)
"""


def add_parser(subparsers: Subparsers) -> argparse.ArgumentParser:
    """Add ``taskspace paper`` to ``subparsers``; return its parser."""
    p = subparsers.add_parser(
        "paper",
        help="reproduce the paper's two-link study: figures, a table of runs and verdicts",
        description="Simulate the two-link arm of Fateh & Farhangfard (section 6) on PMDC motors "
        "with the paper's gains (set 1 and 2 with J⁻¹, set 2 with Jᵀ) under four readings of "
        "its set-up, with link-length errors and identification (nominal J, eq. (10), online), "
        "from the path and from q0 + 0.01 rad, with the frozen-pose stability of every loop; "
        "print the report and the verdict on each claim, and write figures and tables into "
        "--out. 60 runs in 2 processes by default (timings: docs/paper.md).",
        epilog=PAPER_EPILOG,
        formatter_class=HelpFormatter,
    )
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the figures and tables")
    _add_study_options(p)
    p.add_argument("--workers", type=int, default=2, help="processes to run in (2)")
    p.add_argument(
        "--docs",
        metavar="FILE",
        help="also rewrite the generated block of this Markdown page (docs/paper.md)",
    )
    p.add_argument("--save-results", action="store_true", help="also write every run as .npz")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def _add_study_options(p: argparse.ArgumentParser) -> None:
    """What the study runs: --l2, --readings, --duration, --hold, --dt, --offset,
    --stability-step."""
    p.add_argument(
        "--l2",
        type=float,
        nargs="+",
        default=[5.0, 0.5],
        metavar="M",
        help="second link length(s) [m]; the first is the primary case (default: 5 0.5, the "
        "paper's 5 m, then 0.5 m as a sensitivity run)",
    )
    p.add_argument(
        "--readings",
        nargs="+",
        default=["nog_model", "nog_u", "g_model", "g_u"],
        choices=["nog_model", "nog_u", "g_model", "g_u"],
        metavar="R",
        help="readings of the set-up to run (default: all four, see below)",
    )
    p.add_argument(
        "--duration", type=float, default=5.0, help="duration of the desired motion [s] (5)"
    )
    p.add_argument(
        "--hold", type=float, default=1.0, help="extra simulated time at the end point [s] (1)"
    )
    p.add_argument("--dt", type=float, default=1e-3, help="control period [s] (%(default)s)")
    p.add_argument(
        "--offset",
        type=float,
        default=0.01,
        help="start offset of the robustness runs [rad] on both joints; 0 for none (0.01)",
    )
    p.add_argument(
        "--stability-step",
        type=float,
        default=0.2,
        metavar="S",
        help="spacing of the frozen poses along the path [s]; 0 skips the analysis (0.2)",
    )


def _check(args: argparse.Namespace) -> None:
    for option, value, top in (
        ("--offset", args.offset, 0.5),
        ("--stability-step", args.stability_step, math.inf),
    ):
        if not (math.isfinite(value) and 0.0 <= value < top):
            bound = f"in [0, {top:g}) rad" if math.isfinite(top) else "≥ 0 s"
            raise UsageError(f"{option} must be {bound} (0 for none), got {value:g}")


def run(args: argparse.Namespace) -> int:
    """Run the paper's study into ``--out``; print the report. Exit code 0."""
    from ..studies.paper import run_paper_study
    from ..studies.paper_report import update_docs

    _check(args)
    docs = input_file(args.docs, "--docs") if args.docs else None
    out = out_dir(args.out)
    study = run_paper_study(
        out,
        l2_values=args.l2,
        duration=args.duration,
        hold=args.hold,
        dt=args.dt,
        readings=args.readings,
        offset=args.offset,
        stability_step=args.stability_step,
        save_results=args.save_results,
        workers=args.workers,
        progress=show_progress(args),
    )
    print(study.to_markdown())
    if docs is not None:
        update_docs(docs, study)
        print(f"updated the generated block of {docs}")
    print(
        f"wrote {len(study.files)} files to {out}; {study.settings['n_runs']} runs, "
        f"{study.settings['cpu_s']:.0f} s of CPU time in the runs"
    )
    return 0
