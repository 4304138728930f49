"""Closed-loop simulation: a digital controller on a continuous-time plant.

The controller runs every control period ``dt`` and its command is held constant
(zero-order hold) while the plant is integrated in ``substeps`` finer substeps of
``h = dt / substeps`` (scheme in :mod:`taskspace.plant`). At each control instant
``t_k = k dt``:

1. the true state is logged and measured (encoders, camera: :class:`~taskspace.Sensors`);
2. the trajectory gives the reference ``(x_d, ẋ_d, ẍ_d)`` at ``t_k``;
3. ``u_k = controller.step(meas, ref, dt)`` (protocol in :mod:`taskspace.controller_base`);
   voltages are clipped to ``±max_voltage`` by the plant;
4. the plant is advanced to ``t_k+1`` under ``u_k``.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pinocchio as pin

from ._validation import positive
from .controller_base import Controller, Measurement
from .errors import DimensionError, ParameterError, SimulationError, ViewerWarning
from .plant import Plant, PlantState, _check_integrator, _Stepper
from .result import Result
from .sensors import Sensors, as_sensors
from .trajectories import Trajectory, as_trajectory

MOTOR_SUBSTEP = 1e-4
"""Longest default physics substep [s] for voltage-driven plants (>= 10 kHz physics)."""
TORQUE_SUBSTEP = 1e-3
"""Longest default physics substep [s] for torque-driven plants."""
VIEWER_PERIOD = 1.0 / 30.0
"""Simulated time [s] between two viewer updates."""
_ABSURD = 1e16  # |state|² beyond this (|q|, |q̇|, |i| ~ 1e8) counts as diverged


def default_substeps(plant: Plant, dt: float) -> int:
    """Substeps per control period: ≥ 10 and ``h <= 0.1 ms`` with motors, ``h <= 1 ms`` without."""
    if plant.voltage_driven:
        return max(10, math.ceil(dt / MOTOR_SUBSTEP - 1e-9))
    return max(1, math.ceil(dt / TORQUE_SUBSTEP - 1e-9))


def simulate(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory | Any,
    duration: float,
    dt: float = 1e-3,
    q0: Any = None,
    *,
    substeps: int | None = None,
    sensors: Sensors | None = None,
    viewer: Any = None,
    progress: bool = False,
    integrator: str = "semi-implicit",
) -> Result:
    """Simulate ``controller`` driving ``plant`` along ``trajectory``.

    Parameters
    ----------
    plant :
        The true arm and its drive (:class:`~taskspace.Plant`).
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
        Any object with ``update(t, q, x, x_des)``, called every :data:`VIEWER_PERIOD` of
        simulated time. Its exceptions are caught: one :class:`ViewerWarning`, then the run
        goes on without it.
    progress :
        Show a tqdm progress bar.
    integrator :
        ``"semi-implicit"`` (default) or ``"rk4"`` (see :mod:`taskspace.plant`).

    Returns
    -------
    Result
        Samples at ``t_k = k dt``, k = 0 … duration/dt.

    Raises
    ------
    SimulationError
        If the state becomes NaN/Inf or absurdly large, or the controller returns NaN/Inf;
        ``err.time`` is the time and ``err.result`` the :class:`Result` up to the last good
        sample.
    """
    if not isinstance(plant, Plant):
        raise ParameterError(f"plant must be a taskspace.Plant, got {type(plant).__name__}")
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
    _check_integrator(integrator)
    arm = plant.arm
    traj = as_trajectory(trajectory, arm.task_dim)
    sens = as_sensors(sensors)
    if sens is not None:
        sens.reset(dt)
    state0 = plant.state0(q0)
    controller.reset(plant)
    output = getattr(controller, "output", None)
    if output != plant.input_name:
        raise ParameterError(
            f"{type(controller).__name__}.output is {output!r} but the plant expects "
            f"{plant.input_name!r} commands (plant.voltage_driven = {plant.voltage_driven}); "
            f"set controller.output in reset(plant) from plant.voltage_driven"
        )
    stepper = _Stepper(plant, dt / int(substeps), int(substeps), integrator)
    stepper.set_state(state0)
    log = _Log(plant, n_steps + 1)
    log.sensors = sens is not None
    run = _Run(plant, controller, traj, dt, stepper, log, sens, viewer, progress)
    with np.errstate(over="ignore", invalid="ignore"):
        last = run.loop(n_steps)
    meta = {
        "dt": dt,
        "substeps": int(substeps),
        "integrator": integrator,
        "duration": duration,
        "arm": arm.name,
        "task_rows": [int(r) for r in arm.task_rows],
        "voltage_driven": plant.voltage_driven,
        "controller": repr(controller),
    }
    result = log.result(last + 1, meta)
    if run.failure is not None:
        message, time = run.failure
        raise SimulationError(message, time=time, result=result)
    return result


class _Log:
    """Preallocated per-sample arrays."""

    def __init__(self, plant: Plant, n: int) -> None:
        arm = plant.arm
        m, nv = arm.task_dim, plant.nv
        self.plant = plant
        self.sensors = False
        self.q = np.zeros((n, plant.nq))
        self.v = np.zeros((n, nv))
        self.i = np.full((n, nv), np.nan)
        self.x = np.zeros((n, m))
        self.x_des = np.zeros((n, m))
        self.x_meas = np.zeros((n, m))
        self.u = np.full((n, nv), np.nan)

    def result(self, n: int, meta: dict[str, Any]) -> Result:
        plant, arm = self.plant, self.plant.arm
        q, v, x, x_des = self.q[:n], self.v[:n], self.x[:n], self.x_des[:n]
        error = _task_errors(arm, x_des, x)
        det_j, manip = _jacobian_measures(arm, q)
        ma = plant.motor_arrays
        if ma is None:
            torque, voltage = self.u[:n].copy(), np.full((n, plant.nv), np.nan)
            current = voltage.copy()
        else:
            current, voltage = self.i[:n].copy(), self.u[:n].copy()
            torque = ma.torque_gain * current - ma.reflected_friction * v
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
            x_measured=self.x_meas[:n].copy() if self.sensors else x.copy(),
            meta=meta,
        )


def _task_errors(arm: Any, x_des: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x_des ⊖ x`` row by row (vectorized for position rows)."""
    if not (np.asarray(arm.task_rows) >= 3).any():
        return x_des - x
    return np.array([arm.task_difference(a, b) for a, b in zip(x_des, x, strict=True)]).reshape(
        x.shape
    )


