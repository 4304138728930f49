"""One sweep run: a plain, picklable :class:`RunSpec` → one summary row (a JSON-able dict).

A run is the paper's experiment (section 6) with the model error as a knob: the
*controller* believes in the nominal arm, the *plant* moves an arm whose link lengths
are off by manufacturing tolerances, and the camera (section 3) may be noisy.

* link lengths of the true arm: ``L_i^true = L_i (1 + ε z_i)``, ``z_i ~ N(0, 1)`` drawn
  from ``seed`` (link i = segment from joint i to joint i + 1, the last one to the end
  effector, as in :meth:`taskspace.Arm.with_link_errors`); ``ε = link_error``. The same
  seed gives the same direction ``z`` for every ε, so a curve of error against ε is
  smooth (common random numbers);
* camera noise: zero-mean Gaussian of standard deviation ``noise`` [m] on the measured
  task position (:class:`taskspace.Sensors`), seeded from ``seed``;
* the control law of eq. (22) (with g(q), Fig. 4) through the chosen mapping.

Every quantity the run uses is derived from the spec, so the same spec gives the same
row on any machine, process or Dask worker (up to the wall time).
"""

from __future__ import annotations

import functools
import hashlib
import json
import time
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, NamedTuple

import numpy as np

from .._validation import positive
from ..arm import Arm
from ..controller import TaskSpaceController
from ..errors import ParameterError, TaskspaceError, warn_renamed
from ..gains import suggest
from ..motor import DCMotor
from ..pid import PID
from ..plant import Plant
from ..result import Result
from ..sensors import Sensors
from ..simulate import simulate
from ..start import start_configuration
from ..trajectories import Circle, Fixed, Trajectory, paper_two_link
from .sweep_rows import Row, finish_row, jsonable, new_row

SCHEMA = 2
"""Version of the row format and of the spec → run recipe (part of every run id)."""

