"""The closed-loop benchmark: taskspace next to a lean hand loop, a C++ floor and rtb.

One table, for the cases of ``cases.py`` (two-link arm, Panda position task, UR5 6-D pose
task at 1 kHz on ideal torque drives; the PMDC paper case on motors at 10 kHz physics):

* *taskspace Python*: ``ts.simulate`` with the built-in ``TaskSpaceController``
  (``limits=False``, as the references; ``loop="python"`` where ``simulate`` has a
  ``loop`` option);
* *taskspace compiled*: the same with ``loop="compiled"``, when the compiled extension is
  importable (otherwise the row is skipped and the reason printed);
* *taskspace defaults (limits on)*: ``ts.simulate``'s defaults (``loop="auto"``: the
  compiled loop when it covers the run) with the default controller (joint-limit
  shaping on); which loop ran each taskspace row is printed under the table;
* *lean hand loop*: ``lean.py`` (Pinocchio and numpy, constants hoisted, references
  pre-sampled, one Jacobian pass per step; the same scheme, substeps, task, PID, gravity
  term and logging); on the two-joint cases its Python-floats version, which is faster
  there, with the numpy version on its own row (*lean hand loop, numpy*);
* *C++ floor*: ``floor.cpp``, the same loop in C++ on the same model (passed with
  Pinocchio's text serialization), compiled with g++ against the pin wheel's headers and
  ``libpinocchio_default`` (skipped, with the reason, where that is not possible);
* *roboticstoolbox*: ideal-drive cases in roboticstoolbox-python where it is installed
  (``pip install 'taskspace[bench]'``), over a shorter run (``--rtb-duration``: it is slow).

Every run returns its trajectory; the lean loop's and the C++ floor's must agree with
taskspace's (``max |Δq| ≤ 1e-8 rad``, the commands to ``1e-6`` of their peak) or the
benchmark stops: a reference cannot silently do less work. Timings: wall clock and CPU
time of this process, medians over ``--repeat`` rounds in which every loop of a case runs
once (interleaved, so a load burst hits all alike); ratios are medians of the per-round
ratios. Verdicts are computed from the figures (``verdicts.py``): a goal is met when both
clocks meet it.

    python benchmarks/run.py [--quick] [--repeat 5] [--duration 10] [--no-cpp] [--no-rtb]
                             [--write-docs docs/scaling.md]
"""

# ruff: noqa: E402  (the BLAS thread count must be set before numpy is imported)
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread: CPU time = wall time when idle

import argparse
import datetime
import inspect
import math
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

import taskspace as ts

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the folder is not a package

import cases as bench_cases  # type: ignore[import-not-found]
import floor as bench_floor  # type: ignore[import-not-found]
import lean as bench_lean  # type: ignore[import-not-found]
import rtb as bench_rtb  # type: ignore[import-not-found]
from verdicts import median_ratio, verdict  # type: ignore[import-not-found]

Case = bench_cases.Case
Runner = Callable[[float], dict[str, np.ndarray]]
LEAN_GOAL, CPP_GOAL = 1.5, 2.0
"""taskspace ≥ 1.5× as fast as the lean hand loop; its time ≤ 2× the C++ floor's."""
Q_TOL, U_TOL = 1e-8, 1e-6
"""Agreement with taskspace: max |Δq| [rad] and max |Δu| / max |u|."""
PY, COMPILED = "taskspace Python", "taskspace compiled"
DEFAULTS = "taskspace defaults (limits on)"
LEAN, LEAN_NP = "lean hand loop", "lean hand loop, numpy"
CPP, RTB = "C++ floor", "roboticstoolbox"
TASKSPACE = (PY, COMPILED, DEFAULTS)


class Timing(NamedTuple):
    """Per-round times [s] of one loop of one case, and its simulated duration [s]."""

    wall: list[float]
    cpu: list[float]
    duration: float

    def rate(self, clock: str) -> float:
        """Median simulated seconds per second on ``clock`` ("wall" or "cpu")."""
        times = self.wall if clock == "wall" else self.cpu
        return self.duration / statistics.median(times) if times else math.nan


LOOPS_RAN: dict[tuple[str, str], set[str]] = {}
"""(case, row) -> the ``Result.meta["loop"]`` records of its timed runs (which loop ran)."""


