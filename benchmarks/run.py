"""The closed-loop benchmark: taskspace next to a lean hand loop, a C++ floor and rtb.

One table, for the cases of ``cases.py`` (two-link arm, Panda position task, UR5 6-D pose
task, Panda position task through OSC, at 1 kHz on ideal torque drives; the PMDC paper
case on motors at 10 kHz physics):

* *taskspace Python*: ``ts.simulate`` with the built-in ``TaskSpaceController``
  (``limits=False``, as the references; ``loop="python"`` where ``simulate`` has a
  ``loop`` option);
* *taskspace compiled*: the same with ``loop="compiled"``; where the compiled loop does
  not cover the case (or is not installed) the row says "not covered" with the reason a
  ``loop="auto"`` run of the case records in ``Result.meta["loop"]``, and a timed run
  the compiled loop handed over to the Python loop turns the row into "not covered" too;
* *taskspace defaults (limits on)*: ``ts.simulate``'s defaults (``loop="auto"``: the
  compiled loop when it covers the run) with the default controller (joint-limit
  shaping on); which loop ran each taskspace row is printed under the table;
* *lean hand loop*: ``lean.py`` (Pinocchio and numpy, constants hoisted, references
  pre-sampled, one Jacobian pass per step; the same scheme, substeps, task, PID, gravity
  term and logging); on the two-joint cases its Python-floats version, which is faster
  there, with the numpy version on its own row (*lean hand loop, numpy*); the OSC case's
  is ``lean_osc.py``;
* *C++ floor*: ``floor.cpp``, the same loop in C++ on the same model (rebuilt from its
  numbers), compiled with g++ against the pin wheel's headers and ``libpinocchio_default``
  (skipped, with the reason, where that is not possible);
* *roboticstoolbox*: the ideal-drive Jᵀ cases in roboticstoolbox-python where it is
  installed (``pip install 'taskspace[bench]'``), over a shorter run (``--rtb-duration``).

A loop that cannot run a case has a row saying why ("not run: …"). Every run returns its
trajectory; the lean loop's and the C++ floor's must agree with taskspace's (``max |Δq|
≤ 1e-8 rad``, the commands to ``1e-6`` of their peak) or the benchmark stops: a
reference cannot silently do less work. Timings: wall clock and CPU time of this process,
medians over ``--repeat`` rounds in which every loop of a case runs once (interleaved, so
a load burst hits all alike); ratios are medians of the per-round ratios. Verdicts are
computed from the figures (``verdicts.py``, ``table.py``): a goal is met when both clocks
meet it. Under the table: the verdict count per taskspace loop and the Monte Carlo goal
line (``mc_goal.py``: ``batch.py``'s measurement, quick form unless ``--with-batch``).

    python benchmarks/run.py [--quick] [--repeat 5] [--duration 4] [--no-cpp] [--no-rtb]
                             [--with-batch | --no-batch] [--write-docs docs/scaling.md]
"""

# ruff: noqa: E402  (the BLAS thread count must be set before numpy is imported)
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread: CPU time = wall time when idle

import argparse
import datetime
import inspect
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

import taskspace as ts

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the folder is not a package

import cases as bench_cases  # type: ignore[import-not-found]
import floor as bench_floor  # type: ignore[import-not-found]
import lean as bench_lean  # type: ignore[import-not-found]
import lean_osc as bench_lean_osc  # type: ignore[import-not-found]
import rtb as bench_rtb  # type: ignore[import-not-found]
from table import (  # type: ignore[import-not-found]
    COMPILED,
    CPP,
    CPP_GOAL,
    DEFAULTS,
    END,
    LEAN,
    LEAN_GOAL,
    LEAN_NP,
    LEGEND,
    PY,
    RTB,
    START,
    Timing,
    case_rows,
    summary,
    table,
    write_docs,
)  # fmt: skip

Case = bench_cases.Case
Runner = Callable[[float], dict[str, np.ndarray]]
Q_TOL, U_TOL = 1e-8, 1e-6
"""Agreement with taskspace: max |Δq| [rad] and max |Δu| / max |u|."""
__all__ = ["END", "START", "main", "write_docs"]  # write_docs, START, END: the docs block

