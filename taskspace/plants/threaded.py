"""A simulated robot behind a thread, to try a control loop of your own before a real robot.

:class:`SimulatedRobot` runs a plant (a :class:`~taskspace.Plant` or anything with the
plant protocol) in a background thread and talks to the loop like a robot driver:
``read()`` returns the newest :class:`~taskspace.Measurement`, ``write(u)`` sends the
command for the next control period (held constant, zero-order hold).

``lockstep=True`` (default): the robot advances one period only after each ``write``;
the loop sees ``t_k = k dt`` and the run is exactly the one :func:`~taskspace.simulate`
computes (same stepper, same clipping, same camera ``x``), whatever the thread timing.
``lockstep=False``: the robot advances on the wall clock every ``dt`` applying the last
command it got, like hardware; a slow loop then reads stale samples
(``Measurement.t`` and :meth:`SimulatedRobot.clock` show it; see
:class:`~taskspace.Watchdog`).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import positive
from ..controller_base import Measurement
from ..errors import ParameterError, SimulationError
from .base import PlantProtocol, missing_members

if TYPE_CHECKING:
    from ..arm import Arm

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class SimulatedRobot:
    """A plant stepped in a thread, read and commanded like a robot (module docstring).

    Parameters
    ----------
    plant :
        The simulated robot (plant protocol).
    dt :
        Control period [s].
    q0 :
        Initial configuration (at rest).
    substeps, integrator :
        As for :func:`~taskspace.simulate` (default substeps: the same rule).
    lockstep :
        Advance on each ``write`` (True) or on the wall clock (False).
    """

    def __init__(
        self,
        plant: PlantProtocol,
        dt: float,
        q0: ArrayLike | None = None,
        *,
        substeps: int | None = None,
        integrator: str = "semi-implicit",
        lockstep: bool = True,
    ) -> None:
        from ..stepper import default_substeps

        missing = missing_members(plant)
        if missing:
            raise ParameterError(f"plant lacks the plant protocol's {', '.join(missing)}")
        self.plant, self.dt, self.lockstep = plant, positive("dt", dt), bool(lockstep)
        n_sub = default_substeps(plant, self.dt) if substeps is None else int(substeps)
        self._stepper = plant.stepper(self.dt / n_sub, n_sub, integrator)
        self._stepper.set_state(plant.state0(q0))
        ma = plant.motor_arrays
        self._vmax = None if ma is None else ma.max_voltage
        self._x = _camera(plant.arm)
        self._cond = threading.Condition()
        self._k = 0  # index of the newest published sample
        self._read_k = -1
        self._command: np.ndarray | None = None
        self._u = np.zeros(plant.nv)
        self._failure: str | None = None
        self._stop = False
        self._thread: threading.Thread | None = None
        self._t0 = 0.0
        self._publish(self._stepper.physical_state())

    # ------------------------------------------------------------------ driver side
    def _publish(self, s: np.ndarray) -> None:
        nq, nv = self.plant.nq, self.plant.nv
        q, v = s[:nq].copy(), s[nq : nq + nv].copy()
        self._current = s[nq + nv :].copy()
        self._meas = Measurement(self._k * self.dt, q, v, self._x(q))

    def _run(self) -> None:
        stepper, cond = self._stepper, self._cond
        next_tick = time.perf_counter() + self.dt
        while True:
            with cond:
                if self.lockstep:
                    while self._command is None and not self._stop:
                        cond.wait()
                if self._stop:
                    return
                if self._command is not None:
                    self._u, self._command = self._command, None
                u = self._u
            if not self.lockstep:
                time.sleep(max(0.0, next_tick - time.perf_counter()))
                next_tick += self.dt
            s = stepper.advance(u)
            with cond:
                if not math.isfinite(float(s.dot(s))):
                    self._failure = (
                        f"the simulated robot diverged after t = {self._k * self.dt:g} s"
                    )
                    cond.notify_all()
                    return
                self._k += 1
                self._publish(s)
                cond.notify_all()

    def start(self) -> SimulatedRobot:
        """Start the robot's thread (also done by ``with robot:``)."""
        if self._thread is None:
            self._t0 = time.perf_counter()
            self._thread = threading.Thread(target=self._run, name="SimulatedRobot", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and wait for it."""
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def __enter__(self) -> SimulatedRobot:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # ------------------------------------------------------------------ loop side
    def read(self, timeout: float = 1.0) -> Measurement:
        """The newest measurement; in lock-step, wait for the one after the last ``write``.

        Raises
        ------
        SimulationError
            If the robot diverged or no new sample came within ``timeout`` [s].
        """
        with self._cond:
            if self.lockstep and not self._cond.wait_for(
                lambda: self._k > self._read_k or self._failure is not None, timeout
            ):
                raise SimulationError(f"no new sample from the simulated robot in {timeout:g} s")
            if self._failure is not None:
                raise SimulationError(self._failure, time=self._k * self.dt)
            self._read_k = self._k
            return self._meas

    def write(self, u: ArrayLike) -> None:
        """Send the command for the next period (voltages clipped to ``±max_voltage``)."""
        arr = np.array(u, dtype=float).reshape(-1)
        if arr.shape != (self.plant.nv,):
            raise ParameterError(f"write(u): u must have {self.plant.nv} entries, got {arr.shape}")
        if self._vmax is not None:
            arr = np.minimum(np.maximum(arr, -self._vmax), self._vmax)
        with self._cond:
            self._command = arr
            self._cond.notify_all()

    @property
    def current(self) -> np.ndarray:
        """Armature currents [A] of the newest sample (empty for a torque drive)."""
        with self._cond:
            return self._current.copy()

    def clock(self) -> float:
        """The robot's time [s]: of the newest sample in lock-step, wall time otherwise."""
        if self.lockstep:
            with self._cond:
                return self._k * self.dt
        return time.perf_counter() - self._t0


def _camera(arm: Arm) -> Callable[[np.ndarray], np.ndarray]:
    """``x(q)`` computed exactly as :func:`~taskspace.simulate` logs it (same bits)."""
    model, data, frame = arm.model, arm.model.createData(), arm.ee_id
    rows = np.asarray(arm.task_rows)
    if (np.diff(rows) == 1).all() and rows[-1] < 3:
        index = slice(int(rows[0]), int(rows[-1]) + 1)

        def position(q: np.ndarray) -> np.ndarray:
            pin.computeFrameJacobian(model, data, q, frame, _LWA)
            return pin.updateFramePlacement(model, data, frame).translation[index].copy()

        return position
    return lambda q: np.array(arm.task_position(q), dtype=float)


__all__ = ["SimulatedRobot"]
