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

import math
import warnings
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from ._bounds import MAX_SAMPLES, allocate, check_run_size, sample_references
from ._drive import plant_output
from ._run_report import condition_meta, run_meta, warn_about_run
from ._validation import positive
from .compiled import check_loop, run_loop
from .controller_base import Controller, Measurement
from .errors import (
    DimensionError,
    ParameterError,
    SimulationError,
    TaskspaceError,
    ViewerWarning,
)
from .plant import PlantState
from .plants.base import PlantProtocol, StepperProtocol, missing_members
from .provenance import describe_run
from .result import Result
from .result_files import arm_labels
from .sensors import Sensors, as_sensors
from .stepper import MOTOR_SUBSTEP, TORQUE_SUBSTEP, check_integrator, default_substeps
from .trajectories import Reference, Trajectory, as_trajectory
from .viewer_base import Viewer

VIEWER_PERIOD = 1.0 / 30.0
"""Simulated time [s] between two viewer updates."""
_ABSURD = 1e16  # |state|² beyond this (|q|, |q̇|, |i| ~ 1e8) counts as diverged
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def simulate(
    plant: PlantProtocol,
    controller: Controller,
    trajectory: Trajectory | Any,
    duration: float,
    dt: float = 1e-3,
    q0: Any = None,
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


def prepare_run(
    plant: PlantProtocol,
    controller: Controller,
    trajectory: Trajectory | Any,
    duration: float,
    dt: float,
    q0: Any,
    substeps: int | None,
    sensors: Sensors | None,
    integrator: str,
    max_samples: int | None,
) -> RunSetup:
    """Check a run's inputs, reset the controller and sensors, build the stepper and log.

    Shared by :func:`simulate` and :func:`taskspace.simulate_batch` (same checks, same
    errors). Raises as :func:`simulate` documents (ParameterError, DimensionError, ...).
    """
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
) -> Result:
    """The :class:`Result` of a finished loop: meta, warnings, and the error if it stopped.

    Shared by :func:`simulate` and :func:`taskspace.simulate_batch`, so a batch run's
    result, warnings and exceptions are those of the same run simulated alone. ``loop``
    is the record of which loop ran (:func:`taskspace.compiled.run_loop`), kept as
    ``meta["loop"]``.
    """
    arm = plant.arm
    meta = {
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
        "run": describe_run(
            plant,
            controller,
            traj,
            sens,
            state0.q,
            dt=dt,
            duration=duration,
            substeps=substeps,
            integrator=integrator,
        ),
    }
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


class _Log:
    """Preallocated per-sample arrays."""

    def __init__(self, plant: PlantProtocol, n: int) -> None:
        arm = plant.arm
        m, nv = arm.task_dim, plant.nv
        self.plant = plant
        self.sensors = False
        nq, ni = plant.nq, nv if plant_output(plant) == "voltage" else 0
        self.state = np.zeros((n, nq + nv + ni))  # rows [q, v, i]: one copy per sample
        self.q = self.state[:, :nq]
        self.v = self.state[:, nq : nq + nv]
        self.i = self.state[:, nq + nv :] if ni else np.full((n, nv), np.nan)
        self.kinematics = _TaskKinematics(arm, n)
        self.x = self.kinematics.x
        self.x_des = np.zeros((n, m))
        self.x_measured = np.zeros((n, m))
        self.u = np.full((n, nv), np.nan)

    def result(self, n: int, meta: dict[str, Any]) -> Result:
        plant, arm = self.plant, self.plant.arm
        q, v, x, x_des = self.q[:n], self.v[:n], self.x[:n], self.x_des[:n]
        error = _task_errors(arm, x_des, x)
        kin = self.kinematics
        kin.finish(n)
        det_j, manip = kin.det_j[:n].copy(), kin.manipulability[:n].copy()
        ma = plant.motor_arrays
        torque: np.ndarray
        voltage: np.ndarray
        current: np.ndarray
        if ma is None:
            torque, voltage = self.u[:n].copy(), np.full((n, plant.nv), np.nan)
            current = voltage.copy()
        else:
            current, voltage = self.i[:n].copy(), self.u[:n].copy()
            torque = ma.torque(current, v)
        return Result(
            t=np.arange(n) * float(meta["dt"]),
            q=q.copy(),
            v=v.copy(),
            x=x.copy(),
            x_des=x_des.copy(),
            error=error,
            torque=torque,
            voltage=voltage,
            current=current,
            det_j=det_j,
            manipulability=manip,
            x_measured=self.x_measured[:n].copy() if self.sensors else x.copy(),
            meta=meta,
        )


