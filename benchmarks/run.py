"""Every benchmark in one table: taskspace, raw Pinocchio in the same run, and roboticstoolbox.

For each measure the table gives the taskspace figure, the raw-Pinocchio reference
loop measured in the same process (interleaved), their ratio, and — when
roboticstoolbox-python is installed (``pip install 'taskspace[bench]'``) — the same
measure in roboticstoolbox on the same URDF file (example-robot-data's URDFs, the
two-link URDF taskspace generates), with how many times slower it is. Figures are
medians over repeats; the machine is shared and noisy, so read the ratios.

Measures: Jacobian, gravity g(q), RNEA (per call, µs); controller step per mapping (µs);
closed loop 10 s at 1 kHz, Jᵀ + g(q), ideal torque drive (two-link, UR5, Panda; real-
time factor); the PMDC paper case (two-link on motors, 10 kHz physics); identification.

The setups are those of the other scripts, imported from them: ``arm.py`` (raw and
wrapped calls), ``control.py`` (controller steps and their raw reference),
identification repeats ``identify.py``'s
two cases (that script only prints). The closed-loop reference is :func:`lean_loop`, the
leanest plain Python + Pinocchio loop (simulate.py's ``hand_written`` also computes
det J and manipulability every step, so it is slower than the library and no floor).

    python benchmarks/run.py [--quick] [--repeat 5] [--no-rtb]
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import re
import statistics
import sys
import tempfile
import time
import timeit
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

import taskspace as ts
from taskspace.trajectories import paper_two_link

HERE = Path(__file__).resolve().parent
PANDA_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
UR5_HOME = np.array([0.0, -1.2, 1.5, -1.9, -1.5708, 0.0])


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


class Row(NamedTuple):
    """One line of the table; ``ts``/``raw``/``rtb`` in ``unit``."""

    measure: str
    unit: str  # "µs" (lower is better) or "×RT" (real-time factor, higher is better)
    ts: float
    raw: float = math.nan
    rtb: float = math.nan
    goal: str = ""
    met: bool | None = None


# ----------------------------------------------------------------------------- timing
CLOCK: Callable[[], float] = time.process_time
"""Timer of every measure: CPU time of this process by default (``--clock cpu``), which
other processes on a shared machine do not inflate; ``--clock wall`` for perf_counter."""


def median_us(fn: Callable[[], object], number: int, repeat: int) -> float:
    """Median per-call time [µs] over ``repeat`` runs of ``number`` calls."""
    times = timeit.repeat(fn, number=number, repeat=repeat, timer=CLOCK)
    return statistics.median(times) / number * 1e6


def median_time(repeat: int, *fns: Callable[[], object]) -> list[float]:
    """Median time [s] of each function, runs interleaved (load changes hit all alike)."""
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeat):
        for j, fn in enumerate(fns):
            t0 = CLOCK()
            fn()
            times[j].append(CLOCK() - t0)
    return [statistics.median(t) for t in times]


# ----------------------------------------------------------------------------- robots
def arms() -> dict[str, tuple[ts.Arm, np.ndarray]]:
    """The benchmark arms and a well-conditioned configuration of each."""
    two = ts.Arm.two_link()
    return {
        "two_link": (two, paper_two_link().start_q()),
        "ur5": (ts.Arm.from_example("ur5"), UR5_HOME.copy()),
        "panda": (ts.Arm.from_example("panda"), PANDA_HOME.copy()),
    }


class Rtb:
    """roboticstoolbox-python on the same URDF files (None-safe: ``Rtb.load()``)."""

    def __init__(self, robots: dict[str, Any], ees: dict[str, str]) -> None:
        self.robots, self.ees = robots, ees

    @classmethod
    def load(cls, arm_set: dict[str, tuple[ts.Arm, np.ndarray]]) -> Rtb | None:
        try:
            import roboticstoolbox as rtb
            from roboticstoolbox.models.URDF.URDFRobot import URDF_read
            from xacrodoc import packages
        except ImportError:
            return None
        from taskspace.examples import example_urdf
        from taskspace.two_link import two_link_urdf

        robots, ees = {}, {}
        tmp = Path(tempfile.mkdtemp(prefix="bench_rtb_"))
        for name, (arm, _) in arm_set.items():
            if name == "two_link":
                path = tmp / "two_link.urdf"
                path.write_text(two_link_urdf(1.0, 0.5, 2.0, 1.0))
                ee = arm.ee
            else:
                path, ee, pkg = example_urdf(name)
                packages.update_package_cache(
                    {"example-robot-data": str(Path(pkg[0]) / "example-robot-data")}
                )
            # lock the joints taskspace locks (Panda's fingers) so both simulate the same chain
            locked = [n for n in _urdf_joints(path) if n not in arm.joint_names]
            elinks, rname, _ = URDF_read(
                str(path), patch=lambda text, lk=locked: _fix_joints(text, lk)
            )
            robot = rtb.Robot(elinks, name=rname)
            if name == "two_link":
                robot.gravity = arm.model.gravity.linear.copy()
            robots[name], ees[name] = robot, ee
        return cls(robots, ees)


def _urdf_joints(path: Path) -> list[str]:
    return re.findall(
        r'<joint\s+name="([^"]+)"\s+type="(?:revolute|prismatic|continuous)"',
        Path(path).read_text(),
    )


def _fix_joints(text: str, names: list[str]) -> str:
    for n in names:
        text = re.sub(rf'(<joint\s+name="{re.escape(n)}"\s+type=)"\w+"', r'\1"fixed"', text)
    return text


# ----------------------------------------------------------------------------- measures
def kinematics_rows(
    arm_set: dict[str, tuple[ts.Arm, np.ndarray]], rtb: Rtb | None, repeat: int, number: int
) -> list[Row]:
    """Jacobian, gravity, RNEA per call (raw = the Pinocchio calls the wrapper makes)."""
    rows = []
    for name, (arm, q) in arm_set.items():
        raw, wrapped = bench_arm.raw_calls(arm, q), bench_arm.wrapped_calls(arm, q)
        v, a = np.full(arm.nv, 0.1), np.full(arm.nv, 0.2)
        data = arm.model.createData()
        raw["rnea"] = lambda m=arm.model, d=data, q=q, v=v, a=a: pin.rnea(m, d, q, v, a)
        wrapped["rnea"] = lambda arm=arm, q=q, v=v, a=a: arm.rnea(q, v, a)
        robot = None if rtb is None else rtb.robots[name]
        ee = None if rtb is None else rtb.ees[name]
        rtb_calls: dict[str, Callable[[], object]] = {}
        if robot is not None:
            rtb_calls = {
                "jacobian": lambda r=robot, q=q, ee=ee: r.jacob0(q, end=ee),
                "gravity": lambda r=robot, q=q: r.gravload(q),
                "rnea": lambda r=robot, q=q, v=v, a=a: r.rne(q, v, a),
            }
        for call in ("jacobian", "gravity", "rnea"):
            t_ts = median_us(wrapped[call], number, repeat)
            t_raw = median_us(raw[call], number, repeat)
            t_rtb = (
                median_us(rtb_calls[call], max(5, number // 200), 3)
                if call in rtb_calls
                else math.nan
            )
            rows.append(
                Row(f"{call} {name}", "µs", t_ts, t_raw, t_rtb, "≤ 1.5× raw", t_ts <= 1.5 * t_raw)
            )
    return rows


def controller_rows(arm_set: dict[str, tuple[ts.Arm, np.ndarray]], repeat: int) -> list[Row]:
    """µs per TaskSpaceController step per mapping (control.py's setup and raw reference)."""
    bench_control.best_us = lambda fn: median_us(fn, bench_control.NUMBER, repeat)
    rows = []
    for name, (arm, _) in arm_set.items():
        measured = dict(bench_control.bench_arm(arm))
        raw = measured["raw pinocchio: frame J (+FK) + g(q)"]
        for label, us in measured.items():
            if not label.startswith("controller step: "):
                continue
            mapping = label.split(": ")[1]
            goal, met = (
                ("≤ 6 µs", us <= 6.0) if (name, mapping) == ("panda", "transpose") else ("", None)
            )
            rows.append(Row(f"step {mapping} {name}", "µs", us, raw, math.nan, goal, met))
    return rows


def _pd_gains(arm: ts.Arm) -> tuple[float, float, float]:
    """(kp, kd, D) of the Jᵀ PD used by the closed loops (gains.suggest, no integral)."""
    pid = ts.gains.suggest(arm, "transpose")
    return float(np.max(pid.kp)), float(np.max(pid.kd)), 0.0 if arm.nv <= arm.task_dim else 2.0


def _path(name: str, arm: ts.Arm, q0: np.ndarray) -> ts.Trajectory:
    if name == "two_link":
        return paper_two_link()
    x0 = arm.task_position(q0)
    return ts.trajectories.Circle(center=x0 - np.array([0.05, 0, 0]), radius=0.05, period=2.0)


GOALS_RT = {"two_link": 150.0, "ur5": 80.0, "panda": 80.0}


def closed_loop_row(
    name: str, arm: ts.Arm, q0: np.ndarray, rtb: Rtb | None, duration: float, repeat: int
) -> Row:
    """Real-time factor of a 1 kHz Jᵀ PD + g(q) loop (1 kHz physics, ideal torques)."""
    kp, kd, damping = _pd_gains(arm)
    plant, traj = ts.Plant(arm), _path(name, arm, q0)
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp, 0.0, kd), "transpose", joint_damping=damping)
    t_ts, t_raw = median_time(
        repeat,
        lambda: ts.simulate(plant, ctrl, traj, duration, q0=q0, substeps=1),
        lambda: lean_loop(plant, traj, q0, duration, 1, (kp, 0.0, kd), damping),
    )
    rt_rtb = math.nan
    if rtb is not None:  # roboticstoolbox is ~1e3x slower: a short run, same law and scheme
        short = 0.05 if name != "two_link" else 0.2
        (t_rtb,) = median_time(
            1, lambda: rtb_closed_loop(rtb, name, arm, traj, q0, short, kp, kd, damping)
        )
        rt_rtb = short / t_rtb
    goal, rt = GOALS_RT[name], duration / t_ts
    return Row(
        f"closed loop {duration:g} s {name}",
        "×RT",
        rt,
        duration / t_raw,
        rt_rtb,
        f"≥ {goal:g}×" + (" & ≥ 20× rtb" if rtb else ""),
        rt >= goal and (rtb is None or rt >= 20 * rt_rtb),
    )


