"""Verdicts of the benchmark table, computed from the measured numbers only.

A goal is judged on both clocks (wall and CPU time of the benchmark process): it is
"met" only when both figures meet it, "MISSED" when neither does, and says which clock
met it otherwise (a loaded machine inflates the wall clock; CPU time hides waiting).
A NaN figure (not measured) gives "not measured", never "met".
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence

MET, MISSED, NOT_MEASURED = "met", "MISSED", "not measured"


def meets(value: float, goal: float, at_least: bool) -> bool:
    """Does ``value`` meet ``goal`` (``value >= goal`` if ``at_least``, else ``<=``)?

    NaN on either side never meets a goal.
    """
    if math.isnan(value) or math.isnan(goal):
        return False
    return value >= goal if at_least else value <= goal


def verdict(wall: float, cpu: float, goal: float, at_least: bool = True) -> str:
    """The verdict text of one goal from the wall-clock and CPU-time figures."""
    if math.isnan(goal):
        return ""
    if math.isnan(wall) or math.isnan(cpu):
        return NOT_MEASURED
    on_wall, on_cpu = meets(wall, goal, at_least), meets(cpu, goal, at_least)
    if on_wall and on_cpu:
        return MET
    if not on_wall and not on_cpu:
        return MISSED
    return f"{MISSED} (met on {'wall' if on_wall else 'CPU'} time only)"


def median_ratio(num: Sequence[float], den: Sequence[float]) -> float:
    """Median over rounds of ``num[k] / den[k]`` (times of one round: same load for both).

    NaN when either side was not measured (empty).
    """
    if not num or not den:
        return math.nan
    if len(num) != len(den):
        raise ValueError(f"{len(num)} against {len(den)} rounds: time both in the same rounds")
    return statistics.median(a / b for a, b in zip(num, den, strict=True))
