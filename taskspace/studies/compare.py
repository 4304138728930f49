"""The four task-to-joint mappings side by side on one arm.

:func:`compare_mappings` runs J⁻¹, J⁺, DLS and Jᵀ (:mod:`taskspace.mappings`) on the same
scenario and tabulates, per mapping: peak and RMS task error, the final error, the peak
joint speed, the minimum manipulability ``sqrt(det(J Jᵀ))`` met along the run, and the
controller's wall-clock time per step.

The scenario is the paper's situation on a URDF arm:

* the *true* arm has manufacturing errors (``arm.with_link_errors(std=…)``) while every
  controller uses the *nominal* arm (Jacobian, FK, gravity);
* the desired path passes near a singularity: from a well-conditioned start ``q0`` the
  path is the true end effector's motion along the joint segment ``q0 → q_near`` and
  back (:class:`JointSegmentPath`), where ``q_near`` (:func:`near_singular_configuration`) is the
  configuration with the lowest manipulability reachable by moving one joint, kept above
  ``singular_fraction`` of the start's;
* each mapping gets its own gains from :func:`taskspace.gains.suggest` (J⁻¹ and Jᵀ gains
  have different units, section 4, so sharing the numbers would not be a fair test).

J⁻¹ needs a square J: on a rectangular task (Panda "position", 3×7) it is refused and the
row says so; near a singularity it may raise :class:`~taskspace.SingularJacobianError`,
which is recorded too. Nothing is hidden: a failed run is a row with its status.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ..arm import Arm
from ..controller import TaskSpaceController
from ..controller_base import Controller, Measurement
from ..errors import MappingError, ParameterError, SimulationError, SingularJacobianError
from ..gains import joint_damping as suggested_joint_damping
from ..gains import suggest
from ..mappings import MAPPING_NAMES
from ..motor import DCMotor
from ..plant import Plant
from ..result import Result
from ..simulate import simulate
from ..start import PRESETS, start_configuration
from ..trajectories import Reference, Trajectory
from ._progress import progress_reporter
from .compare_path import JointSegmentPath, near_singular_configuration, near_singular_path

if TYPE_CHECKING:
    from ..plants.base import PlantProtocol

MAPPINGS: tuple[str, ...] = tuple(n for n in MAPPING_NAMES if n != "osc")
"""The mappings compared by default: the paper's (names of :func:`taskspace.make_mapping`).

``"osc"`` runs when asked for (``mappings=[..., "osc"]``) but is not a default: this
scenario drives the arm near a singularity with no null-space task, where the
operational-space law on a redundant arm (xarm7) lets the self-motion run away."""

START_CONFIGURATIONS: dict[str, tuple[float, ...]] = PRESETS
"""Well-conditioned starts [rad] of some example arms: :data:`taskspace.start.PRESETS`."""

COLUMNS: tuple[str, ...] = (
    "mapping",
    "kp",
    "ki",
    "kd",
    "peak_error",
    "rms_error",
    "final_error",
    "peak_joint_speed",
    "min_manipulability",
    "us_per_step",
    "status",
    "message",
)
"""Fields of :class:`CompareRow`."""


class CompareRow(NamedTuple):
    """One mapping's results. Errors in task units ([m], and [rad] for angular rows)."""

    mapping: str  #: mapping name
    kp: float  #: K_P from gains.suggest (first task axis; N/m with Jᵀ, N·m/rad otherwise)
    ki: float  #: K_I (first axis)
    kd: float  #: K_D (first axis)
    peak_error: float  #: max_k ‖e(t_k)‖
    rms_error: float  #: sqrt(mean ‖e‖²)
    final_error: float  #: ‖e‖ at the last sample
    peak_joint_speed: float  #: max |q̇_i| over joints and time [rad/s]
    min_manipulability: float  #: min_k sqrt(det(J Jᵀ)) of the true arm
    us_per_step: float  #: median wall-clock time of controller.step [µs]
    status: str  #: Result.status of the run (taskspace.verdict), or "refused: …"
    message: str = ""  #: the numbers behind the status and, if it failed, the likely cause


