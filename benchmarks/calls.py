"""Per-call benchmarks in one table: taskspace, raw Pinocchio in the same run, roboticstoolbox.

(The closed loops are ``run.py``'s table.)

For each measure the table gives the taskspace figure with its goal, the raw-Pinocchio
reference measured in the same process (cases interleaved, so load bursts hit all alike),
their time ratio, and — when roboticstoolbox-python is installed (``pip install
'taskspace[bench]'``) — the same measure in roboticstoolbox on the same URDF files
(example-robot-data's, and the two-link URDF taskspace writes) with how many times slower
it is. Figures are medians over repeats.

Measures and their references (the setups are the other scripts', imported from them):

* Jacobian, gravity g(q), RNEA per call [µs] — ``arm.py`` (the Pinocchio calls the wrapper makes);
* controller step per mapping [µs] — ``control.py`` (raw: frame J with FK + g(q));
* identification [ms] — ``identify.py`` (raw: numpy lstsq / one Pinocchio FK pass).

    python benchmarks/calls.py [--quick] [--repeat 5] [--clock cpu|wall] [--no-rtb]
"""

# ruff: noqa: E402  (the BLAS thread count must be set before numpy is imported)
from __future__ import annotations

import os

# One BLAS thread unless the caller says otherwise (set before numpy loads OpenBLAS): on the
# 2-core machine OpenBLAS's own threads made the 300-pose Panda fit 3× slower in wall time
# (192 vs 66 ms) and inflate CPU time by spinning; one thread also makes CPU time = wall time.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import datetime
import functools
import importlib.util
import math
import platform
import re
import statistics
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

import taskspace as ts
from taskspace.trajectories import paper_two_link

HERE = Path(__file__).resolve().parent
HOME = {
    "ur5": np.array([0.0, -1.2, 1.5, -1.9, -1.5708, 0.0]),
    "panda": np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
}
"""Well-conditioned start poses (the neutral poses of these arms are singular)."""

Case = tuple[str, Callable[[], object]]


def _script(name: str) -> ModuleType:
    """Import ``benchmarks/<name>.py`` (the folder is not a package)."""
    spec = importlib.util.spec_from_file_location(f"bench_{name}", HERE / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


bench_arm = _script("arm")
bench_control = _script("control")
bench_identify = _script("identify")


class Row(NamedTuple):
    """One line of the table.

    ``unit`` "µs"/"ms" (a time: lower is better) or "×RT" (simulated s per s: higher is
    better). ``rtb`` is NaN when roboticstoolbox has no such measure and None when it is
    not installed.
    """

    measure: str
    unit: str
    ts: float
    raw: float
    rtb: float | None = math.nan
    goal: tuple[str, bool] | None = None  # (text, met) for the taskspace figure
    rtb_goal: tuple[str, bool] | None = None  # (text, met) for the rtb/ts ratio


# ----------------------------------------------------------------------------- timing
CLOCK: Callable[[], float] = time.process_time
"""CPU time of this process by default (other processes on a shared machine do not
inflate it; one thread runs, so it equals wall time on an idle machine); ``--clock wall``."""


def interleaved_us(cases: list[Case], number: int, repeat: int) -> dict[str, float]:
    """Median per-call time [µs] of each case over ``repeat`` interleaved rounds of ``number``.

    Same signature as ``control.best_us`` (which takes the best, not the median).
    """
    times: dict[str, list[float]] = {label: [] for label, _ in cases}
    for _ in range(repeat):
        for label, fn in cases:
            t0 = CLOCK()
            for _ in range(number):
                fn()
            times[label].append((CLOCK() - t0) / number * 1e6)
    return {label: statistics.median(t) for label, t in times.items()}


def median_s(repeat: int, *fns: Callable[[], object]) -> list[float]:
    """Median time [s] of each function over ``repeat`` interleaved rounds (after a warm-up)."""
    for fn in fns:
        fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeat):
        for j, fn in enumerate(fns):
            t0 = CLOCK()
            fn()
            times[j].append(CLOCK() - t0)
    return [statistics.median(t) for t in times]


def calibrated_us(fn: Callable[[], object], repeat: int, budget: float = 0.05) -> float:
    """Median µs per call of a slow function, ``number`` chosen to take about ``budget`` s."""
    t0 = CLOCK()
    fn()
    once = max(CLOCK() - t0, 1e-6)
    return interleaved_us([("", fn)], max(1, int(budget / once)), repeat)[""]


