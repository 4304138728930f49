"""The Monte Carlo goal line of ``run.py``: ``batch.py``'s measurement, judged on both clocks.

The goal: a 1000-run Monte Carlo sweep ≥ 5× faster per core in lock-step batches than
one simulation at a time. :func:`lines` runs ``batch.measure`` (the sweep's batch runner
against ``run_spec`` one at a time, interleaved in this process, rows checked equal) for
each of ``batch.CASES`` and returns one line per case with both clocks' ratios and the
verdict of ``verdicts.verdict`` (or "not measured" and why, when ``batch.py`` stops
because the batch rows differ from the one-at-a-time rows). The quick form (``run.py``'s default) is
``batch.py --quick``'s size, 64 runs of 0.2 s, and says so in its line: the goal's
1000-run sweep is ``run.py --with-batch`` (or ``python benchmarks/batch.py``). Where the
compiled loop is installed, the line adds the sweep's runner with ``loop="auto"`` (the
compiled loop per run: ``batch.measure(..., loop="auto")``), figures only: the goal's
verdict is the lock-step batch's, as in ``batch.py``.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import batch as bench_batch  # type: ignore[import-not-found]
from batch import Timing  # type: ignore[import-not-found]
from verdicts import verdict  # type: ignore[import-not-found]

import taskspace as ts
from taskspace.compiled import extension
from taskspace.errors import SimulationWarning

LINK_ERROR = 0.05
"""ε of the runs' link lengths (``batch.py``'s default)."""


class Size(NamedTuple):
    """How many runs of how long, and one-at-a-time timed on every ``sample``-th."""

    runs: int
    duration: float
    sample: int


QUICK, FULL = Size(64, 0.2, 10), Size(1000, 1.0, 10)
"""``batch.py --quick``'s size and its default (the goal's 1000 runs)."""
SMOKE = Size(16, 0.05, 8)
"""``run.py --quick``'s size (a smoke run of the line, not a measurement to judge by)."""


def line(name: str, size: Size, wall_ratio: float, cpu_ratio: float, compiled: str = "") -> str:
    """One printed line: the measured ratios and the verdict against ``batch.GOAL``.

    ``compiled``: the clause of :func:`compiled_clause` (empty: not measured).
    """
    judged = verdict(wall_ratio, cpu_ratio, bench_batch.GOAL)
    form = "" if size.runs >= FULL.runs else " (quick form; run.py --with-batch: 1000 runs)"
    return (
        f"Monte Carlo, {name}: {size.runs} runs of {size.duration:g} s{form}, lock-step "
        f"batches {wall_ratio:.2f}× (wall) / {cpu_ratio:.2f}× (CPU) faster per core than one "
        f"simulation at a time (1 in {size.sample} timed); goal ≥ {bench_batch.GOAL:g}×: "
        f"{judged}{compiled}"
    )


def compiled_clause(runner: Timing, one: Timing, py_one: Timing) -> str:
    """The sweep's runner with ``loop="auto"`` (the compiled loop per run), no verdict.

    Its speed-up over one ``loop="auto"`` run at a time (like with like) and over the
    Python loop one at a time, both clocks.
    """
    return (
        f"; with loop='auto' (the compiled loop per run) the sweep's runner is "
        f"{one.wall / runner.wall:.2f}× / {one.cpu / runner.cpu:.2f}× one compiled run at a "
        f"time and {py_one.wall / runner.wall:.2f}× / {py_one.cpu / runner.cpu:.2f}× one "
        f"Python run at a time (wall / CPU)"
    )


def lines(size: Size) -> list[str]:
    """Measure every ``batch.CASES`` case at ``size``; its printed lines."""
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)  # as in a sweep's workers
        for name, fields in bench_batch.CASES.items():
            specs = ts.sweep_grid(
                **fields, link_error=LINK_ERROR, seed=range(size.runs), duration=size.duration
            )
            try:
                batch, one, _ = bench_batch.measure(specs, size.sample)
            except SystemExit as stop:  # batch.py stops when the rows differ: say so here
                out.append(f"Monte Carlo, {name}: not measured: {stop.code}")
                continue
            clause = ""
            if extension()[0] is not None:
                runner, one_c, _ = bench_batch.measure(specs, size.sample, loop="auto")
                clause = compiled_clause(runner, one_c, one)
            out.append(line(name, size, one.wall / batch.wall, one.cpu / batch.cpu, clause))
    return out