def _series(
    res: ts.Result | dict[str, np.ndarray], key: tuple[str, str] | None = None
) -> dict[str, np.ndarray]:
    """``q`` and the command ``u`` (voltages on motors, else torques) of a run.

    For a taskspace run, ``key`` records which loop produced it (``meta["loop"]``).
    """
    if isinstance(res, ts.Result):
        if key is not None:
            ran = res.meta.get("loop")
            text = "the Python loop (no loop= option)" if ran is None else (
                f"{ran.get('kind')}: {ran.get('reason')}")  # fmt: skip
            LOOPS_RAN.setdefault(key, set()).add(text)
        u = res.voltage if not np.isnan(res.voltage).all() else res.torque
        return {"q": res.q, "u": u}
    return {"q": res["q"], "u": res["u"]}


def loop_option() -> bool:
    """Does ``ts.simulate`` take a ``loop=`` option (python / compiled)?"""
    return "loop" in inspect.signature(ts.simulate).parameters


def compiled_status(case: Case) -> str:
    """Empty if ``loop="compiled"`` runs ``case`` here, else why not (its row is skipped)."""
    if not loop_option():
        return "ts.simulate has no loop= option in this taskspace version"
    try:
        res = bench_cases.taskspace_run(case, 10 * case.dt, loop="compiled")
    except Exception as err:  # the reason goes into the printed notes
        return f"loop='compiled' cannot run it here: {type(err).__name__}: {err}"
    ran = res.meta.get("loop") or {}
    if ran.get("kind") != "compiled":
        return f"loop='compiled' ran the Python loop: {ran.get('reason')}"
    return ""


def floats(case: Case) -> bool:
    """Is there a Python-floats lean loop for this case (two joints, two position rows)?"""
    return case.arm.nv == 2 and case.arm.task_dim == 2 and not case.pose


def runners(
    case: Case, floor: object, rtb: object, duration: float, rtb_duration: float, compiled: bool
) -> dict[str, tuple[Runner, float]]:
    """The loops of one case: label -> (run for a duration, that duration [s])."""
    py = {"loop": "python"} if loop_option() else {}
    run = bench_cases.taskspace_run
    out: dict[str, tuple[Runner, float]] = {
        PY: (lambda d: _series(run(case, d, **py), (case.label, PY)), duration),
    }
    if compiled:
        out[COMPILED] = (
            lambda d: _series(run(case, d, loop="compiled"), (case.label, COMPILED)),
            duration,
        )
    out[DEFAULTS] = (lambda d: _series(run(case, d, True), (case.label, DEFAULTS)), duration)
    if floats(case):  # the floats loop is the reference; the numpy one is shown too
        out[LEAN] = (lambda d: _series(bench_lean.lean_run_floats(case, d)), duration)
        out[LEAN_NP] = (lambda d: _series(bench_lean.lean_run(case, d)), duration)
    else:
        out[LEAN] = (lambda d: _series(bench_lean.lean_run(case, d)), duration)
    if isinstance(floor, bench_floor.Floor):
        out[CPP] = (lambda d: _series(floor.run(case, d)), duration)
    if rtb is not None and bench_rtb.supports(case):
        out[RTB] = (lambda d: _series(bench_rtb.run(rtb, case, d)), rtb_duration)
    return out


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


# ----------------------------------------------------------------------------- table
HEAD = (
    "case", "loop", "×RT wall", "×RT CPU", "speed vs lean wall / CPU", "time vs C++ wall / CPU",
    "goal ×RT", "goal vs lean", "goal vs C++",
)  # fmt: skip


def _num(v: float) -> str:
    if math.isnan(v):
        return "—"
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"


def _ratio(timings: dict[str, Timing], num: str, den: str, clock: str) -> float:
    """Median per-round ratio of the times per simulated second of ``num`` over ``den``."""
    if num not in timings or den not in timings:
        return math.nan
    a, b = timings[num], timings[den]
    ta = [t / a.duration for t in (a.wall if clock == "wall" else a.cpu)]
    tb = [t / b.duration for t in (b.wall if clock == "wall" else b.cpu)]
    return median_ratio(ta, tb)


def case_rows(case: Case, timings: dict[str, Timing]) -> list[tuple[str, ...]]:
    """The table rows of one case (verdicts on the taskspace rows)."""
    rows = []
    for label, t in timings.items():
        rw, rc = t.rate("wall"), t.rate("cpu")
        lean_w, lean_c = (1 / _ratio(timings, label, LEAN, c) for c in ("wall", "cpu"))
        cpp_w, cpp_c = (_ratio(timings, label, CPP, c) for c in ("wall", "cpu"))
        goals = ("", "", "")
        if label in TASKSPACE:
            goals = (
                _goal_cell(f"≥ {case.goal:g}×", verdict(rw, rc, case.goal)),
                _goal_cell(f"≥ {LEAN_GOAL:g}×", verdict(lean_w, lean_c, LEAN_GOAL)),
                _goal_cell(f"≤ {CPP_GOAL:g}×", verdict(cpp_w, cpp_c, CPP_GOAL, at_least=False)),
            )
        rows.append(
            (case.label, label, _num(rw), _num(rc), f"{_num(lean_w)} / {_num(lean_c)}",
             f"{_num(cpp_w)} / {_num(cpp_c)}", *goals)
        )  # fmt: skip
    return rows


