"""The closed-loop benchmark's table: rows, goal cells and verdicts from the timings.

``run.py`` measures; this module turns the per-round times into the printed Markdown
table (:func:`case_rows`, :func:`table`), the verdict summary under it
(:func:`summary`) and the docs block (:func:`write_docs`). Every verdict comes from
``verdicts.verdict`` on the figures of the row; a loop that did not run in a case (the
compiled loop where it does not cover the case, a reference that cannot do its work)
gets a row that says so and why, with no figures and "not measured" goals.
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path
from typing import NamedTuple

from verdicts import (  # type: ignore[import-not-found]
    MET,
    MISSED,
    NOT_MEASURED,
    median_ratio,
    verdict,
)

LEAN_GOAL, CPP_GOAL = 1.5, 2.0
"""taskspace ≥ 1.5× as fast as the lean hand loop; its time ≤ 2× the C++ floor's."""
PY, COMPILED = "taskspace Python", "taskspace compiled"
DEFAULTS = "taskspace defaults (limits on)"
LEAN, LEAN_NP = "lean hand loop", "lean hand loop, numpy"
CPP, RTB = "C++ floor", "roboticstoolbox"
TASKSPACE = (PY, COMPILED, DEFAULTS)
ORDER = (PY, COMPILED, DEFAULTS, LEAN, LEAN_NP, CPP, RTB)
"""The order of a case's rows (timed or not)."""
GOALS = ("×RT", "vs lean", "vs C++")
"""Short names of the three goals (the summary's words)."""
NOT_COVERED, NOT_RUN = "not covered", "not run"
"""The loop cell's words for a compiled loop that does not cover the case, a reference
that does not run it; the reason follows (``Result.meta["loop"]``, or the reference's)."""

HEAD = (
    "case", "loop", "×RT wall", "×RT CPU", "speed vs lean wall / CPU", "time vs C++ wall / CPU",
    "goal ×RT", "goal vs lean", "goal vs C++",
)  # fmt: skip
LEFT = {0, 1, 6, 7, 8}
"""Left-aligned (text) columns."""


class Timing(NamedTuple):
    """Per-round times [s] of one loop of one case, and its simulated duration [s]."""

    wall: list[float]
    cpu: list[float]
    duration: float

    def rate(self, clock: str) -> float:
        """Median simulated seconds per second on ``clock`` ("wall" or "cpu")."""
        times = self.wall if clock == "wall" else self.cpu
        return self.duration / statistics.median(times) if times else math.nan


def num(v: float) -> str:
    """A figure with three significant digits (integers from 1000 on); NaN prints "—"."""
    if math.isnan(v):
        return "—"
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"


def ratio(timings: dict[str, Timing], top: str, bottom: str, clock: str) -> float:
    """Median per-round ratio of the times per simulated second of ``top`` over ``bottom``.

    NaN when either loop was not timed in this case.
    """
    if top not in timings or bottom not in timings:
        return math.nan
    a, b = timings[top], timings[bottom]
    ta = [t / a.duration for t in (a.wall if clock == "wall" else a.cpu)]
    tb = [t / b.duration for t in (b.wall if clock == "wall" else b.cpu)]
    return median_ratio(ta, tb)


def _goal_cell(text: str, judged: str) -> str:
    return "" if not judged else f"{text} {judged}"


def goal_cells(goal: float, rates: tuple[float, ...]) -> tuple[str, str, str]:
    """The three goal cells of a taskspace row from its six figures.

    ``rates`` = (×RT wall, ×RT CPU, speed vs lean wall, CPU, time vs C++ wall, CPU);
    NaN figures give "not measured", a NaN ``goal`` no ×RT verdict.
    """
    rw, rc, lw, lc, cw, cc = rates
    return (
        _goal_cell(f"≥ {goal:g}×", verdict(rw, rc, goal)),
        _goal_cell(f"≥ {LEAN_GOAL:g}×", verdict(lw, lc, LEAN_GOAL)),
        _goal_cell(f"≤ {CPP_GOAL:g}×", verdict(cw, cc, CPP_GOAL, at_least=False)),
    )


