"""A Monte Carlo sweep in lock-step batches against one simulation at a time, per core.

The goal: a 1000-run Monte Carlo sweep >= 5x faster per core than one simulation at a
time. Two cases, each ``--runs`` runs of ``ts.RunSpec(link_error=ε, seed=k)`` (every run
its own true arm, link lengths off by ``ε z``):

* *PMDC paper case*: the two-link arm on ``DCMotor.paper_default()`` motors, Jᵀ with
  gravity compensation, the paper's path (``RunSpec()`` defaults);
* *Panda*: the Panda position task on ideal torque drives, Jᵀ + g(q), a circle, the
  joint limits on.

Both sides run in this one process (one core): *batch* is the sweep's default runner
(``taskspace.studies.sweep_batch.run_specs``, chunks of ``DEFAULT_BATCH`` specs, what each
worker process of ``ts.sweep`` does), *one at a time* is ``run_spec`` per spec (what a
worker did before). One-at-a-time is timed on every ``--sample``-th spec, interleaved with
the batches (each chunk of specs: its batch, then its sampled specs one at a time), so a
load burst hits both; its rows must equal the batch's (all fields but the timings) or the
benchmark stops. Figures: wall clock and CPU time of this process per run; the ratios
are one-at-a-time over batch; the verdict needs both clocks to meet the goal.

The compiled loop. Where the ``taskspace_loop`` extension is installed, a second table
times the same specs with ``loop="auto"`` (the compiled loop, one run at a time: it has
no lock-step form): the sweep's runner ``run_specs(chunk, loop="auto")`` (setup shared
across the chunk) against ``run_spec(spec, loop="auto")`` one at a time, rows checked
equal (to each other; they equal the Python loop's rows to ~1e-12, not bit for bit).
Its ratios compare like with like (the same loop on both sides). Two more columns set
the compiled runner against the Python runs of the first table: against one at a time
(what the compiled loop gains alone) and against the lock-step batch (whether the sweep
should take the compiled loop per run where it is installed: "yes" when it is faster
on both clocks).

    python benchmarks/batch.py [--runs 1000] [--sample 10] [--duration 1] [--quick]
"""

# ruff: noqa: E402  (the BLAS thread count must be set before numpy is imported)
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core per process, as a sweep worker

import argparse
import platform
import sys
import time
import warnings
from typing import NamedTuple

import taskspace as ts
from taskspace.compiled import extension
from taskspace.errors import SimulationWarning
from taskspace.studies.sweep_batch import DEFAULT_BATCH, run_specs
from taskspace.studies.sweep_rows import new_row
from taskspace.studies.sweep_run import RunSpec, build_run, run_spec

GOAL = 5.0
"""Per-core speed-up the batch must reach on both clocks (one at a time / batch)."""

CASES = {
    "PMDC paper case (two-link, motors)": {"arm": "two_link"},
    "Panda position task (torque, limits on)": {"arm": "panda"},
}


class Timing(NamedTuple):
    """Seconds per run on both clocks."""

    wall: float
    cpu: float