LOOPS_RAN: dict[tuple[str, str], list[dict[str, str]]] = {}
"""(case, row) -> the ``Result.meta["loop"]`` records of its timed runs (which loop ran)."""


def _series(
    res: ts.Result | dict[str, np.ndarray], key: tuple[str, str] | None = None
) -> dict[str, np.ndarray]:
    """``q`` and the command ``u`` (voltages on motors, else torques) of a run.

    For a taskspace run, ``key`` records which loop produced it (``meta["loop"]``).
    """
    if isinstance(res, ts.Result):
        if key is not None:
            LOOPS_RAN.setdefault(key, []).append(_loop_record(res))
        u = res.voltage if not np.isnan(res.voltage).all() else res.torque
        return {"q": res.q, "u": u}
    return {"q": res["q"], "u": res["u"]}


def _loop_record(res: ts.Result) -> dict[str, str]:
    ran = res.meta.get("loop")
    if ran is None:
        return {"kind": "python", "reason": "no loop= option in this taskspace version"}
    return {"kind": str(ran.get("kind")), "reason": str(ran.get("reason"))}


def loop_option() -> bool:
    """Does ``ts.simulate`` take a ``loop=`` option (python / compiled)?"""
    return "loop" in inspect.signature(ts.simulate).parameters


def compiled_status(case: Case) -> str:
    """Empty if the compiled loop runs ``case`` here, else why not (``Result.meta["loop"]``).

    A short ``loop="auto"`` run of the case: the reason is the run's own record, the one
    ``simulate`` gives when the compiled loop does not cover it (or is not installed).
    """
    if not loop_option():
        return "ts.simulate has no loop= option in this taskspace version"
    ran = _loop_record(bench_cases.taskspace_run(case, 10 * case.dt, loop="auto"))
    return "" if ran["kind"] == "compiled" else ran["reason"]


def floats(case: Case) -> bool:
    """Is there a Python-floats lean loop for this case (two joints, two position rows)?"""
    return (
        case.arm.nv == 2 and case.arm.task_dim == 2 and not case.pose
        and case.mapping == "transpose"
    )  # fmt: skip


def lean_runners(case: Case) -> dict[str, Runner] | str:
    """The lean hand loops of ``case`` (the reference first), or why there is none."""
    if case.mapping == "osc":
        if case.pose or case.plant.motor_arrays is not None:
            return "no lean OSC loop for pose tasks or motors"
        return {LEAN: lambda d: _series(bench_lean_osc.lean_run_osc(case, d))}
    if case.mapping != "transpose":
        return f"no lean loop for the {case.mapping!r} mapping"
    if floats(case):  # the floats loop is the reference; the numpy one is shown too
        return {
            LEAN: lambda d: _series(bench_lean.lean_run_floats(case, d)),
            LEAN_NP: lambda d: _series(bench_lean.lean_run(case, d)),
        }
    return {LEAN: lambda d: _series(bench_lean.lean_run(case, d))}


def _floor_runner(case: Case, floor: object) -> Runner | str:
    """The C++ floor's run of ``case``, or why it cannot run it (the model, the law)."""
    assert isinstance(floor, bench_floor.Floor)
    try:
        floor.handle(case)
    except ValueError as err:
        return str(err)
    return lambda d: _series(floor.run(case, d))


def runners(
    case: Case, floor: object, rtb: object, durations: tuple[float, float], compiled: bool
) -> tuple[dict[str, tuple[Runner, float]], dict[str, str]]:
    """The loops of one case (label -> (run for a duration, that duration [s])) and the
    loops that cannot run it here (label -> why; a global skip is noted once instead)."""
    duration, rtb_duration = durations
    py = {"loop": "python"} if loop_option() else {}
    run = bench_cases.taskspace_run
    out: dict[str, tuple[Runner, float]] = {
        PY: (lambda d: _series(run(case, d, **py), (case.label, PY)), duration),
    }
    absent: dict[str, str] = {}
    if compiled:
        out[COMPILED] = (
            lambda d: _series(run(case, d, loop="compiled"), (case.label, COMPILED)),
            duration,
        )
    out[DEFAULTS] = (lambda d: _series(run(case, d, True), (case.label, DEFAULTS)), duration)
    lean = lean_runners(case)
    if isinstance(lean, str):
        absent[LEAN] = lean
    else:
        out.update((label, (fn, duration)) for label, fn in lean.items())
    if isinstance(floor, bench_floor.Floor):
        cpp = _floor_runner(case, floor)
        if isinstance(cpp, str):
            absent[CPP] = cpp
        else:
            out[CPP] = (cpp, duration)
    if rtb is not None:
        if bench_rtb.supports(case):
            out[RTB] = (lambda d: _series(bench_rtb.run(rtb, case, d)), rtb_duration)
        else:
            absent[RTB] = bench_rtb.why_not(case)
    return out, absent