def case_rows(
    label: str, goal: float, timings: dict[str, Timing], absent: dict[str, str]
) -> list[tuple[str, ...]]:
    """The table rows of one case: timed loops, then the loops that did not run.

    ``absent`` maps a loop label to why it did not run (e.g. the compiled loop's
    ``Result.meta["loop"]["reason"]``); its row has no figures, and a taskspace row
    among them "not measured" goals.
    """
    rows: dict[str, tuple[str, ...]] = {}
    for name, t in timings.items():
        rates = (
            t.rate("wall"), t.rate("cpu"),
            *(1 / ratio(timings, name, LEAN, c) for c in ("wall", "cpu")),
            *(ratio(timings, name, CPP, c) for c in ("wall", "cpu")),
        )  # fmt: skip
        goals = goal_cells(goal, rates) if name in TASKSPACE else ("", "", "")
        rows[name] = (
            label, name, num(rates[0]), num(rates[1]), f"{num(rates[2])} / {num(rates[3])}",
            f"{num(rates[4])} / {num(rates[5])}", *goals,
        )  # fmt: skip
    for name, why in absent.items():
        goals = goal_cells(goal, (math.nan,) * 6) if name in TASKSPACE else ("", "", "")
        word = NOT_COVERED if name in TASKSPACE else NOT_RUN
        rows[name] = (label, f"{name}, {word}: {why}", "—", "—", "— / —", "— / —", *goals)
    rank = {name: k for k, name in enumerate(ORDER)}
    return [rows[name] for name in sorted(rows, key=lambda n: rank.get(n, len(ORDER)))]


def table(rows: list[tuple[str, ...]]) -> str:
    """The rows as an aligned Markdown table (text columns left, numbers right)."""
    lines = [HEAD, *rows]
    widths = [max(len(line[i]) for line in lines) for i in range(len(HEAD))]

    def fmt(line: tuple[str, ...]) -> str:
        cells = (
            c.ljust(w) if i in LEFT else c.rjust(w)
            for i, (c, w) in enumerate(zip(line, widths, strict=True))
        )
        return "| " + " | ".join(cells) + " |"

    rule = "|" + "|".join(
        (":" + "-" * (w + 1)) if i in LEFT else ("-" * (w + 1) + ":")
        for i, w in enumerate(widths)
    ) + "|"  # fmt: skip
    return "\n".join([fmt(HEAD), rule, *(fmt(r) for r in rows)])


def loop_of(cell: str) -> str:
    """The taskspace loop label of a row's loop cell ("" for a reference's row)."""
    for name in TASKSPACE:
        if cell == name or cell.startswith(f"{name}, "):
            return name
    return ""


def summary(rows: list[tuple[str, ...]]) -> list[str]:
    """Per taskspace loop: how many of its goals are met, which are missed and which are
    not measured, read from the goal cells of the table (the verdicts)."""
    out = []
    for name in TASKSPACE:
        judged = [
            (r[0], goal, cell)
            for r in rows
            if loop_of(r[1]) == name
            for goal, cell in zip(GOALS, r[6:9], strict=True)
            if cell
        ]
        if not judged:
            continue
        met = sum(cell.endswith(f" {MET}") for _, _, cell in judged)
        parts = [f"{name}: {met} of {len(judged)} goals met"]
        for word in (MISSED, NOT_MEASURED):
            which: dict[str, list[str]] = {}
            for case, goal, cell in judged:
                if word in cell:
                    which.setdefault(case, []).append(goal)
            if which:
                cases = "; ".join(f"{case} ({', '.join(g)})" for case, g in which.items())
                parts.append(f"{word.lower()}: {cases}")
        out.append(" — ".join(parts))
    return out


LEGEND = (
    "×RT: simulated seconds per second (wall clock, CPU time of this process), medians of "
    "{repeat} interleaved rounds of {duration:g} s runs (roboticstoolbox: {rtb:g} s).\n"
    "speed vs lean: how many times faster than the lean hand loop (> 1: faster); time vs C++: "
    "time over the C++ floor's (1 = as fast); both medians of the per-round ratios.\n"
    "Goals (the taskspace rows): ≥ the case's real-time factor, ≥ {lean:g}× the lean loop's "
    "speed, ≤ {cpp:g}× the C++ floor's time; met = met on both clocks; a loop that did not "
    "run the case (not covered, not run: the reason follows) has its goals not measured."
)
START, END = "<!-- run.py table: start -->", "<!-- run.py table: end -->"


def write_docs(path: Path, text: str) -> None:
    """Replace the block between :data:`START` and :data:`END` in ``path`` by ``text``."""
    doc = path.read_text()
    if START not in doc or END not in doc:
        raise SystemExit(f"{path} has no '{START}' … '{END}' block to replace")
    head, rest = doc.split(START, 1)
    _, tail = rest.split(END, 1)
    path.write_text(f"{head}{START}\n{text}\n{END}{tail}")
