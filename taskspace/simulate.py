"""Closed-loop simulation: a digital controller on a continuous-time plant.

The controller runs every control period ``dt`` and its command is held constant
(zero-order hold) while the plant is integrated in ``substeps`` finer substeps of
``h = dt / substeps`` (scheme in :mod:`taskspace.plant`). At each control instant
``t_k = k dt``:

1. the true state is logged and measured (encoders, camera: :class:`~taskspace.Sensors`);
   one frame-Jacobian pass gives ``x(q_k)`` and ``J(q_k)`` of the true arm (``det J`` and
   the manipulability are computed from the kept Jacobians per block of samples);
2. the trajectory gives the reference ``(x_d, ẋ_d, ẍ_d)`` at ``t_k`` (sampled ahead in
   blocks with ``sample_many``, so it must be a function of ``t`` alone);
3. ``u_k = controller.step(meas, ref, dt)`` (protocol in :mod:`taskspace.controller_base`);
   voltages are clipped to ``±max_voltage`` by the plant;
4. the plant is advanced to ``t_k+1`` under ``u_k`` and the new state checked (a non-finite
   command shows up there as a non-finite state and is reported as the command's fault).

Everything is preallocated: the loop validates nothing the integrator produced and calls
Pinocchio once per substep (ABA) plus once per sample (frame Jacobian).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._bounds import MAX_SAMPLES, allocate, check_run_size
from ._drive import plant_output
from ._run_report import condition_meta, run_meta, warn_about_run
from ._typing import JsonDict
from ._validation import positive
from .compiled import check_loop, run_loop
from .controller_base import Controller, Measurement
from .errors import ParameterError, SimulationError, TaskspaceError
from .plant import PlantState
from .plants.base import PlantProtocol, StepperProtocol, missing_members
from .provenance import describe_run
from .result import Result
from .result_files import arm_labels
from .sensors import Sensors, as_sensors
from .simulate_log import _Log, _task_errors, _TaskKinematics
from .simulate_loop import VIEWER_PERIOD, _References, _Run
from .stepper import MOTOR_SUBSTEP, TORQUE_SUBSTEP, check_integrator, default_substeps
from .trajectories import Trajectory, as_trajectory
from .viewer_base import Viewer

# the loop's pieces, importable from here as before (the Recorder, the compiled loop)
_PRIVATE = (_References, _Run, _TaskKinematics, _task_errors)


def simulate(
    plant: PlantProtocol,
    controller: Controller,
    trajectory: Trajectory | ArrayLike,
    duration: float,
    dt: float = 1e-3,
    q0: ArrayLike | None = None,
    *,
    substeps: int | None = None,
    sensors: Sensors | None = None,
    viewer: Viewer | None = None,
    progress: bool = False,
    integrator: str = "semi-implicit",
    max_samples: int | None = None,
    loop: str = "auto",
) -> Result:
    """Simulate ``controller`` driving ``plant`` along ``trajectory``.

    Parameters
    ----------
    plant :
        The true arm and its drive: a :class:`~taskspace.Plant`, a
        :class:`~taskspace.plants.MuJoCoPlant` or any object that follows
        :class:`~taskspace.plants.PlantProtocol`.
    controller :
        A :class:`~taskspace.Controller`; its ``output`` after ``reset(plant)`` must be
        ``"voltage"`` for a plant with motors and ``"torque"`` otherwise.
    trajectory :
        A :class:`~taskspace.trajectories.Trajectory` or a fixed target array.
    duration :
        Simulated time [s]; a whole number of control periods.
    dt :
        Control period [s].
    q0 :
        Initial joint configuration (nq,), at rest with zero motor current; default neutral.
    substeps :
        Physics substeps per control period (default :func:`default_substeps`).
    sensors :
        Sensor models; ``None`` for exact measurements.
    viewer :
        A :class:`~taskspace.Viewer`: any object with ``update(t, q, x, x_des)``
        (e.g. :class:`~taskspace.MeshcatViewer`), called every :data:`VIEWER_PERIOD` of
        simulated time. Its exceptions are caught: one :class:`ViewerWarning`, then the run
        goes on without it.
    progress :
        Show a tqdm progress bar.
    integrator :
        ``"semi-implicit"`` (default) or ``"rk4"`` (see :mod:`taskspace.plant`).
    max_samples :
        Most samples ``duration / dt + 1`` to log (default :data:`MAX_SAMPLES`, 2·10⁶);
        a longer run is refused before anything is allocated.
    loop :
        ``"auto"`` (default): the compiled loop of :mod:`taskspace.compiled` when its
        extension is installed and covers the run, else this module's Python loop (the
        same results); ``"python"``: always the Python loop; ``"compiled"``: the compiled
        loop, or :class:`ParameterError` saying why it cannot run this simulation.
        ``Result.meta["loop"]`` records which loop ran and why.

    Returns
    -------
    Result
        Samples at ``t_k = k dt``, k = 0 … duration/dt.

    Raises
    ------
    SimulationError
        If the state becomes NaN/Inf or absurdly large, or the controller returns NaN/Inf;
        ``err.time`` is the time and ``err.result`` the :class:`Result` up to the last good
        sample. Also when the encoders (``sensors``) read NaN/Inf.
    TaskspaceError
        Raised by ``controller.step`` (e.g. :class:`~taskspace.SingularJacobianError` from
        J⁻¹ at a singularity) is re-raised as it is, with ``err.time`` and ``err.result``
        (the samples before that step) set as for :class:`SimulationError`.

    Warns
    -----
    SimulationWarning
        After the run, if the motor voltage sat at ``±max_voltage`` for 0.1 s or more in
        total, or the camera gave no finite reading at some instants (dropouts); the
        message gives the times.

    Notes
    -----
    The function is long only by this docstring: its body is :func:`prepare_run`, the
    loop and :func:`finish_run`.
    """
    check_loop(loop)
    setup = prepare_run(
        plant, controller, trajectory, duration, dt, q0, substeps, sensors, integrator, max_samples
    )
    traj, sens, stepper, log = setup.traj, setup.sens, setup.stepper, setup.log
    run = _Run(plant, controller, traj, setup.dt, stepper, log, sens, viewer, progress)
    with np.errstate(over="ignore", invalid="ignore"):
        last, loop_record = run_loop(run, setup.n_steps, loop, integrator)
    return finish_run(
        plant,
        controller,
        traj,
        sens,
        setup.state0,
        log,
        RunEnd(last, run.raised, run.failure),
        dt=setup.dt,
        duration=setup.duration,
        substeps=setup.substeps,
        integrator=integrator,
        loop=loop_record,
    )


class RunSetup(NamedTuple):
    """A checked, prepared run (:func:`prepare_run`): what its loop starts from."""

    traj: Trajectory
    sens: Sensors | None
    state0: PlantState
    stepper: StepperProtocol  #: loaded with ``state0``
    log: _Log  #: preallocated for ``n_steps + 1`` samples
    n_steps: int
    dt: float
    duration: float
    substeps: int


def _check_run(
    plant: PlantProtocol,
    controller: Controller,
    duration: float,
    dt: float,
    substeps: int | None,
    integrator: str,
    max_samples: int | None,
) -> tuple[float, float, int, int]:
    """The checked ``(dt, duration, n_steps, substeps)`` of a run (errors as :func:`simulate`)."""
    missing = missing_members(plant)
    if missing:
        raise ParameterError(
            f"plant must be a taskspace.Plant or follow taskspace.plants.PlantProtocol; "
            f"{type(plant).__name__} lacks {', '.join(missing)}"
        )
    if not (
        callable(getattr(controller, "reset", None)) and callable(getattr(controller, "step", None))
    ):
        raise ParameterError(
            f"controller must have reset(plant) and step(meas, ref, dt) (taskspace.Controller), "
            f"got {type(controller).__name__}"
        )
    dt = positive("dt", dt)
    duration = positive("duration", duration)
    n_steps = round(duration / dt)
    if n_steps < 1 or abs(n_steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ParameterError(
            f"duration = {duration:g} s must be a positive whole number of control periods "
            f"dt = {dt:g} s (e.g. duration={max(n_steps, 1) * dt:g})"
        )
    if substeps is None:
        substeps = default_substeps(plant, dt)
    elif int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps must be a positive integer, got {substeps!r}")
    check_run_size(plant, n_steps, int(substeps), max_samples)
    check_integrator(integrator)
    return dt, duration, n_steps, int(substeps)


def prepare_run(
    plant: PlantProtocol,
    controller: Controller,
    trajectory: Trajectory | ArrayLike,
    duration: float,
    dt: float,
    q0: ArrayLike | None,
    substeps: int | None,
    sensors: Sensors | None,
    integrator: str,
    max_samples: int | None,
) -> RunSetup:
    """Check a run's inputs, reset the controller and sensors, build the stepper and log.

    Shared by :func:`simulate` and :func:`taskspace.simulate_batch` (same checks, same
    errors). Raises as :func:`simulate` documents (ParameterError, DimensionError, ...).
    """
    dt, duration, n_steps, substeps = _check_run(
        plant, controller, duration, dt, substeps, integrator, max_samples
    )
    arm = plant.arm
    traj = as_trajectory(trajectory, arm.task_dim)
    sens = as_sensors(sensors)
    if sens is not None:
        sens.reset(dt)
    state0 = plant.state0(q0)
    controller.reset(plant)
    output = getattr(controller, "output", None)
    if output != plant_output(plant):
        raise ParameterError(
            f"{type(controller).__name__}.output is {output!r} but the plant expects "
            f"{plant_output(plant)!r} commands (plant.output); set controller.output in "
            f"reset(plant) from plant.output"
        )
    stepper = plant.stepper(dt / int(substeps), int(substeps), integrator)
    stepper.set_state(state0)
    log = allocate(lambda: _Log(plant, n_steps + 1), n_steps + 1)
    log.sensors = sens is not None
    return RunSetup(traj, sens, state0, stepper, log, n_steps, dt, duration, int(substeps))


class RunEnd(NamedTuple):
    """How a run's loop ended: its last good sample and what stopped it, if anything."""

    last: int  #: index of the last good sample
    raised: tuple[Exception, float] | None  #: the controller's exception and its time
    failure: tuple[str, float] | None  #: a failure message (divergence, bad command) and time