class Comparison(NamedTuple):
    """What :func:`compare_mappings` returns."""

    rows: list[CompareRow]
    results: dict[str, Result]  #: mapping → run (missing for refused mappings)
    arm: str  #: arm name
    task: str  #: task description, e.g. "position (3×7)"
    q0: np.ndarray  #: start configuration [rad]
    q_near: np.ndarray  #: configuration near a singularity the path passes [rad]

    def to_markdown(self) -> str:
        """The table as Markdown."""
        head = (
            "| mapping | KP | KI | KD | peak ‖e‖ | RMS ‖e‖ | final ‖e‖ | peak \\|q̇\\| [rad/s] "
            "| min manipulability | controller [µs/step] | status |"
        )
        lines = [f"Arm {self.arm}, task {self.task}", "", head, "|" + "---|" * (len(COLUMNS) - 1)]
        for r in self.rows:
            cells = [f"{v:.4g}" if isinstance(v, float) else str(v) for v in r[:-1]]
            lines.append("| " + " | ".join(cells) + " |")
        notes = [f"- {r.mapping}: {r.message}" for r in self.rows if r.message]
        if notes:
            lines += ["", *notes]
        return "\n".join(lines) + "\n"


class _TimedController(Controller):
    """Delegates to a controller and records the wall-clock time of each ``step``."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.times: list[float] = []
        self.last_t = 0.0
        self.output = inner.output

    def reset(self, plant: PlantProtocol) -> None:
        self.inner.reset(plant)
        self.output = self.inner.output
        self.times.clear()

    def limit_activity(self, n: int) -> np.ndarray | None:
        """The inner controller's per-step limit codes (``Result.limit_activity``)."""
        inner = getattr(self.inner, "limit_activity", None)
        return inner(n) if callable(inner) else None

    def step(self, meas: Measurement, ref: Reference, dt: float) -> np.ndarray:
        self.last_t = meas.t
        t0 = time.perf_counter()
        u = self.inner.step(meas, ref, dt)
        self.times.append(time.perf_counter() - t0)
        return u


def preset_configuration(arm: Arm) -> np.ndarray | None:
    """The arm's entry of :data:`START_CONFIGURATIONS` [rad], or ``None`` if it has none."""
    preset = START_CONFIGURATIONS.get(arm.name.lower())
    return np.array(preset) if preset is not None and len(preset) == arm.nq else None


def compare_mappings(
    arm: Arm | str = "ur5",
    task: str = "position",
    mappings: Sequence[str] = MAPPINGS,
    duration: float = 4.0,
    *,
    dt: float = 1e-3,
    link_error_std: tuple[float, float] | float = (0.005, 0.005),
    seed: int = 0,
    q0: ArrayLike | None = None,
    trajectory: Trajectory | None = None,
    motors: bool = False,
    bandwidth: float = 10.0,
    joint_damping: float | None = None,
    singular_fraction: float = 0.1,
    progress: bool | Callable[[str], None] = False,
    limits: bool = True,
) -> Comparison:
    """Run every mapping on one scenario (module docstring) and tabulate the outcome.

    Parameters
    ----------
    arm :
        The nominal arm, or an example-robot-data name (``"ur5"``, ``"panda"``, …).
    task :
        Task rows when ``arm`` is a name (``"position"``, ``"pose"``, ``"xy"``).
    mappings :
        Mapping names to compare.
    duration :
        Simulated time [s]; the path goes out and back in this time.
    dt :
        Control period [s].
    link_error_std :
        (σ_position [m], σ_angle [rad]) of the true arm's placement errors; 0 for none.
    seed :
        Seed of the link errors.
    q0 :
        Start configuration (nq,); default :func:`taskspace.start.start_configuration`
        (the same start as the CLI and a sweep: well-conditioned, inside the joint limits).
    trajectory :
        Desired path; default :func:`near_singular_path`.
    motors :
        Drive every joint through :meth:`DCMotor.paper_default` (voltage input) instead
        of ideal torques.
    bandwidth :
        ω [rad/s] passed to :func:`taskspace.gains.suggest`.
    joint_damping :
        D [N·m·s/rad] of the controllers (damps self-motion of redundant arms); ``None``
        for :func:`taskspace.gains.joint_damping` of each mapping's gains (0 without
        self-motion, else at most 1 N·m·s/rad, stable at ``dt`` on light arms, and a
        tenth of the damping the task PID applies).
    singular_fraction :
        How near the singularity the default path goes (see :func:`near_singular_configuration`).
    progress :
        ``True`` for a tqdm bar over the mappings, or a callable receiving one line per run.
    limits :
        The controllers respect the URDF's effort, velocity and position limits
        (``TaskSpaceController(limits=...)``, :mod:`taskspace.limits`).

    Each row's ``status`` is the run's :attr:`Result.status <taskspace.Result.status>`
    (:mod:`taskspace.verdict`: ``"ok"`` only when it tracked) and ``message`` the numbers
    behind it.
    """
    model = Arm.from_example(arm, task=task) if isinstance(arm, str) else arm
    if not mappings:
        raise ParameterError(f"mappings must name at least one of {', '.join(MAPPINGS)}")
    std = link_error_std
    true_arm = model.with_link_errors(std=std, seed=seed) if np.any(np.asarray(std) > 0) else model
    start = start_configuration(model, q0)
    q_near = near_singular_configuration(model, start, singular_fraction)
    n = max(1, round(duration / dt))
    traj = (
        trajectory
        if trajectory is not None
        else near_singular_path(true_arm, start, q_near, n * dt)
    )
    drive = [DCMotor.paper_default()] * model.nv if motors else None
    rows: list[CompareRow] = []
    results: dict[str, Result] = {}
    with progress_reporter(progress, len(mappings), "compare") as report:
        for name in mappings:
            row, res = _run(
                model,
                true_arm,
                name,
                traj,
                start,
                n * dt,
                dt,
                drive,
                bandwidth,
                joint_damping,
                limits,
            )
            rows.append(row)
            if res is not None:
                results[name] = res
            report(f"{name}: peak error {row.peak_error:.3g} ({row.status})")
    return Comparison(rows, results, model.name, _task_label(model), start, q_near)