def _clocks() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _strip(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    return [{k: v for k, v in r.items() if k not in ("wall_time", "sim_rate")} for r in rows]


def measure(specs: list[RunSpec], sample: int, loop: str = "python") -> tuple[Timing, Timing, int]:
    """Per-run (batch, one-at-a-time) timings; one-at-a-time on every ``sample``-th spec.

    ``loop``: both sides' (``run_specs(chunk, loop)`` and ``run_spec(spec, loop)``).
    """
    batch_w = batch_c = one_w = one_c = 0.0
    n_one = 0
    for start in range(0, len(specs), DEFAULT_BATCH):
        chunk = specs[start : start + DEFAULT_BATCH]
        w0, c0 = _clocks()
        rows = run_specs(chunk, loop)
        w1, c1 = _clocks()
        batch_w, batch_c = batch_w + w1 - w0, batch_c + c1 - c0
        picked = [k for k in range(len(chunk)) if (start + k) % sample == 0]
        w0, c0 = _clocks()
        alone = [run_spec(chunk[k], loop) for k in picked]
        w1, c1 = _clocks()
        one_w, one_c, n_one = one_w + w1 - w0, one_c + c1 - c0, n_one + len(picked)
        if _strip(alone) != _strip([rows[k] for k in picked]):
            sys.exit("the batch rows differ from the one-at-a-time rows: benchmark stopped")
    n = len(specs)
    return Timing(batch_w / n, batch_c / n), Timing(one_w / n_one, one_c / n_one), n_one


def verdict(wall_ratio: float, cpu_ratio: float, goal: float = GOAL) -> str:
    """``"meets the goal"`` when both ratios reach it, else what is missing."""
    if wall_ratio >= goal and cpu_ratio >= goal:
        return f"meets the goal (>= {goal:g}x on both clocks)"
    return f"misses the goal ({min(wall_ratio, cpu_ratio):.2f}x < {goal:g}x)"


def compiled_kind(spec: RunSpec) -> tuple[str, str]:
    """Which loop ``simulate(loop="auto")`` takes for ``spec``, and why (``meta["loop"]``)."""
    s = spec.resolved()
    run = build_run(s, new_row(s))
    res = ts.simulate(run.plant, run.controller, run.path, 0.01, s.dt, run.q0, loop="auto")
    loop = res.meta["loop"]
    return str(loop["kind"]), str(loop.get("reason", ""))


def should_use(compiled: Timing, python_batch: Timing) -> str:
    """``"yes"`` when the compiled runner is faster per run on both clocks."""
    faster = compiled.wall < python_batch.wall and compiled.cpu < python_batch.cpu
    return "yes" if faster else "no"


def compiled_table(cases: list[tuple[str, list[RunSpec], Timing, Timing]], sample: int) -> None:
    """The second table: the compiled loop per run (module docstring)."""
    module, why = extension()
    if module is None:
        print(f"\nno compiled table: the compiled loop is not installed ({why})")
        return
    head = [
        "case",
        "loop taken",
        "runner wall/run",
        "one wall/run",
        "wall ratio",
        "runner CPU/run",
        "one CPU/run",
        "CPU ratio",
        "vs Python one at a time (wall / CPU)",
        "vs Python lock-step (wall / CPU)",
        "sweep should take it",
    ]
    print('\n# The compiled loop per run (loop="auto"), the same specs\n')
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for name, specs, py_batch, py_one in cases:
        kind, reason = compiled_kind(specs[0])
        if kind != "compiled":  # e.g. the Python loop changed since the extension was checked
            print(f"| {name} | {kind} ({reason[:120]}) |" + " not measured |" * (len(head) - 2))
            continue
        runner, one, _ = measure(specs, sample, loop="auto")
        cells = [
            name,
            kind,
            f"{runner.wall * 1e3:.1f} ms",
            f"{one.wall * 1e3:.1f} ms",
            f"{one.wall / runner.wall:.2f}x",
            f"{runner.cpu * 1e3:.1f} ms",
            f"{one.cpu * 1e3:.1f} ms",
            f"{one.cpu / runner.cpu:.2f}x",
            f"{py_one.wall / runner.wall:.2f}x / {py_one.cpu / runner.cpu:.2f}x",
            f"{py_batch.wall / runner.wall:.2f}x / {py_batch.cpu / runner.cpu:.2f}x",
            should_use(runner, py_batch),
        ]
        print("| " + " | ".join(cells) + " |", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1000, help="Monte Carlo runs per case")
    parser.add_argument("--sample", type=int, default=10, help="time one-at-a-time on 1 in N")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated s per run")
    parser.add_argument("--link-error", type=float, default=0.05, help="ε of the link lengths")
    parser.add_argument("--quick", action="store_true", help="64 runs of 0.2 s (a smoke run)")
    parser.add_argument("--python-only", action="store_true", help="no compiled-loop table")
    args = parser.parse_args(argv)
    runs, duration = (64, 0.2) if args.quick else (args.runs, args.duration)
    warnings.simplefilter("ignore", SimulationWarning)  # as in a sweep's workers
    print(
        f"# Monte Carlo batches vs one at a time ({platform.python_version()}, "
        f"{platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f})"
    )
    print(
        f"{runs} runs of {duration:g} s per case, ε = {args.link_error:g}, one process; "
        f"one-at-a-time timed on 1 in {args.sample} runs, interleaved\n"
    )
    head = [
        "case",
        "batch wall/run",
        "one wall/run",
        "wall ratio",
        "batch CPU/run",
        "one CPU/run",
        "CPU ratio",
        "goal",
        "verdict",
    ]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    measured = []
    for name, fields in CASES.items():
        specs = ts.sweep_grid(
            **fields, link_error=args.link_error, seed=range(runs), duration=duration
        )
        batch, one, _ = measure(specs, args.sample)
        measured.append((name, specs, batch, one))
        wr, cr = one.wall / batch.wall, one.cpu / batch.cpu
        cells = [
            name,
            f"{batch.wall * 1e3:.1f} ms",
            f"{one.wall * 1e3:.1f} ms",
            f"{wr:.2f}x",
            f"{batch.cpu * 1e3:.1f} ms",
            f"{one.cpu * 1e3:.1f} ms",
            f"{cr:.2f}x",
            f">= {GOAL:g}x",
            verdict(wr, cr),
        ]
        print("| " + " | ".join(cells) + " |", flush=True)
    if not args.python_only:
        compiled_table(measured, args.sample)
    print(f"\nload average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