TRAJECTORIES = ("auto", "paper", "circle", "fixed")
"""Names accepted by ``RunSpec.trajectory``."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: plain data (picklable, JSON-able, hashable).

    Parameters
    ----------
    arm :
        ``"two_link"`` (the paper's arm, :meth:`taskspace.Arm.two_link`), an
        example-robot-data name (:func:`taskspace.available_examples`) or a URDF path.
    mapping :
        ``"transpose"``, ``"inverse"``, ``"pinv"`` or ``"dls"`` (:mod:`taskspace.mappings`).
    gains :
        ``(kp, ki, kd)`` of the task PID (units depend on the mapping, see
        :mod:`taskspace.controller`), or ``None`` for :func:`taskspace.gains.suggest`.
    link_error :
        ε, relative standard deviation of each true link length (0.02 = 2 %).
    seed :
        Seed of the link-length draw and of the camera noise.
    noise :
        Camera noise standard deviation [m] (0: exact camera).
    duration :
        Simulated time [s]; a whole number of ``dt``.
    dt :
        Control period [s].
    motors :
        Drive every joint by :meth:`taskspace.DCMotor.paper_default` (voltage-driven plant);
        ``None``: motors for ``"two_link"`` (the PMDC paper case), ideal torques otherwise.
    trajectory :
        ``"paper"`` (:func:`taskspace.trajectories.paper_two_link`, two-link only),
        ``"circle"`` (radius ``amplitude`` in the first two task rows, starting at x(q0) at
        rest), ``"fixed"`` (regulate to x(q0) + ``amplitude`` on the first task row) or
        ``"auto"`` (``"paper"`` for the two-link arm, ``"circle"`` otherwise).
    amplitude :
        Circle radius / step size [m] of ``"circle"`` / ``"fixed"``. (``"hold"``, the old
        spelling of ``"fixed"``, is accepted with a deprecation warning for one release.)
    ee, task :
        End-effector frame and task (``None``: the arm's default; ``"xy"`` for the
        two-link arm, ``"position"`` otherwise).
    gravity :
        Gravity compensation with the model's g(q) (Fig. 4).
    joint_damping :
        ``D`` [N·m·s/rad] of the controller (damps a redundant arm's self-motion).
    diverge_error :
        A run whose peak task error exceeds this [m] counts as diverged (as does one the
        simulator stops on NaN/Inf).
    q0 :
        Start configuration (nq,) [rad]; ``None`` for
        :func:`taskspace.start.start_configuration` (the start the CLI and
        :func:`~taskspace.studies.compare_mappings` use too).
    """

    arm: str = "two_link"
    mapping: str = "transpose"
    gains: tuple[float, float, float] | None = None
    link_error: float = 0.0
    seed: int = 0
    noise: float = 0.0
    duration: float = 1.0
    dt: float = 1e-3
    motors: bool | None = None
    trajectory: str = "auto"
    amplitude: float = 0.05
    ee: str | None = None
    task: str | None = None
    gravity: bool = True
    joint_damping: float = 0.0
    diverge_error: float = 0.5
    q0: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.q0 is not None:
            object.__setattr__(self, "q0", tuple(float(v) for v in self.q0))
        if self.gains is not None:
            g = tuple(float(v) for v in self.gains)
            if len(g) != 3:
                raise ParameterError(f"RunSpec.gains must be (kp, ki, kd), got {self.gains!r}")
            object.__setattr__(self, "gains", g)
        for name in (
            "link_error",
            "noise",
            "duration",
            "dt",
            "amplitude",
            "joint_damping",
            "diverge_error",
        ):
            value = positive(f"RunSpec.{name}", getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "seed", int(self.seed))
        if self.trajectory == "hold":  # the old word for a regulation target
            warn_renamed("RunSpec(trajectory='hold')", "trajectory='fixed'", stacklevel=4)
            object.__setattr__(self, "trajectory", "fixed")
        if self.trajectory not in TRAJECTORIES:
            raise ParameterError(
                f"RunSpec.trajectory must be one of {TRAJECTORIES}, got {self.trajectory!r}"
            )

    def resolved(self) -> RunSpec:
        """The same run with every ``None``/``"auto"`` default made explicit."""
        two = self.arm == "two_link"
        return replace(
            self,
            motors=two if self.motors is None else bool(self.motors),
            trajectory=("paper" if two else "circle")
            if self.trajectory == "auto"
            else self.trajectory,
            task=("xy" if two else "position") if self.task is None else self.task,
        )

    @property
    def run_id(self) -> str:
        """Stable 16-hex-digit id: a hash of the resolved spec (and :data:`SCHEMA`)."""
        text = json.dumps({"schema": SCHEMA, **asdict(self.resolved())}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def to_dict(self) -> dict[str, Any]:
        """The resolved fields as a JSON-able dict (``gains`` as a list or None)."""
        d = asdict(self.resolved())
        d["gains"] = None if d["gains"] is None else list(d["gains"])
        d["q0"] = None if d["q0"] is None else list(d["q0"])
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunSpec:
        """Inverse of :meth:`to_dict`; unknown keys are ignored (e.g. a whole result row)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


# ----------------------------------------------------------------------------- building
@functools.lru_cache(maxsize=32)
def _load_arm(arm: str, ee: str | None, task: str) -> Arm:
    """Nominal arm, loaded once per process (callers take a ``.copy()``)."""
    if arm == "two_link":
        return Arm.two_link(task=task)
    if arm.endswith(".urdf") or "/" in arm:
        return Arm.from_urdf(arm, ee, task)
    return Arm.from_example(arm, ee, task)


def nominal_arm(spec: RunSpec) -> Arm:
    """A fresh copy of the spec's nominal (model) arm."""
    s = spec.resolved()
    assert s.task is not None
    return _load_arm(s.arm, s.ee, s.task).copy()


def length_scales(spec: RunSpec, n_links: int) -> np.ndarray:
    """True-to-nominal link length factors ``1 + ε z`` (floored at 0.05)."""
    z = np.random.default_rng(spec.seed).standard_normal(n_links)
    return np.maximum(1.0 + spec.link_error * z, 0.05)


def noise_seed(seed: int) -> int:
    """Seed of the camera noise, independent of the link-length draw of the same ``seed``."""
    return int(np.random.SeedSequence([seed, 1]).generate_state(1)[0])


@functools.lru_cache(maxsize=64)
def _suggested(
    arm: str, ee: str | None, task: str, mapping: str, motors: bool, dt: float
) -> tuple[Any, Any, Any]:
    model = _load_arm(arm, ee, task).copy()
    m = [DCMotor.paper_default()] * model.nv if motors else None
    pid = suggest(model, mapping, motors=m, dt=dt)
    return pid.kp, pid.ki, pid.kd


def start_and_path(spec: RunSpec, model: Arm) -> tuple[np.ndarray, Trajectory]:
    """Initial configuration q0 and the desired task trajectory of a resolved spec."""
    if spec.trajectory == "paper":
        if spec.arm != "two_link":
            raise ParameterError(
                f"trajectory='paper' is the two-link path of section 6; arm {spec.arm!r} "
                f"needs trajectory='circle' or 'fixed'"
            )
        l1, l2 = (float(np.linalg.norm(M.translation)) for M in model.link_placements()[1:])
        path = paper_two_link(l1, l2)
        return path.start_q(), path
    q0 = start_configuration(model, spec.q0)
    x0 = model.task_position(q0)
    if spec.trajectory == "fixed":
        target = x0.copy()
        target[0] += spec.amplitude
        return q0, Fixed(target)
    if model.task_dim < 2:
        raise ParameterError(f"trajectory='circle' needs a task of >= 2 rows, got {model.task_dim}")
    center = x0.copy()
    center[0] -= spec.amplitude  # phase 0 is center + R u: start on x0
    axes = np.zeros((2, model.task_dim))
    axes[0, 0] = axes[1, 1] = 1.0
    return q0, Circle(center, spec.amplitude, period=2.0, axes=axes, ramp_time=0.5)


# ----------------------------------------------------------------------------- running
def run_spec(spec: RunSpec, loop: str = "python") -> Row:
    """Simulate one spec and summarise it (the default runner of :func:`taskspace.studies.sweep`).

    ``loop`` is :func:`taskspace.simulate`'s: ``"python"`` (default) gives the rows of
    the lock-step batches (:func:`~taskspace.studies.sweep_batch.run_specs`) bit for bit;
    ``"auto"`` takes the compiled loop where it is installed and covers the run (rows
    equal to the Python loop's to ~1e-12, not bit for bit).

    Returns
    -------
    dict
        The resolved spec fields plus ``run_id``, ``status`` (the run's
        :attr:`Result.status <taskspace.Result.status>`, :mod:`taskspace.verdict`:
        ``"ok"`` only when it tracked; ``"diverged"`` also when the peak error exceeds
        ``diverge_error``; or ``"failed"``: the controller could not run, e.g. J⁻¹ of a
        rectangular J), ``message`` (the numbers behind the status),
        ``diverged`` (bool), ``diverge_time`` [s] (where the simulator stopped: NaN/Inf
        state, or a controller error mid-run such as J⁻¹ at a singularity),
        ``max_error`` / ``rms_error`` / ``final_error`` [m] (true task error, eq. 16),
        ``late_max_error`` [m] (peak over the second half of the run, after the start
        transient), ``saturation`` (fraction of
        control periods with a clipped motor voltage; None without motors),
        ``min_manipulability`` of the true arm, ``kp``/``ki``/``kd`` used, ``message``,
        ``wall_time`` [s] and ``sim_rate`` (simulated s per wall s).
    """
    t_start = time.perf_counter()
    spec = spec.resolved()
    row = new_row(spec)
    value: Result | TaskspaceError
    try:
        value = simulate_inputs(spec, build_run(spec, row), loop)
    except TaskspaceError as err:
        value = err
    return finish_row(spec, row, value, t_start)


class RunInputs(NamedTuple):
    """What :func:`taskspace.simulate` takes for one spec (:func:`build_run`)."""

    plant: Plant
    controller: TaskSpaceController
    path: Trajectory
    q0: np.ndarray
    sensors: Sensors | None


def simulate_inputs(spec: RunSpec, run: RunInputs, loop: str) -> Result:
    """:func:`taskspace.simulate` of ``spec`` on its built inputs, by the loop ``loop``."""
    return simulate(
        run.plant,
        run.controller,
        run.path,
        spec.duration,
        spec.dt,
        run.q0,
        sensors=run.sensors,
        loop=loop,
    )


def build_run(spec: RunSpec, row: Row, shared: dict[object, Any] | None = None) -> RunInputs:
    """The plant, controller, path, start and sensors of a resolved spec.

    Records the gains and length scales in ``row`` (and the plant's voltage limits under
    ``"_vmax"`` for :func:`~taskspace.studies.sweep_rows.finish_row`). ``shared``: a dict
    kept across the specs of one batch (:func:`~taskspace.studies.sweep_batch.run_specs`);
    the runs whose specs agree on them then share one nominal arm (every controller's
    model, which it only reads), one reference path and one start, instead of building
    equal copies. ``None``: everything is built for this run alone.
    """
    assert spec.task is not None and spec.motors is not None
    arm_key = ("arm", spec.arm, spec.ee, spec.task)
    if shared is None:
        model = nominal_arm(spec)
    else:
        if arm_key not in shared:
            shared[arm_key] = nominal_arm(spec)
        model = shared[arm_key]
    scales = length_scales(spec, model.nv)
    # Plant copies the arm it is given, so the nominal one itself may be passed
    true_arm = model.with_link_errors(length_scale=list(scales)) if spec.link_error else model
    motors = [DCMotor.paper_default()] * model.nv if spec.motors else None
    plant = Plant(true_arm, motors)
    if spec.gains is None:
        kp, ki, kd = _suggested(spec.arm, spec.ee, spec.task, spec.mapping, spec.motors, spec.dt)
    else:
        kp, ki, kd = spec.gains
    row.update(
        kp=jsonable(kp),
        ki=jsonable(ki),
        kd=jsonable(kd),
        length_scales=[float(s) for s in scales] if spec.link_error else None,
    )
    row["_vmax"] = None if plant.motor_arrays is None else plant.motor_arrays.max_voltage
    ctrl = TaskSpaceController(
        model,
        PID(kp, ki, kd),
        mapping=spec.mapping,
        gravity=spec.gravity,
        joint_damping=spec.joint_damping,
    )
    path_key = (arm_key, spec.trajectory, spec.amplitude, spec.q0)
    if shared is None:
        q0, path = start_and_path(spec, model)
    else:
        if path_key not in shared:
            shared[path_key] = start_and_path(spec, model)
        q0, path = shared[path_key]
        q0 = q0.copy()
    sensors = Sensors(camera_noise=spec.noise, seed=noise_seed(spec.seed)) if spec.noise else None
    return RunInputs(plant, ctrl, path, q0, sensors)


__all__ = [
    "SCHEMA",
    "TRAJECTORIES",
    "RunInputs",
    "RunSpec",
    "build_run",
    "length_scales",
    "noise_seed",
    "run_spec",
    "start_and_path",
]
