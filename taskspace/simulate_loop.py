"""The closed loop of :func:`~taskspace.simulate` (:class:`_Run`) and its references.

One control period: log and measure the true state, the reference of ``t_k``
(:class:`_References`, sampled ahead in blocks), the controller's command, clipped to the
plant's rails, and the plant advanced under it; the state is checked once per period.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numpy as np

from ._bounds import sample_references
from ._drive import plant_output
from .controller_base import Controller, Measurement
from .errors import DimensionError, ViewerWarning
from .plants.base import PlantProtocol, StepperProtocol
from .sensors import Sensors
from .simulate_log import _Log, _TaskKinematics
from .trajectories import Reference, Trajectory
from .viewer_base import Viewer

if TYPE_CHECKING:
    from tqdm.auto import tqdm

VIEWER_PERIOD = 1.0 / 30.0
"""Simulated time [s] between two viewer updates."""
_ABSURD = 1e16  # |state|² beyond this (|q|, |q̇|, |i| ~ 1e8) counts as diverged


class _Run:
    """The control loop (kept apart so :func:`simulate` stays readable)."""

    def __init__(
        self,
        plant: PlantProtocol,
        controller: Controller,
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

    def _bar(self, total: int) -> tqdm | None:
        if not self.progress:
            return None
        from tqdm.auto import tqdm

        return tqdm(total=total, unit="step", desc="simulate")

    def _coerce(self, u: object, t: float) -> np.ndarray:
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

    def _loop(self, n_steps: int, bar: tqdm | None) -> int:
        """The periods ``k = 0 … n_steps``; the index of the last good sample.

        One function, 60-odd lines, so that everything a period touches stays a local
        (this loop is the library's hot path); the rare branches (sensors, a failure) are
        helpers.
        """
        log, stepper, sens, nv = self.log, self.stepper, self.sensors, self.plant.nv
        ctrl_step, dt, viewer = self.controller.step, self.dt, self.viewer
        view_every = self.view_every
        kin = log.kinematics
        task_position, shared = kin.measure, sens is None and self._share(kin)
        S, Q, V, U = log.state, log.q, log.v, log.u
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
                if shared:  # the controller takes J from this pass
                    kin.meas = meas
            else:
                sensed = self._sensed(sens, t, k, xk)
                if sensed is None:  # the encoders read NaN/Inf
                    return k - 1
                meas = sensed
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
                return self._diverged(u, uk, s, t, k)
            if bar is not None and (k + 1) % chunk == 0:
                bar.update(chunk)
        if bar is not None:
            bar.update(n_steps - bar.n)
        return n_steps

    def _share(self, kin: _TaskKinematics) -> bool:
        """Does the controller take its Jacobian from the loop's measurement pass?"""
        share = getattr(self.controller, "_share_measurement", None)
        return callable(share) and bool(share(kin, self.plant.arm))

    def _sensed(self, sens: Sensors, t: float, k: int, xk: np.ndarray) -> Measurement | None:
        """The sensors' reading of sample ``k`` (camera into ``x_measured``); ``None`` and
        :attr:`failure` set if the encoders read NaN/Inf."""
        qm, vm = sens.measure_joints(self.log.q[k], self.log.v[k])
        if not math.isfinite(qm.dot(qm) + vm.dot(vm)):
            self.failure = (
                f"the encoders gave a non-finite reading at t = {t:.6g} s: q = {qm}, v = {vm}",
                t,
            )
            return None
        xm = self.log.x_measured[k]
        xm[:] = sens.measure_task(t, xk)
        return Measurement(t, qm, vm, xm)

    def _diverged(self, u: object, uk: np.ndarray, s: np.ndarray, t: float, k: int) -> int:
        """The state after period ``k`` is NaN/Inf or absurd: the command's fault or not."""
        if not math.isfinite(uk.dot(uk)):
            return self._bad_command(u, t, k)
        self.failure = (
            f"the simulation diverged between t = {t:.6g} s and t = {t + self.dt:.6g} s "
            f"(state {'NaN/Inf' if not np.isfinite(s).all() else 'beyond 1e8'}); "
            f"try a smaller dt or more substeps, or check the controller gains",
            t + self.dt,
        )
        return k

    def _bad_command(self, u: object, t: float, k: int) -> int:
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


__all__ = ["VIEWER_PERIOD"]