def _jacobian_measures(arm: Any, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``det J`` (NaN unless square) and ``sqrt(det(J Jᵀ))`` at every sample."""
    n, m, nv = len(q), arm.task_dim, arm.nv
    if n == 0:
        return np.zeros(0), np.zeros(0)
    model, data = arm.model, arm.model.createData()
    rows, frame, lwa = np.asarray(arm.task_rows), arm.ee_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    index: Any = slice(int(rows[0]), int(rows[-1]) + 1) if (np.diff(rows) == 1).all() else rows
    jacobian = pin.computeFrameJacobian
    Js = np.full((n, m, nv), np.nan)
    finite = np.isfinite(q).all(axis=1)
    for k in np.flatnonzero(finite):
        Js[k] = jacobian(model, data, q[k], frame, lwa).reshape(6, nv)[index]
    det_j = np.linalg.det(Js) if m == nv else np.full(n, np.nan)
    gram = np.linalg.det(Js @ np.swapaxes(Js, 1, 2))
    return det_j, np.sqrt(np.maximum(gram, 0.0))


class _Run:
    """The control loop (kept apart so :func:`simulate` stays readable)."""

    def __init__(
        self,
        plant: Plant,
        controller: Any,
        traj: Trajectory,
        dt: float,
        stepper: _Stepper,
        log: _Log,
        sensors: Sensors | None,
        viewer: Any,
        progress: bool,
    ) -> None:
        self.plant, self.controller, self.traj, self.dt = plant, controller, traj, dt
        self.stepper, self.log, self.sensors, self.viewer = stepper, log, sensors, viewer
        self.progress = progress
        self.failure: tuple[str, float] | None = None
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
                f"{self.plant.input_name}s, got {type(u).__name__} at t = {t:.6g} s"
            ) from err
        if arr.shape != (nv,):
            raise DimensionError(
                f"{type(self.controller).__name__}.step must return an ({nv},) array of "
                f"{self.plant.input_name}s, got shape {arr.shape} at t = {t:.6g} s"
            )
        return arr

    def _show(self, t: float, k: int) -> None:
        log = self.log
        try:
            self.viewer.update(t, log.q[k].copy(), log.x[k].copy(), log.x_des[k].copy())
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
        ctrl_step, sample, dt = self.controller.step, self.traj.sample, self.dt
        task_position = _task_position_function(self.plant.arm)
        Q, V, I, X, XM, XD, U = log.q, log.v, log.i, log.x, log.x_meas, log.x_des, log.u
        ma = self.plant.motor_arrays
        clip = voltage_driven = ma is not None
        vmax = ma.max_voltage if ma is not None else np.zeros(nv)
        vmin = -vmax
        shape, ndarray, isfinite = (nv,), np.ndarray, math.isfinite
        minimum, maximum = np.minimum, np.maximum
        chunk = max(1, n_steps // 100)
        for k in range(n_steps + 1):
            t = k * dt
            qk, vk, xk = Q[k], V[k], X[k]
            q_now, v_now, i_now = stepper.physical_views()
            qk[:] = q_now
            vk[:] = v_now
            if voltage_driven:
                I[k] = i_now
            xk[:] = task_position(qk)
            if sens is None:
                meas = Measurement(t, qk, vk, xk)
            else:
                qm, vm = sens.measure_joints(qk, vk)
                xm = XM[k]
                xm[:] = sens.measure_task(t, xk)
                meas = Measurement(t, qm, vm, xm)
            ref = sample(t)
            XD[k] = ref.x
            u = ctrl_step(meas, ref, dt)
            if u.__class__ is not ndarray or u.shape != shape:
                u = self._coerce(u, t)
            uk = U[k]
            if clip:
                minimum(maximum(u, vmin, out=uk), vmax, out=uk)
            else:
                uk[:] = u
            if self.viewer is not None and k % self.view_every == 0:
                self._show(t, k)
            if not isfinite(uk.dot(uk)):
                self.failure = (
                    f"{type(self.controller).__name__} returned a non-finite "
                    f"{self.plant.input_name} command at t = {t:.6g} s: {np.asarray(u)}",
                    t,
                )
                return k
            if k == n_steps:
                break
            stepper.advance(uk)
            s = stepper.physical_state()
            if not s.dot(s) < _ABSURD:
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


def _task_position_function(arm: Any) -> Any:
    """A fast ``q -> x(q)`` for the loop (no validation: q comes from the integrator)."""
    model, data, frame = arm.model, arm.model.createData(), arm.ee_id
    fk, place = pin.forwardKinematics, pin.updateFramePlacement
    rows = np.asarray(arm.task_rows)
    if (rows < 3).all():
        index: Any = slice(int(rows[0]), int(rows[-1]) + 1) if (np.diff(rows) == 1).all() else rows

        def position(q: np.ndarray) -> np.ndarray:
            fk(model, data, q)
            return place(model, data, frame).translation[index]

        return position
    return arm.task_position


__all__ = ["Measurement", "PlantState", "default_substeps", "simulate"]