# ----------------------------------------------------------------------------- robots
def arms() -> dict[str, tuple[ts.Arm, np.ndarray]]:
    """The benchmark arms and a well-conditioned configuration of each."""
    return {
        "two_link": (ts.Arm.two_link(), paper_two_link().start_q()),
        "ur5": (ts.Arm.from_example("ur5"), HOME["ur5"].copy()),
        "panda": (ts.Arm.from_example("panda"), HOME["panda"].copy()),
    }


def load_rtb(arm_set: dict[str, tuple[ts.Arm, np.ndarray]]) -> dict[str, Any] | None:
    """roboticstoolbox ``Robot`` objects read from the same URDF files; None if not installed.

    Joints taskspace locks (Panda's fingers) are made fixed so both libraries move the
    same chain; ``package://example-robot-data/`` paths are resolved in the text (rtb's
    own model classes download their files, which fails offline).
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import roboticstoolbox as rtb
            from roboticstoolbox.models.URDF.URDFRobot import URDF_read
    except ImportError:
        return None
    from taskspace.description.examples import example_urdf
    from taskspace.description.two_link import two_link_urdf

    robots = {}
    tmp = Path(tempfile.mkdtemp(prefix="bench_rtb_"))
    for name, (arm, _) in arm_set.items():
        if name == "two_link":
            path, share = tmp / "two_link.urdf", ""
            path.write_text(two_link_urdf(1.0, 0.5, 2.0, 1.0))
        else:
            path, _, pkg = example_urdf(name)
            share = pkg[0]
        locked = [j for j in _moving_joints(path.read_text()) if j not in arm.joint_names]
        patch = functools.partial(_patch_urdf, locked=locked, share=share)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            links, robot_name, _ = URDF_read(str(path), patch=patch)
        robot = rtb.Robot(links, name=robot_name)
        robot.gravity = arm.model.gravity.linear.copy()
        robots[name] = robot
    return robots


def _moving_joints(urdf: str) -> list[str]:
    return re.findall(r'<joint\s+name="([^"]+)"\s+type="(?:revolute|prismatic|continuous)"', urdf)


def _patch_urdf(text: str, locked: list[str], share: str) -> str:
    for name in locked:
        text = re.sub(rf'(<joint\s+name="{re.escape(name)}"\s+type=)"\w+"', r'\1"fixed"', text)
    if share:
        text = text.replace("package://example-robot-data/", f"{share}/example-robot-data/")
    return text


# ----------------------------------------------------------------------------- measures
KINEMATICS_GOAL = 1.5
"""Wrapper goal (arm issue): a taskspace call costs ≤ 1.5× the raw Pinocchio calls."""


def kinematics_rows(
    arm_set: dict[str, tuple[ts.Arm, np.ndarray]],
    robots: dict[str, Any] | None,
    number: int,
    repeat: int,
) -> list[Row]:
    """Jacobian, g(q) and RNEA per call (raw: the Pinocchio calls of ``arm.py``)."""
    rows = []
    for name, (arm, q) in arm_set.items():
        raw, wrapped = bench_arm.raw_calls(arm, q), bench_arm.wrapped_calls(arm, q)
        v, a = bench_arm._velocity_acceleration(arm)
        rtb_calls: dict[str, Callable[[], object]] = {}
        if robots is not None:
            r, ee = robots[name], arm.ee
            rtb_calls = {
                "jacobian": lambda r=r, ee=ee, q=q: r.jacob0(q, end=ee),
                "gravity": lambda r=r, q=q: r.gravload(q),
                "rnea": lambda r=r, q=q, v=v, a=a: r.rne(q, v, a),
            }
        for call in ("jacobian", "gravity", "rnea"):
            t = interleaved_us([("ts", wrapped[call]), ("raw", raw[call])], number, repeat)
            t_rtb = None if robots is None else calibrated_us(rtb_calls[call], repeat)
            goal = (f"≤ {KINEMATICS_GOAL:g}× raw", t["ts"] <= KINEMATICS_GOAL * t["raw"])
            rows.append(Row(f"{call} {name}", "µs", t["ts"], t["raw"], t_rtb, goal))
    return rows


STEP_GOAL_US = 6.0
"""Goal: Panda Jᵀ controller step ≤ 6 µs."""


def controller_rows(
    arm_set: dict[str, tuple[ts.Arm, np.ndarray]],
    robots: dict[str, Any] | None,
    number: int,
    repeat: int,
) -> list[Row]:
    """µs per ``TaskSpaceController.step`` per mapping (``control.py``'s setup and raw loop).

    roboticstoolbox is timed on the Jᵀ step it needs: fkine, jacob0, gravload and the
    same PD arithmetic.
    """
    bench_control.best_us = functools.partial(interleaved_us, number=number, repeat=repeat)
    rows = []
    for name, (arm, _) in arm_set.items():
        measured = bench_control.bench_arm(arm)
        raw = measured[bench_control.RAW]
        for label, us in measured.items():
            if not label.startswith("controller step: "):
                continue
            mapping = label.removeprefix("controller step: ")
            goal = None
            if (name, mapping) == ("panda", "transpose"):
                goal = (f"≤ {STEP_GOAL_US:g} µs", us <= STEP_GOAL_US)
            t_rtb: float | None = math.nan  # roboticstoolbox is timed on Jᵀ only
            if mapping == "transpose":
                t_rtb = (
                    None if robots is None else calibrated_us(_rtb_step(robots[name], arm), repeat)
                )
            rows.append(Row(f"step {mapping} {name}", "µs", us, raw, t_rtb, goal))
    return rows


def _rtb_step(robot: Any, arm: ts.Arm) -> Callable[[], np.ndarray]:
    """One Jᵀ PD + g(q) step in roboticstoolbox (same gains as control.py)."""
    rng = np.random.default_rng(0)
    q = arm.random_configuration(rng)
    v = rng.normal(size=arm.nv) * 0.1
    rows, ee = list(arm.task_rows), arm.ee
    x_des = arm.task_position(q) + 0.01

    def step() -> np.ndarray:
        J = robot.jacob0(q, end=ee)[rows]
        x = robot.fkine(q, end=ee).t[rows]
        return J.T @ (100.0 * (x_des - x) - 10.0 * (J @ v)) + robot.gravload(q)

    return step


# ----------------------------------------------------------------------------- closed loop
# (scaling.py's closed-loop column; run.py times the closed loops against their references)
class Loop(NamedTuple):
    """One closed loop: plant, trajectory, start and gains of the Jᵀ PD (+ integral)."""

    plant: ts.Plant
    traj: ts.Trajectory
    q0: np.ndarray
    kp: float
    ki: float
    kd: float
    damping: float
    substeps: int


def ideal_loop(name: str, arm: ts.Arm, q0: np.ndarray) -> Loop:
    """Ideal torque drive, 1 kHz physics; PD gains of ``gains.suggest`` (no integral).

    Two-link: the paper's path; UR5, Panda: a 10 cm circle starting at x(q0). The
    redundant Panda gets D = 2 N·m·s/rad of joint damping for its self-motion.
    """
    pid = ts.gains.suggest(arm, "transpose")
    kp, kd = float(np.max(pid.kp)), float(np.max(pid.kd))
    if name == "two_link":
        traj: ts.Trajectory = paper_two_link()
    else:
        x0 = arm.task_position(q0)
        traj = ts.trajectories.Circle(center=x0 - np.array([0.1, 0, 0]), radius=0.1, period=2.0)
    damping = 2.0 if arm.nv > arm.task_dim else 0.0
    return Loop(ts.Plant(arm), traj, q0, kp, 0.0, kd, damping, 1)


def library_run(loop: Loop, duration: float) -> ts.Result:
    """The loop through ``ts.simulate`` and ``ts.TaskSpaceController`` (Jᵀ, g(q))."""
    pid = ts.PID(loop.kp, loop.ki, loop.kd)
    arm = loop.plant.arm
    ctrl = ts.TaskSpaceController(arm, pid, "transpose", joint_damping=loop.damping)
    return ts.simulate(loop.plant, ctrl, loop.traj, duration, q0=loop.q0, substeps=loop.substeps)


def identification_rows(panda: ts.Arm, repeat: int) -> list[Row]:
    """Planar eq. (9)-(10) fit of 1e5 samples; Panda kinematic fit from 300 poses."""
    rows = []
    cases = [
        ("identify planar 1e5 samples", bench_identify.planar_case(), bench_identify.PLANAR_GOAL_S),
        (
            "identify panda 300 poses",
            bench_identify.kinematics_case(panda),
            bench_identify.KINEMATICS_GOAL_S,
        ),
    ]
    for label, case, goal_s in cases:
        t_fit, t_raw = median_s(repeat, case.fit, case.raw)
        goal = (f"≤ {goal_s * 1e3:g} ms", t_fit <= goal_s)
        rows.append(Row(label, "ms", t_fit * 1e3, t_raw * 1e3, math.nan, goal))
    return rows


# ----------------------------------------------------------------------------- table
HEAD = ("measure", "unit", "taskspace", "goal", "raw pin", "ts/raw", "rtb", "rtb/ts", "rtb goal")


def _num(v: float) -> str:
    if math.isnan(v):
        return "—"
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"


def _goal(goal: tuple[str, bool] | None) -> str:
    return "" if goal is None else f"{goal[0]} {'met' if goal[1] else 'MISSED'}"


def cells(r: Row) -> tuple[str, ...]:
    """The row's text cells; ratios are of times (×RT figures are inverted first)."""
    rate = r.unit == "×RT"
    ratio = r.raw / r.ts if rate else r.ts / r.raw
    if r.rtb is None:
        rtb, slower = "not installed", "—"
    else:
        rtb, slower = _num(r.rtb), _num(r.ts / r.rtb if rate else r.rtb / r.ts)
    return (
        r.measure,
        r.unit,
        _num(r.ts),
        _goal(r.goal),
        _num(r.raw),
        _num(ratio),
        rtb,
        slower,
        _goal(r.rtb_goal),
    )


def table(rows: list[Row]) -> str:
    """The rows as an aligned Markdown table (text columns left, numbers right)."""
    lines = [HEAD, *(cells(r) for r in rows)]
    widths = [max(len(line[i]) for line in lines) for i in range(len(HEAD))]
    left = {0, 1, 3, 8}

    def fmt(line: tuple[str, ...]) -> str:
        padded = (
            c.ljust(w) if i in left else c.rjust(w)
            for i, (c, w) in enumerate(zip(line, widths, strict=True))
        )
        return "| " + " | ".join(padded) + " |"

    rule = (
        "|"
        + "|".join(
            ":" + "-" * (w + 1) if i in left else "-" * (w + 1) + ":" for i, w in enumerate(widths)
        )
        + "|"
    )
    return "\n".join([fmt(HEAD), rule, *(fmt(line) for line in lines[1:])])


def machine() -> str:
    """CPU model, core count, load average, date (UTC) and library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    return f"{now}; {cpu}, {os.cpu_count()} cores, load average {load:.1f}, BLAS threads {threads}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run: 1 repeat")
    parser.add_argument("--repeat", type=int, default=5, help="repeats per measure (median)")
    parser.add_argument("--no-rtb", action="store_true", help="skip roboticstoolbox")
    parser.add_argument(
        "--clock",
        choices=["cpu", "wall"],
        default="cpu",
        help="CPU time of this process (default; robust on a shared machine) or wall time",
    )
    args = parser.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    repeat, number = (1, 50) if args.quick else (args.repeat, 2000)
    arm_set = arms()
    robots = None if args.no_rtb else load_rtb(arm_set)
    rtb_version = "not installed"
    if robots is not None:
        from importlib.metadata import version

        rtb_version = version("roboticstoolbox-python")
    print(machine())
    print(
        f"taskspace {ts.__version__}, pinocchio {pin.__version__}, numpy {np.__version__}, "
        f"roboticstoolbox {rtb_version}; medians of {repeat} repeats, {args.clock} clock",
        flush=True,
    )
    rows = kinematics_rows(arm_set, robots, number, repeat)
    rows += controller_rows(arm_set, robots, number, repeat)
    rows += identification_rows(arm_set["panda"][0], repeat)
    print(table(rows))
    print(
        "ts/raw: taskspace time / raw-Pinocchio time (1 = no overhead); rtb/ts: how many times "
        "slower roboticstoolbox is.\nraw step = frame J (+FK) + g(q); raw identify = numpy "
        "lstsq / one FK pass over the poses."
    )


if __name__ == "__main__":
    main()