def _task_label(arm: Arm) -> str:
    rows = [int(r) for r in arm.task_rows]
    names = {(0, 1): "xy", (0, 1, 2): "position", (0, 1, 2, 3, 4, 5): "pose"}
    return f"{names.get(tuple(rows), f'rows {rows}')} ({arm.task_dim}×{arm.nv})"


def _failed(
    name: str, status: str, gains: tuple[float, float, float] = (np.nan,) * 3, message: str = ""
) -> CompareRow:
    nan = float("nan")
    return CompareRow(name, *gains, nan, nan, nan, nan, nan, nan, status, message)


def _run(
    model: Arm,
    true_arm: Arm,
    name: str,
    traj: Trajectory,
    q0: np.ndarray,
    duration: float,
    dt: float,
    motors: list[DCMotor] | None,
    bandwidth: float,
    joint_damping: float | None,
    limits: bool = True,
) -> tuple[CompareRow, Result | None]:
    try:
        pid = suggest(model, name, motors=motors, dt=dt, bandwidth=bandwidth)
    except MappingError as err:
        return _failed(name, f"refused: {err}"), None
    kp, ki, kd = (float(np.ravel(g)[0]) for g in (pid.kp, pid.ki, pid.kd))
    gains = (kp, ki, kd)
    if joint_damping is None:  # per mapping: it depends on this mapping's gains
        joint_damping = suggested_joint_damping(model, dt, q0, motors=motors, pid=pid, mapping=name)
    ctrl = _TimedController(
        TaskSpaceController(
            model, pid, mapping=name, gravity=True, joint_damping=joint_damping, limits=limits
        )
    )
    plant = Plant(true_arm, motors=motors)
    res: Result | None
    try:
        res = simulate(plant, ctrl, traj, duration=duration, dt=dt, q0=q0)
    except (SimulationError, SingularJacobianError, MappingError) as err:
        res = getattr(err, "result", None)
        if res is None or len(res) < 2:
            status = "diverged" if isinstance(err, SimulationError) else "singular"
            msg = f"stopped at t = {ctrl.last_t:.3g} s: {type(err).__name__}: {err}"
            return _failed(name, status, gains, msg), None
    us = 1e6 * float(np.median(ctrl.times)) if ctrl.times else float("nan")
    verdict = res.verdict()
    status, message = verdict.status, verdict.message
    m, n = model.task_dim, model.nv
    if m > n and status in ("ok", "not converged") and res.error_norm[-1] > 0.1 * res.max_error():
        status = "not converged"  # the rows J cannot move keep their error
        message += f"; J is {m}×{n}: at most {n} of {m} task directions are controlled"
    row = CompareRow(
        name,
        kp,
        ki,
        kd,
        res.max_error(),
        res.rms_error(),
        float(res.error_norm[-1]),
        float(np.max(np.abs(res.v))),
        float(np.min(res.manipulability)),
        us,
        status,
        message,
    )
    return row, res


__all__ = [
    "COLUMNS",
    "MAPPINGS",
    "START_CONFIGURATIONS",
    "CompareRow",
    "Comparison",
    "JointSegmentPath",
    "compare_mappings",
    "near_singular_configuration",
    "near_singular_path",
]