def _meta(
    plant: PlantProtocol,
    controller: Controller,
    traj: Trajectory,
    sens: Sensors | None,
    state0: PlantState,
    dt: float,
    duration: float,
    substeps: int,
    integrator: str,
    loop: dict[str, str] | None,
    describe: bool = True,
) -> JsonDict:
    """The run's ``Result.meta``: settings, labels and (``describe``) the description
    that reruns it."""
    arm = plant.arm
    meta: JsonDict = {
        "dt": dt,
        "substeps": substeps,
        "integrator": integrator,
        "duration": duration,
        "arm": arm.name,
        "task_rows": [int(r) for r in arm.task_rows],
        "output": plant_output(plant),
        "voltage_driven": plant_output(plant) == "voltage",  # deprecated key: use "output"
        "controller": repr(controller),
        **({} if loop is None else {"loop": loop}),
        **arm_labels(arm),
    }
    if describe:
        meta["run"] = describe_run(
            plant,
            controller,
            traj,
            sens,
            state0.q,
            dt=dt,
            duration=duration,
            substeps=substeps,
            integrator=integrator,
        )
    return meta


def finish_run(
    plant: PlantProtocol,
    controller: Controller,
    traj: Trajectory,
    sens: Sensors | None,
    state0: PlantState,
    log: _Log,
    end: RunEnd,
    *,
    dt: float,
    duration: float,
    substeps: int,
    integrator: str,
    loop: dict[str, str] | None = None,
    describe: bool = True,
) -> Result:
    """The :class:`Result` of a finished loop: meta, warnings, and the error if it stopped.

    Shared by :func:`simulate` and :func:`taskspace.simulate_batch`, so a batch run's
    result, warnings and exceptions are those of the same run simulated alone. ``loop``
    is the record of which loop ran (:func:`taskspace.compiled.run_loop`), kept as
    ``meta["loop"]``. ``describe=False`` leaves ``meta["run"]`` (the description
    :func:`taskspace.rerun` needs) out: a caller that keeps only a summary of the run
    (the sweep's batched runner) need not pay for it.
    """
    meta = _meta(
        plant, controller, traj, sens, state0, dt, duration, substeps, integrator, loop, describe
    )
    meta.update(run_meta(plant, end.raised, end.failure))
    result = log.result(end.last + 1, meta)
    result.meta.update(condition_meta(log.kinematics.condition[: len(result)], dt))
    activity = getattr(controller, "limit_activity", None)
    if callable(activity):
        result.limit_activity = np.asarray(activity(len(result)), dtype=float)
    warn_about_run(
        result,
        None if plant.motor_arrays is None else plant.motor_arrays.max_voltage,
        sens is not None,
    )
    if end.raised is not None:  # the controller raised: keep its type, add the time and result
        err, time = end.raised
        if hasattr(err, "add_note"):  # Python >= 3.11: shown under the traceback
            err.add_note(  # type: ignore[attr-defined]
                f"raised by {type(controller).__name__}.step at t = {time:.6g} s; "
                f"err.result holds the run up to t = {result.t[-1] if len(result) else 0:.6g} s"
            )
        if isinstance(err, TaskspaceError):
            err.time, err.result = time, result  # type: ignore[attr-defined]
        raise err
    if end.failure is not None:
        message, time = end.failure
        raise SimulationError(message, time=time, result=result)
    return result


__all__ = [
    "MAX_SAMPLES",
    "MOTOR_SUBSTEP",
    "TORQUE_SUBSTEP",
    "VIEWER_PERIOD",
    "Measurement",
    "PlantState",
    "default_substeps",
    "simulate",
]