def _goal_cell(text: str, judged: str) -> str:
    return "" if not judged else f"{text} {judged}"


def table(rows: list[tuple[str, ...]]) -> str:
    """The rows as an aligned Markdown table (text columns left, numbers right)."""
    lines = [HEAD, *rows]
    widths = [max(len(line[i]) for line in lines) for i in range(len(HEAD))]
    left = {0, 1, 6, 7, 8}

    def fmt(line: tuple[str, ...]) -> str:
        cells = (
            c.ljust(w) if i in left else c.rjust(w)
            for i, (c, w) in enumerate(zip(line, widths, strict=True))
        )
        return "| " + " | ".join(cells) + " |"

    rule = (
        "|"
        + "|".join(
            (":" + "-" * (w + 1)) if i in left else ("-" * (w + 1) + ":")
            for i, w in enumerate(widths)
        )
        + "|"
    )
    return "\n".join([fmt(HEAD), rule, *(fmt(r) for r in rows)])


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


LEGEND = (
    "×RT: simulated seconds per second (wall clock, CPU time of this process), medians of "
    "{repeat} interleaved rounds of {duration:g} s runs (roboticstoolbox: {rtb:g} s).\n"
    "speed vs lean: how many times faster than the lean hand loop (> 1: faster); time vs C++: "
    "time over the C++ floor's (1 = as fast); both medians of the per-round ratios.\n"
    "Goals (the taskspace rows): ≥ the case's real-time factor, ≥ {lean:g}× the lean loop's "
    "speed, ≤ {cpp:g}× the C++ floor's time; met = met on both clocks."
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


def measure_all(
    args: argparse.Namespace, floor: object, rtb: object
) -> tuple[list[tuple[str, ...]], list[str]]:
    """Time every case; the table rows and the notes (agreement, skips)."""
    rows: list[tuple[str, ...]] = []
    notes: list[str] = []
    for case in bench_cases.cases():
        why_not = compiled_status(case)
        if why_not:
            notes.append(f"{case.label}: {COMPILED} skipped, {why_not}")
        loops = runners(case, floor, rtb, args.duration, args.rtb_duration, not why_not)
        timings, outs = time_case(loops, args.repeat)
        agreement(outs, notes, case.label)
        rows += case_rows(case, timings)
        print(f"  {case.label} done", file=sys.stderr, flush=True)
    return rows, notes


def main(argv: list[str] | None = None) -> None:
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
    parser.add_argument("--write-docs", type=Path, help="also write the table into this file")
    args = parser.parse_args(argv)
    if args.quick:
        args.repeat, args.duration, args.rtb_duration = 1, 0.1, 0.005
    floor = "skipped (--no-cpp)" if args.no_cpp else bench_floor.build()
    rtb = None if args.no_rtb else bench_rtb.load()
    before = machine()
    print(before, flush=True)
    rows, notes = measure_all(args, floor, rtb)
    load_after = " / ".join(f"{x:.1f}" for x in os.getloadavg())
    skips = []
    if not isinstance(floor, bench_floor.Floor):
        skips.append(f"{CPP}: {floor}")
    if rtb is None:
        skips.append(f"{RTB}: {'skipped (--no-rtb)' if args.no_rtb else bench_rtb.MISSING}")
    legend = LEGEND.format(
        repeat=args.repeat,
        duration=args.duration,
        rtb=args.rtb_duration,
        lean=LEAN_GOAL,
        cpp=CPP_GOAL,
    )
    text = "\n".join(
        [
            f"Measured {before}; load average after the run {load_after}.",
            "",
            table(rows),
            "",
            *(f"- {line}" for line in legend.splitlines()),
            *(f"- {s}" for s in skips),
            "- Which loop ran the taskspace rows (``Result.meta['loop']``):",
            *(
                f"  - {c} / {row}: {'; '.join(sorted(kinds))}"
                for (c, row), kinds in LOOPS_RAN.items()
            ),
            "- Notes, and the agreement with the taskspace Python run (checked; max over the run):",
            *(f"  - {n}" for n in notes),
        ]
    )
    print(text)
    if args.write_docs is not None:
        write_docs(args.write_docs, text)


if __name__ == "__main__":
    main()