def closed_loop_rows(
    arm_set: dict[str, tuple[ts.Arm, np.ndarray]], rtb: Rtb | None, duration: float, repeat: int
) -> list[Row]:
    """The three 1 kHz closed loops and the PMDC paper case (10 kHz physics, PID, motors)."""
    rows = [closed_loop_row(n, arm, q0, rtb, duration, repeat) for n, (arm, q0) in arm_set.items()]
    two, q0 = arm_set["two_link"]
    motors = [ts.DCMotor.paper_default()] * 2
    plant, traj = ts.Plant(two, motors), paper_two_link()
    paper = ts.TaskSpaceController(two, ts.PID(2000.0, 10000.0, 100.0), "transpose")
    t_ts, t_raw = median_time(
        repeat,
        lambda: ts.simulate(plant, paper, traj, duration, q0=q0),
        lambda: lean_loop(plant, traj, q0, duration, 10, (2000.0, 10000.0, 100.0), 0.0),
    )
    rt = duration / t_ts
    rows.append(
        Row(
            f"PMDC paper case {duration:g} s (10 kHz physics)",
            "×RT",
            rt,
            duration / t_raw,
            math.nan,
            "≥ 60×",
            rt >= 60.0,
        )
    )
    return rows


def lean_loop(
    plant: ts.Plant,
    traj: ts.Trajectory,
    q0: np.ndarray,
    duration: float,
    substeps: int,
    gains: tuple[float, float, float],
    damping: float,
) -> np.ndarray:
    """The floor: the same loop as lean as plain Python + Pinocchio gets (no logging but q).

    τ = Jᵀ(kp e + ki ∫e + kd ė) + g(q) - D q̇ at 1 kHz, the reference sampled in one
    vectorized call; on motors v = R i* + Kb N q̇ clipped, and per substep the exact
    armature current and mean torque of :mod:`taskspace.plant`; semi-implicit Euler.
    """
    arm, m = plant.arm, plant.motor_arrays
    model, data, ee, rows = arm.model, arm.model.createData(), arm.ee_id, arm.task_dim
    kp, ki, kd = gains
    dt, n = 1e-3, round(duration / 1e-3)
    h = dt / substeps
    ref = traj.sample_many(np.arange(n + 1) * dt)
    xs, xds = ref.x, ref.xd
    q, v, i, z = q0.copy(), np.zeros(arm.nv), np.zeros(arm.nv), np.zeros(rows)
    out = np.empty((n + 1, arm.nq))
    jac, grav, aba, lwa = pin.computeFrameJacobian, pin.computeGeneralizedGravity, pin.aba, LWA
    if m is not None:
        lam = h * m.resistance / m.inductance
        E, F = np.exp(-lam), -np.expm1(-lam) / lam
    for k in range(n + 1):
        J = jac(model, data, q, ee, lwa)[:rows]
        e = xs[k] - data.oMf[ee].translation[:rows]
        z += e * dt
        tau = (kp * e + ki * z + kd * (xds[k] - J @ v)) @ J + grav(model, data, q) - damping * v
        out[k] = q
        if m is None:
            for _ in range(substeps):
                v = v + h * aba(model, data, q, v, tau)
                q = q + h * v
            continue
        u = m.resistance * (tau + m.reflected_friction * v) / m.torque_gain + m.back_emf_gain * v
        u = np.clip(u, -m.max_voltage, m.max_voltage)
        for _ in range(substeps):
            i_inf = (u - m.back_emf_gain * v) / m.resistance
            tau_m = m.torque_gain * (i_inf + (i - i_inf) * F) - m.reflected_friction * v
            i = i_inf + (i - i_inf) * E
            v = v + h * aba(model, data, q, v, tau_m)
            q = q + h * v
    return out


LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def rtb_closed_loop(
    rtb: Rtb,
    name: str,
    arm: ts.Arm,
    traj: ts.Trajectory,
    q0: np.ndarray,
    duration: float,
    kp: float,
    kd: float,
    damping: float,
) -> np.ndarray:
    """The same Jᵀ PD + g(q) loop in roboticstoolbox (fkine, jacob0, gravload, accel)."""
    robot, ee, rows = rtb.robots[name], rtb.ees[name], slice(0, arm.task_dim)
    q, v, dt = q0.copy(), np.zeros(arm.nv), 1e-3
    for k in range(round(duration / dt)):
        ref = traj.sample(k * dt)
        J = robot.jacob0(q, end=ee)[rows]
        x = robot.fkine(q, end=ee).t[rows]
        tau = J.T @ (kp * (ref.x - x) + kd * (ref.xd - J @ v)) + robot.gravload(q) - damping * v
        v = v + dt * robot.accel(q, v, tau)
        q = q + dt * v
    return q


def identification_rows(repeat: int) -> list[Row]:
    """Planar eq. (9)-(10) fit of 1e5 samples vs numpy lstsq; Panda 300-pose fit vs one FK pass."""
    rng = np.random.default_rng(0)
    n = 100_000
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    th = np.cumsum(q, axis=1)
    x = np.column_stack([np.cos(th) @ [1.03, 0.49], np.sin(th) @ [1.03, 0.49]])

    def lstsq() -> None:
        t = np.cumsum(q, axis=1)
        A = np.stack([np.cos(t), np.sin(t)], axis=1).reshape(2 * n, 2)
        np.linalg.lstsq(A, x.reshape(-1), rcond=None)

    t_fit, t_raw = median_time(repeat, lambda: ts.identify.link_lengths(q, x), lstsq)
    rows = [
        Row(
            "identify planar, 1e5 samples [ms]",
            "ms",
            t_fit * 1e3,
            t_raw * 1e3,
            math.nan,
            "≤ 50 ms",
            t_fit <= 0.05,
        )
    ]
    arm = ts.Arm.from_example("panda")
    true = arm.with_link_errors(std=(1e-3, np.deg2rad(0.1)), seed=1)
    rng = np.random.default_rng(2)
    qs = np.array([arm.random_configuration(rng) for _ in range(300)])
    xs = np.array([true.task_position(qk) for qk in qs])
    model, data = arm.model, arm.model.createData()

    def fk_pass() -> None:
        for qk in qs:
            pin.forwardKinematics(model, data, qk)
            pin.updateFramePlacement(model, data, arm.ee_id)

    t_fit, t_fk = median_time(
        max(1, repeat // 2), lambda: ts.identify.kinematics(arm, qs, xs), fk_pass
    )
    rows.append(
        Row(
            "identify Panda, 300 poses [ms]",
            "ms",
            t_fit * 1e3,
            t_fk * 1e3,
            math.nan,
            "≤ 1000 ms",
            t_fit <= 1.0,
        )
    )
    return rows


# ----------------------------------------------------------------------------- table
def _cell(v: float) -> str:
    if math.isnan(v):
        return "—"
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"


def table(rows: list[Row]) -> str:
    """Measures with taskspace, raw Pinocchio, ts/raw time ratio, rtb and rtb/ts time ratio."""
    head = ("measure", "unit", "taskspace", "raw pin", "ts/raw", "rtb", "rtb/ts", "goal", "")
    lines = [head]
    for r in rows:
        if r.unit == "×RT":  # time ratios from real-time factors
            ratio, slower = r.raw / r.ts, r.ts / r.rtb
        else:
            ratio, slower = r.ts / r.raw, r.rtb / r.ts
        verdict = "" if r.met is None else ("met" if r.met else "MISSED")
        lines.append(
            (
                r.measure,
                r.unit,
                _cell(r.ts),
                _cell(r.raw),
                _cell(ratio),
                _cell(r.rtb),
                _cell(slower),
                r.goal,
                verdict,
            )
        )
    widths = [max(len(line[i]) for line in lines) for i in range(len(head))]
    out = []
    for k, line in enumerate(lines):
        cells = [
            c.ljust(w) if i in (0, 1, 7, 8) else c.rjust(w)
            for i, (c, w) in enumerate(zip(line, widths, strict=True))
        ]
        out.append("  ".join(cells).rstrip())
        if k == 0:
            out.append("-" * len(out[0]))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 s closed loops, fewer repeats")
    parser.add_argument("--repeat", type=int, default=5, help="repeats per measure (median)")
    parser.add_argument("--duration", type=float, default=10.0, help="closed-loop time [s]")
    parser.add_argument("--no-rtb", action="store_true", help="skip roboticstoolbox")
    parser.add_argument(
        "--clock",
        choices=["cpu", "wall"],
        default="cpu",
        help="CPU time of this process (default; robust on a shared machine) or wall-clock time",
    )
    args = parser.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    repeat, duration = (3, 2.0) if args.quick else (args.repeat, args.duration)
    arm_set = arms()
    rtb = None if args.no_rtb else Rtb.load(arm_set)
    rtb_version = "not installed" if rtb is None else __import__("roboticstoolbox").__version__
    print(
        f"taskspace {ts.__version__}, pinocchio {pin.__version__}, "
        f"roboticstoolbox {rtb_version}; "
        f"medians of {repeat} repeats, {args.clock} clock",
        flush=True,
    )
    rows = kinematics_rows(arm_set, rtb, repeat, 2000)
    rows += controller_rows(arm_set, repeat)
    rows += closed_loop_rows(arm_set, rtb, duration, repeat)
    rows += identification_rows(repeat)
    print(table(rows))
    print(
        "ts/raw: taskspace time / raw-Pinocchio time (1 = no overhead); rtb/ts: how many times "
        "slower roboticstoolbox is.\n×RT = simulated seconds per wall second. Closed loops: "
        "Jᵀ PD + g(q), 1 kHz control and physics, ideal torques; PMDC: Jᵀ PID + g(q), 10 kHz "
        "physics; raw = lean_loop, the leanest plain Python + Pinocchio loop."
    )


if __name__ == "__main__":
    main()