def time_case(
    loops: dict[str, tuple[Runner, float]], repeat: int
) -> tuple[dict[str, Timing], dict[str, dict[str, np.ndarray]]]:
    """Interleaved rounds: every loop once per round; timings and the last outputs."""
    outs: dict[str, dict[str, np.ndarray]] = {}
    timings = {label: Timing([], [], d) for label, (_, d) in loops.items()}
    for fn, d in loops.values():  # warm-up (imports, caches)
        fn(min(d, 0.01))
    for _ in range(repeat):
        for label, (fn, d) in loops.items():
            w0, c0 = time.perf_counter(), time.process_time()
            outs[label] = fn(d)
            timings[label].wall.append(time.perf_counter() - w0)
            timings[label].cpu.append(time.process_time() - c0)
    return timings, outs


def agreement(outs: dict[str, dict[str, np.ndarray]], notes: list[str], name: str) -> None:
    """Check every loop against taskspace Python; too large a gap stops the benchmark."""
    ref = outs[PY]
    parts = []
    for label, out in outs.items():
        if label == PY:
            continue
        n = len(out["q"])
        dq = float(np.max(np.abs(out["q"] - ref["q"][:n])))
        du = float(
            np.max(np.abs(out["u"] - ref["u"][:n])) / max(np.max(np.abs(ref["u"][:n])), 1e-300)
        )
        parts.append(f"{label} |Δq| {dq:.1e} rad, |Δu|/max|u| {du:.1e}")
        if label != RTB and not (dq <= Q_TOL and du <= U_TOL):
            raise AssertionError(
                f"{name}: the {label} run does not agree with taskspace's (max |Δq| = {dq:.3g} "
                f"rad, max |Δu| / max |u| = {du:.3g}; tolerances {Q_TOL:g}, {U_TOL:g}): "
                f"the loops do not do the same work"
            )
    notes.append(f"{name}: " + "; ".join(parts))


