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

from ._validation import as_vector, positive
from .controller_base import Controller, Measurement
from .errors import DimensionError, ParameterError, SimulationError, ViewerWarning
from .plant import Plant, PlantState, _check_integrator, _Stepper
from .result import Result
from .sensors import Sensors, as_sensors
from .trajectories import Trajectory, as_trajectory

MOTOR_SUBSTEP = 1e-4
"""Longest default physics substep [s] for voltage-driven plants (>= 10 kHz physics)."""
TORQUE_SUBSTEP = 5e-4
"""Longest default physics substep [s] for torque-driven plants."""
VIEWER_PERIOD = 1.0 / 30.0
"""Simulated time [s] between two viewer updates."""
_ABSURD = 1e16  # |state|² beyond this (|q|, |q̇|, |i| ~ 1e8) counts as diverged


def default_substeps(plant: Plant, dt: float) -> int:
    """Substeps per control period: ≥ 10 and ``h <= 0.1 ms`` with motors, ``h <= 0.5 ms`` without."""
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
    if not (callable(getattr(controller, "reset", None)) and callable(getattr(controller, "step", None))):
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
            f"{plant.input_name!r} commands ({'with' if plant.voltage_driven else 'without'} motors); "
            f"set controller.output in reset(plant) from plant.voltage_driven"
        )
    stepper = _Stepper(plant, dt / int(substeps), int(substeps), integrator)
    stepper.set_state(state0)
    log = _Log(plant, n_steps + 1)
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
        self.t = np.zeros(n)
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
            t=self.t[:n].copy(),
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
            x_measured=self.x_meas[:n].copy(),
            meta=meta,
        )


def _task_errors(arm: Any, x_des: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x_des ⊖ x`` row by row (vectorized for position rows)."""
    if not (np.asarray(arm.task_rows) >= 3).any():
        return x_des - x
    return np.array([arm.task_difference(a, b) for a, b in zip(x_des, x)]).reshape(x.shape)


def _jacobian_measures(arm: Any, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``det J`` (NaN unless square) and ``sqrt(det(J Jᵀ))`` at every sample."""
    n, m, nv = len(q), arm.task_dim, arm.nv
    if n == 0:
        return np.zeros(0), np.zeros(0)
    model, data = arm.model, arm.model.createData()
    rows, frame, lwa = np.asarray(arm.task_rows), arm.ee_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    Js = np.empty((n, m, nv))
    for k in range(n):
        if not np.isfinite(q[k]).all():
            Js[k] = np.nan
            continue
        Js[k] = pin.computeFrameJacobian(model, data, q[k], frame, lwa)[rows]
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

    def _command(self, u: Any, k: int, t: float) -> np.ndarray | None:
        """Validate the controller's output; None (and a recorded failure) if non-finite."""
        nv = self.plant.nv
        if type(u) is not np.ndarray or u.shape != (nv,) or u.dtype != np.float64:
            try:
                u = as_vector("command", u, nv)
            except DimensionError as err:
                raise DimensionError(
                    f"{type(self.controller).__name__}.step must return an ({nv},) array "
                    f"of {self.plant.input_name}s: {err}"
                ) from None
            except ValueError:
                u = np.full(nv, np.nan)
        if not math.isfinite(u.sum()):
            self.failure = (
                f"controller returned a non-finite {self.plant.input_name} command at "
                f"t = {t:.6g} s: {u}",
                t,
            )
            return None
        ma = self.plant.motor_arrays
        out = self.log.u[k]
        if ma is None:
            out[:] = u
        else:
            np.minimum(np.maximum(u, -ma.max_voltage), ma.max_voltage, out=out)
        return out

    def _show(self, t: float, k: int) -> None:
        log = self.log
        try:
            self.viewer.update(t, log.q[k].copy(), log.x[k].copy(), log.x_des[k].copy())
        except Exception as err:  # noqa: BLE001 - a viewer must never stop a run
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
        log, stepper, arm, sens = self.log, self.stepper, self.plant.arm, self.sensors
        ctrl_step, sample, dt = self.controller.step, self.traj.sample, self.dt
        task_position = arm.task_position
        ns = stepper.nout - stepper.nv  # q, v, i
        chunk = max(1, n_steps // 100)
        for k in range(n_steps + 1):
            t = k * dt
            log.t[k] = t
            qk, vk = log.q[k], log.v[k]
            qk[:] = stepper.q
            vk[:] = stepper.v
            if stepper.ni:
                log.i[k] = stepper.current
            xk = log.x[k]
            xk[:] = task_position(qk)
            if sens is None:
                meas = Measurement(t, qk, vk, xk)
                log.x_meas[k] = xk
            else:
                qm, vm = sens.measure_joints(qk, vk)
                xm = log.x_meas[k]
                xm[:] = sens.measure_task(t, xk)
                meas = Measurement(t, qm, vm, xm)
            ref = sample(t)
            log.x_des[k] = ref.x
            u = self._command(ctrl_step(meas, ref, dt), k, t)
            if self.viewer is not None and k % self.view_every == 0:
                self._show(t, k)
            if u is None:
                return k
            if k == n_steps:
                break
            stepper.advance(u)
            s = stepper.bufs[stepper.cur][:ns]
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


__all__ = ["Measurement", "PlantState", "default_substeps", "simulate"]
