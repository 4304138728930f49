"""J⁻¹, J⁺, DLS and Jᵀ side by side near a singularity, with link errors in the true arm."""

from __future__ import annotations

import argparse
import os

from taskspace.studies.compare import compare_mappings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="one arm, a 1 s run (for tests)")
    args = parser.parse_args()
    quick = args.quick or os.environ.get("TASKSPACE_QUICK") == "1"

    # (arm, task): UR5 "pose" has a square 6×6 J, so J⁻¹ can run; "position" tasks are
    # rectangular (3×6, 3×7) and J⁻¹ is refused. Gains per mapping from gains.suggest:
    # KP [N/m] with Jᵀ, [N·m/rad] with J⁻¹ / J⁺ / DLS (bandwidth 10 rad/s).
    scenarios = (
        [("panda", "position")]
        if quick
        else [("ur5", "position"), ("panda", "position"), ("ur5", "pose")]
    )
    for arm, task in scenarios:
        comp = compare_mappings(
            arm,
            task,
            duration=1.0 if quick else 4.0,  # [s], out to the near-singular point and back
            link_error_std=(0.005, 0.005),  # true-arm placement errors: 5 mm, 5 mrad
            bandwidth=10.0,  # [rad/s]
        )
        print(comp.to_markdown())


if __name__ == "__main__":
    main()