def machine() -> str:
    """CPU model, cores, load average, nice level, date (UTC), versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load = " / ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    nice = os.nice(0) if hasattr(os, "nice") else 0
    return (
        f"{now}; {cpu}, {os.cpu_count()} cores, load average (1/5/15 min) {load}, nice {nice}; "
        f"Python {platform.python_version()}, taskspace {ts.__version__}, pinocchio "
        f"{pin.__version__}, numpy {np.__version__}"
    )


def _handed_over(case: Case, timings: dict[str, Timing], absent: dict[str, str]) -> None:
    """A compiled row whose timed runs were redone by the Python loop becomes not covered."""
    records = LOOPS_RAN.get((case.label, COMPILED), [])
    other = [r["reason"] for r in records if r["kind"] != "compiled"]
    if other and COMPILED in timings:
        del timings[COMPILED]
        absent[COMPILED] = f"loop='compiled' ran the Python loop: {other[0]}"


def measure_all(
    args: argparse.Namespace, floor: object, rtb: object
) -> tuple[list[tuple[str, ...]], list[str]]:
    """Time every case; the table rows and the notes (agreement)."""
    rows: list[tuple[str, ...]] = []
    notes: list[str] = []
    for case in bench_cases.cases():
        why_not = compiled_status(case)
        loops, absent = runners(case, floor, rtb, (args.duration, args.rtb_duration), not why_not)
        if why_not:
            absent = {COMPILED: why_not, **absent}
        timings, outs = time_case(loops, args.repeat)
        _handed_over(case, timings, absent)
        outs = {k: v for k, v in outs.items() if k in timings}
        agreement(outs, notes, case.label)
        rows += case_rows(case.label, case.goal, timings, absent)
        print(f"  {case.label} done", file=sys.stderr, flush=True)
    return rows, notes


def parse(argv: list[str] | None) -> argparse.Namespace:
    """The command line (``--quick``: a smoke run of every loop and of the Monte Carlo line)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run: 0.1 s runs, 1 round")
    parser.add_argument("--repeat", type=int, default=5, help="interleaved rounds (median)")
    parser.add_argument(
        "--duration",
        type=float,
        default=4.0,
        help="simulated time per run [s] (the Panda path reaches a joint stop after 7 s)",
    )
    parser.add_argument(
        "--rtb-duration", type=float, default=0.02, help="roboticstoolbox's run [s] (it is slow)"
    )
    parser.add_argument("--no-cpp", action="store_true", help="skip the C++ floor")
    parser.add_argument("--no-rtb", action="store_true", help="skip roboticstoolbox")
    batch = parser.add_mutually_exclusive_group()
    batch.add_argument(
        "--with-batch",
        action="store_true",
        help="the Monte Carlo line over the goal's 1000 runs of 1 s (minutes; default: "
        "batch.py --quick's 64 runs of 0.2 s)",
    )
    batch.add_argument("--no-batch", action="store_true", help="skip the Monte Carlo line")
    parser.add_argument("--write-docs", type=Path, help="also write the table into this file")
    args = parser.parse_args(argv)
    if args.quick:
        args.repeat, args.duration, args.rtb_duration = 1, 0.1, 0.005
    return args


def monte_carlo(args: argparse.Namespace) -> list[str]:
    """The Monte Carlo goal lines (``mc_goal.py``), or why there are none."""
    if args.no_batch:
        return ["Monte Carlo: skipped (--no-batch)"]
    import mc_goal  # type: ignore[import-not-found]  # imports batch.py: only when needed

    size = mc_goal.FULL if args.with_batch else mc_goal.SMOKE if args.quick else mc_goal.QUICK
    return mc_goal.lines(size)


def main(argv: list[str] | None = None) -> None:
    args = parse(argv)
    LOOPS_RAN.clear()
    floor = "skipped (--no-cpp)" if args.no_cpp else bench_floor.build()
    rtb = None if args.no_rtb else bench_rtb.load()
    before = machine()
    print(before, flush=True)
    rows, notes = measure_all(args, floor, rtb)
    mc = monte_carlo(args)
    load_after = " / ".join(f"{x:.1f}" for x in os.getloadavg())
    skips = []
    if not isinstance(floor, bench_floor.Floor):
        skips.append(f"{CPP}: {floor}")
    if rtb is None:
        skips.append(f"{RTB}: {'skipped (--no-rtb)' if args.no_rtb else bench_rtb.MISSING}")
    legend = LEGEND.format(
        repeat=args.repeat, duration=args.duration, rtb=args.rtb_duration, lean=LEAN_GOAL,
        cpp=CPP_GOAL,
    )  # fmt: skip
    ran = {key: sorted({f"{r['kind']}: {r['reason']}" for r in recs})
           for key, recs in LOOPS_RAN.items()}  # fmt: skip
    text = "\n".join(
        [
            f"Measured {before}; load average after the run {load_after}.",
            "",
            table(rows),
            "",
            *(f"- {line}" for line in summary(rows)),
            *(f"- {line}" for line in mc),
            *(f"- {line}" for line in legend.splitlines()),
            *(f"- {s}" for s in skips),
            "- Which loop ran the taskspace rows (``Result.meta['loop']``):",
            *(f"  - {c} / {row}: {'; '.join(kinds)}" for (c, row), kinds in ran.items()),
            "- The agreement with the taskspace Python run (checked; max over the run):",
            *(f"  - {n}" for n in notes),
        ]
    )
    print(text)
    if args.write_docs is not None:
        write_docs(args.write_docs, text)


if __name__ == "__main__":
    main()
