"""The paper's two-link study (section 6): J⁻¹ with gain sets 1 and 2, Jᵀ with set 2, Figs. 5-10."""

from __future__ import annotations

import argparse
import os
import time

from taskspace.studies.paper import PAPER_CASES, run_paper_study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="results/two_link_paper", help="output folder")
    parser.add_argument("--quick", action="store_true", help="one l2, a 1 s motion (for tests)")
    args = parser.parse_args()
    quick = args.quick or os.environ.get("TASKSPACE_QUICK") == "1"

    # The paper's gains, as printed (section 6); with J⁻¹ they act as joint-space gains
    # (KP [N·m/rad], KI [N·m/(rad·s)], KD [N·m·s/rad]), with Jᵀ as task-space gains
    # (KP [N/m], KI [N/(m·s)], KD [N·s/m]) -- see taskspace.controller.
    for case in PAPER_CASES:
        print(
            f"{case.label}: KP = {case.kp:g}, KI = {case.ki:g}, KD = {case.kd:g} "
            f"(paper reports a peak error of about {case.paper_peak:g} m)"
        )

    start = time.perf_counter()
    study = run_paper_study(
        args.out,
        l2_values=(0.5,) if quick else (5.0, 0.5),  # link 2 [m]: the text's 5 m and 0.5 m
        duration=1.0 if quick else 5.0,  # duration of the desired motion [s]
        hold=0.2 if quick else 1.0,  # time held at the end point [s]
    )
    print(study.to_markdown())
    print(f"{len(study.files)} files in {args.out} ({time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