def _task_errors(arm: Any, x_des: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x_des ⊖ x`` row by row (vectorized for position rows)."""
    if not arm.rows.has_angular:
        return x_des - x
    return np.array([arm.task_difference(a, b) for a, b in zip(x_des, x, strict=True)]).reshape(
        x.shape
    )


class _TaskKinematics:
    """The true arm's task position and Jacobian measures at every sample, in one pass.

    :attr:`measure` ``(q, k)`` calls Pinocchio's frame Jacobian (its forward pass also
    places the end effector), logs ``x(q)`` in row ``k`` of :attr:`x` and returns that
    row; samples come in order and q is trusted (it comes from the integrator). The frame
    Jacobians are kept for a block of samples; ``det J`` (square J only) and
    ``sqrt(det(J Jᵀ))`` are computed per block, vectorized, into :attr:`det_j` and
    :attr:`manipulability`; :meth:`finish` does the last block.
    """

    BLOCK = 256

    def __init__(self, arm: Any, n: int) -> None:
        model, data, frame = arm.model, arm.model.createData(), arm.ee_id
        jacobian, place, lwa = pin.computeFrameJacobian, pin.updateFramePlacement, _LWA
        rows = arm.task_rows
        m, nv, size = len(rows), arm.nv, self.BLOCK
        index = arm.rows.index
        self.index, self.square = index, m == nv
        self.det_j, self.manipulability = np.full(n, np.nan), np.full(n, np.nan)
        self.condition = np.full(n, np.nan)  # σ_max/σ_min of J (of its nonzero part if m > nv)
        self.wide = m > nv
        self.frame_jacobians = J6 = np.empty((size, 6, nv))
        rows_of = J6[:, :, 0] if nv == 1 else J6  # Pinocchio gives a 1-joint J as (6,)
        self.start = 0
        if isinstance(index, slice) and rows[-1] < 3:  # x = rows of the frame translation
            P = np.zeros((n, 3))
            self.x = X = P[:, index]

            def measure(q: np.ndarray, k: int) -> np.ndarray:
                j = k - self.start
                if j == size:
                    self._reduce(k)
                    self.start, j = k, 0
                rows_of[j] = jacobian(model, data, q, frame, lwa)
                P[k] = place(model, data, frame).translation
                return X[k]

        else:  # orientation rows or non-contiguous rows
            self.x = X = np.zeros((n, m))
            task_position = arm.task_position

            def measure(q: np.ndarray, k: int) -> np.ndarray:
                j = k - self.start
                if j == size:
                    self._reduce(k)
                    self.start, j = k, 0
                rows_of[j] = jacobian(model, data, q, frame, lwa)
                xk = X[k]
                xk[:] = task_position(q)
                return xk

        self.measure = measure

    def _reduce(self, end: int) -> None:
        start = self.start
        Js = self.frame_jacobians[: end - start][:, self.index]
        if self.square:
            self.det_j[start:end] = np.linalg.det(Js)
        JJt = Js @ Js.transpose(0, 2, 1)
        gram = np.linalg.det(JJt)
        self.manipulability[start:end] = np.sqrt(np.maximum(gram, 0.0))
        small = Js.transpose(0, 2, 1) @ Js if self.wide else JJt
        lam = np.linalg.eigvalsh(small)
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa = np.sqrt(lam[:, -1] / np.maximum(lam[:, 0], 0.0))
        self.condition[start:end] = np.where(np.isfinite(kappa), kappa, np.inf)

    def finish(self, n: int) -> None:
        """Compute the measures of the samples ``start … n-1`` (the last block)."""
        if n > self.start:
            self._reduce(n)


class _Run:
    """The control loop (kept apart so :func:`simulate` stays readable)."""

    def __init__(
        self,
        plant: PlantProtocol,
        controller: Any,
        traj: Trajectory,
        dt: float,
        stepper: StepperProtocol,
        log: _Log,
        sensors: Sensors | None,
        viewer: Viewer | None,
        progress: bool,
    ) -> None:
        self.plant, self.controller, self.traj, self.dt = plant, controller, traj, dt
        self.stepper, self.log, self.sensors, self.viewer = stepper, log, sensors, viewer
        self.progress = progress
        self.failure: tuple[str, float] | None = None
        self.raised: tuple[Exception, float] | None = None
        self.view_every = max(1, round(VIEWER_PERIOD / dt))

    def _bar(self, total: int) -> Any:
        if not self.progress:
            return None
        from tqdm.auto import tqdm

        return tqdm(total=total, unit="step", desc="simulate")

    def _coerce(self, u: Any, t: float) -> np.ndarray:
        """Validate an unusual controller output (list, wrong dtype, wrong shape)."""
        nv = self.plant.nv
        try:
            arr = np.asarray(u, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise DimensionError(
                f"{type(self.controller).__name__}.step must return an ({nv},) array of "
                f"{plant_output(self.plant)}s, got {type(u).__name__} at t = {t:.6g} s"
            ) from err
        if arr.shape != (nv,):
            raise DimensionError(
                f"{type(self.controller).__name__}.step must return an ({nv},) array of "
                f"{plant_output(self.plant)}s, got shape {arr.shape} at t = {t:.6g} s"
            )
        return arr

    def _show(self, t: float, k: int) -> None:
        log, viewer = self.log, self.viewer
        if viewer is None:  # it failed before
            return
        try:
            viewer.update(t, log.q[k].copy(), log.x[k].copy(), log.x_des[k].copy())
        except Exception as err:
            warnings.warn(
                f"viewer.update failed at t = {t:.6g} s ({type(err).__name__}: {err}); "
                f"the simulation goes on without the viewer",
                ViewerWarning,
                stacklevel=4,
            )
            self.viewer = None

    def loop(self, n_steps: int) -> int:
        """Run; return the index of the last good sample."""
        bar = self._bar(n_steps)
        try:
            return self._loop(n_steps, bar)
        finally:
            if bar is not None:
                bar.close()

    def _loop(self, n_steps: int, bar: Any) -> int:
        log, stepper, sens, nv = self.log, self.stepper, self.sensors, self.plant.nv
        ctrl_step, dt, viewer = self.controller.step, self.dt, self.viewer
        view_every = self.view_every
        task_position = log.kinematics.measure
        S, Q, V, XM, U = log.state, log.q, log.v, log.x_measured, log.u
        refs = _References(self.traj, dt, n_steps + 1, log.x_des)
        block, first, end = refs.block, 0, 0
        advance, s = stepper.advance, stepper.physical_state()
        ma = self.plant.motor_arrays
        clip = ma is not None
        vmax = ma.max_voltage if ma is not None else np.zeros(nv)
        vmin = -vmax
        shape, ndarray, isfinite = (nv,), np.ndarray, math.isfinite
        minimum, maximum, new = np.minimum, np.maximum, tuple.__new__
        chunk = max(1, n_steps // 100)
        for k in range(n_steps + 1):
            t = k * dt
            S[k] = s
            qk, vk = Q[k], V[k]
            xk = task_position(qk, k)  # writes X[k] (and J of sample k)
            if sens is None:
                meas = new(Measurement, (t, qk, vk, xk))
            else:
                qm, vm = sens.measure_joints(qk, vk)
                if not isfinite(qm.dot(qm) + vm.dot(vm)):
                    self.failure = (
                        f"the encoders gave a non-finite reading at t = {t:.6g} s: "
                        f"q = {qm}, v = {vm}",
                        t,
                    )
                    return k - 1
                xm = XM[k]
                xm[:] = sens.measure_task(t, xk)
                meas = Measurement(t, qm, vm, xm)
            if k == end:
                block, first, end = refs.fill(k)
            try:
                u = ctrl_step(meas, block[k - first], dt)
            except Exception as err:  # e.g. SingularJacobianError: re-raised with the time
                self.raised = (err, t)
                return k - 1
            if u.__class__ is not ndarray or u.shape != shape:
                u = self._coerce(u, t)
            uk = U[k]
            if clip:
                minimum(maximum(u, vmin, out=uk), vmax, out=uk)
            else:
                uk[:] = u
            if viewer is not None and k % view_every == 0:
                self._show(t, k)
                viewer = self.viewer  # None once it has failed
            if k == n_steps:
                if not isfinite(uk.dot(uk)):
                    return self._bad_command(u, t, k)
                break
            s = advance(uk)  # a non-finite command makes the state non-finite: caught below
            if not s.dot(s) < _ABSURD:
                if not isfinite(uk.dot(uk)):
                    return self._bad_command(u, t, k)
                self.failure = (
                    f"the simulation diverged between t = {t:.6g} s and t = {t + dt:.6g} s "
                    f"(state {'NaN/Inf' if not np.isfinite(s).all() else 'beyond 1e8'}); "
                    f"try a smaller dt or more substeps, or check the controller gains",
                    t + dt,
                )
                return k
            if bar is not None and (k + 1) % chunk == 0:
                bar.update(chunk)
        if bar is not None:
            bar.update(n_steps - bar.n)
        return n_steps

    def _bad_command(self, u: Any, t: float, k: int) -> int:
        u = np.asarray(u)
        what = "a non-finite" if not np.isfinite(u).all() else "a float64-overflowing"
        self.failure = (
            f"{type(self.controller).__name__} returned {what} "
            f"{plant_output(self.plant)} command at t = {t:.6g} s: {u}",
            t,
        )
        return k


class _References:
    """The trajectory sampled ahead in blocks (``sample_many``): one ``Reference`` per step.

    Sample ``k`` is the reference at ``t_k = k dt`` (``trajectory.sample(k * dt)``); its
    ``x`` is a row of the log's ``x_des``, written here.
    """

    BLOCK = 256

    def __init__(self, traj: Trajectory, dt: float, n: int, x_des: np.ndarray) -> None:
        self.traj, self.dt, self.n, self.x_des = traj, dt, n, x_des
        self.block: list[Reference] = []

    def fill(self, k: int) -> tuple[list[Reference], int, int]:
        """Sample ``t_k … t_k+BLOCK-1``: the references, ``k`` and the end index."""
        end = min(k + self.BLOCK, self.n)
        ref = sample_references(self.traj, np.arange(k, end) * self.dt, self.x_des.shape[1])
        x = self.x_des[k:end]
        x[:] = ref.x
        new = tuple.__new__
        self.block = [new(Reference, r) for r in zip(x, ref.xd, ref.xdd, strict=True)]
        return self.block, k, end


__all__ = [
    "MAX_SAMPLES",
    "MOTOR_SUBSTEP",
    "TORQUE_SUBSTEP",
    "Measurement",
    "PlantState",
    "default_substeps",
    "simulate",
]
