"""The paper's two-link study (section 6): four readings, identification, offsets, verdicts."""

from __future__ import annotations

import argparse
import os
import time

from taskspace.studies.paper import PAPER_CASES, READINGS, run_paper_study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="results/two_link_paper", help="output folder")
    parser.add_argument(
        "--quick", action="store_true", help="l2 = 5 m, one reading, a 0.5 s motion"
    )
    args = parser.parse_args()
    quick = args.quick or os.environ.get("TASKSPACE_QUICK") == "1"

    # The paper's gains, as printed (section 6); with J⁻¹ they act as joint-space gains
    # (KP [N·m/rad], KI [N·m/(rad·s)], KD [N·m·s/rad]), with Jᵀ as task-space gains
    # (KP [N/m], KI [N/(m·s)], KD [N·s/m]) -- see taskspace.controller.
    for case in PAPER_CASES:
        print(f"Fig. {case.figure}, {case.label}: {case.gains} (paper: ≈ {case.paper_peak:g} m)")
    for reading in READINGS:
        print(f"reading {reading.key}: {reading.label} ({reading.figures})")

    start = time.perf_counter()
    study = run_paper_study(
        args.out,
        l2_values=(5.0,) if quick else (5.0, 0.5),  # link 2 [m]: the text's 5 m, then 0.5 m
        duration=0.5 if quick else 5.0,  # duration of the desired motion [s]
        hold=0.1 if quick else 1.0,  # time held at the end point [s]
        readings=("g_model",) if quick else tuple(r.key for r in READINGS),
        offset=0.0 if quick else 0.01,  # start offset of the robustness runs [rad]
        stability_step=0.25 if quick else 0.2,  # spacing of the frozen poses [s]
        workers=1 if quick else 2,  # processes (this script is guarded by __main__)
    )
    print(study.to_markdown())
    print(f"{len(study.files)} files in {args.out} ({time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
