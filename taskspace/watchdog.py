"""A watchdog between the measurements and any controller: stale data → a safe command.

On a real robot a measurement can arrive late (a busy bus, a dropped packet) or not at
all (the driver re-sends the last sample). A controller that acts on old data acts on
a robot that is no longer there. :class:`Watchdog` wraps any
:class:`~taskspace.Controller` and checks every :class:`~taskspace.Measurement` before
the controller sees it. With ``now`` from ``clock`` (or, without a clock, the time of
the first measurement plus the sum of the control periods since), the measurement's
age is

.. math::

    a_k = \\mathrm{now}_k - t_{meas,k}

and it is *stale* when ``a_k > max_age`` or when its time did not advance since the
last step (a repeated sample). A stale step does not reach the controller (its PID
integral is frozen); the watchdog returns the safe command instead: ``"hold"`` the last
good command, or ``"zero"``. The first stale step of an episode issues a
:class:`~taskspace.WatchdogWarning`; after ``trip_after`` consecutive stale steps the
watchdog trips and raises :class:`~taskspace.WatchdogError` (every step, until
:meth:`Watchdog.reset`); the error's ``command`` is the safe command to apply.
A non-finite time, a time that goes backwards or lies in the future by more than
``max_age`` (two clocks that disagree) raises :class:`~taskspace.WatchdogError` at once.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from .controller_base import Controller, Measurement
from .errors import ParameterError, WatchdogError, WatchdogWarning

if TYPE_CHECKING:
    from .plants.base import PlantProtocol
    from .trajectories import Reference

ACTIONS = ("hold", "zero")
"""Safe commands a :class:`Watchdog` can give on a stale measurement."""


class Watchdog(Controller):
    """Check each measurement's age before ``controller`` sees it (module docstring).

    Parameters
    ----------
    controller :
        The wrapped :class:`~taskspace.Controller` (any object with ``reset`` / ``step``).
    max_age :
        Oldest acceptable measurement [s], e.g. ``2 * dt``.
    clock :
        ``now()`` in the same time base as ``Measurement.t`` [s] (e.g. ``time.monotonic``
        when the driver stamps samples with it); ``None``: the first measurement's time
        plus the sum of the ``dt`` passed to :meth:`step` (a lock-step or simulated loop).
    action :
        ``"hold"`` (last good command) or ``"zero"`` on a stale step.
    trip_after :
        Consecutive stale steps after which every step raises
        :class:`~taskspace.WatchdogError` (``>= 1``).

    Attributes
    ----------
    stale_steps :
        Stale steps since :meth:`reset`.
    last_age :
        Age [s] of the last measurement.
    tripped :
        True once ``trip_after`` consecutive stale steps were seen.
    """

    def __init__(
        self,
        controller: Controller,
        max_age: float,
        *,
        clock: Callable[[], float] | None = None,
        action: str = "hold",
        trip_after: int = 50,
    ) -> None:
        if not (callable(getattr(controller, "reset", None)) and callable(controller.step)):
            raise ParameterError(
                f"Watchdog needs a controller with reset() and step(), got {controller!r:.80}"
            )
        if not (isinstance(max_age, (int, float)) and math.isfinite(max_age) and max_age > 0):
            raise ParameterError(f"max_age must be a positive number of seconds, got {max_age!r}")
        if action not in ACTIONS:
            raise ParameterError(f"action must be one of {ACTIONS}, got {action!r}")
        if isinstance(trip_after, bool) or not isinstance(trip_after, int) or trip_after < 1:
            raise ParameterError(f"trip_after must be an integer >= 1, got {trip_after!r}")
        if clock is not None and not callable(clock):
            raise ParameterError(f"clock must be a callable returning seconds, got {clock!r}")
        self.controller, self.max_age, self.clock = controller, float(max_age), clock
        self.action, self.trip_after = action, trip_after
        self.reset_state()

    def __repr__(self) -> str:
        return (
            f"Watchdog({self.controller!r}, max_age={self.max_age:g}, action={self.action!r}, "
            f"trip_after={self.trip_after})"
        )

    @property
    def output(self) -> str:  # type: ignore[override]
        """The wrapped controller's ``output``."""
        return str(getattr(self.controller, "output", "torque"))

    @property
    def last_info(self) -> dict[str, object]:
        """The controller's ``last_info`` plus ``stale`` and ``age`` of the last step."""
        info = dict(getattr(self.controller, "last_info", {}) or {})
        info.update(stale=self._stale_run > 0, age=self.last_age)
        return info

    def reset_state(self) -> None:
        """Forget the last command, the clock and the stale counts (keep the settings)."""
        self.stale_steps = 0
        self.last_age = math.nan
        self.tripped = False
        self._stale_run = 0
        self._last_t: float | None = None
        self._now: float | None = None
        self._u: np.ndarray | None = None

    def reset(self, plant: PlantProtocol | None = None, **kwargs: Any) -> None:
        """``controller.reset(plant, **kwargs)`` and :meth:`reset_state` (``kwargs``, e.g.
        ``output=`` / ``motors=``, go to the wrapped controller's ``reset`` as they are)."""
        if plant is None:
            self.controller.reset(**kwargs)
        else:
            self.controller.reset(plant, **kwargs)
        self.reset_state()

    def _age(self, t: float, dt: float) -> float:
        if self.clock is not None:
            return float(self.clock()) - t
        self._now = t if self._now is None else self._now + dt
        return self._now - t

    def step(self, meas: Measurement, ref: Reference, dt: float) -> np.ndarray:
        """The controller's command, or the safe command on a stale measurement."""
        t = meas.t
        if isinstance(t, bool) or not isinstance(t, (int, float, np.floating, np.integer)):
            raise WatchdogError(f"Measurement.t must be a number of seconds, got {t!r:.60}")
        t = float(t)
        if not math.isfinite(t):
            raise WatchdogError(f"Measurement.t must be finite, got {t}")
        last = self._last_t
        if last is not None and t < last:
            raise WatchdogError(
                f"Measurement.t went backwards: {t:.9g} s after {last:.9g} s; the driver "
                f"reordered samples or its clock jumped"
            )
        age = self.last_age = self._age(t, dt)
        if age < -self.max_age:
            raise WatchdogError(
                f"Measurement.t = {t:.9g} s lies {-age:.3g} s in the future of the watchdog's "
                f"clock; stamp measurements with the same clock as Watchdog(clock=...)"
            )
        if self.tripped:
            raise self._trip_error(t, age)
        if age > self.max_age or (last is not None and t == last):
            return self._stale(t, age)
        self._stale_run = 0
        self._last_t = t
        u = self.controller.step(meas, ref, dt)
        self._u = np.array(u, dtype=float)
        return u

    def _safe(self) -> np.ndarray:
        nv = int(getattr(getattr(self.controller, "arm", None), "nv", 0))
        if self._u is None:
            return np.zeros(nv) if nv else np.zeros(0)
        return self._u.copy() if self.action == "hold" else np.zeros_like(self._u)

    def _stale(self, t: float, age: float) -> np.ndarray:
        self.stale_steps += 1
        self._stale_run += 1
        if self._stale_run >= self.trip_after:
            self.tripped = True
            raise self._trip_error(t, age)
        if self._stale_run == 1:
            warnings.warn(
                f"stale measurement (t = {t:.6g} s, age {age * 1e3:.3g} ms > max_age "
                f"{self.max_age * 1e3:.3g} ms, or repeated): command {self.action}",
                WatchdogWarning,
                stacklevel=3,
            )
        return self._safe()

    def _trip_error(self, t: float, age: float) -> WatchdogError:
        err = WatchdogError(
            f"watchdog tripped: {self._stale_run} consecutive stale measurements (last "
            f"t = {t:.6g} s, age {age * 1e3:.3g} ms, max_age {self.max_age * 1e3:.3g} ms); "
            f"apply err.command ({self.action}) and stop, or reset() the watchdog"
        )
        err.command = self._safe()  # type: ignore[attr-defined]
        return err


__all__ = ["ACTIONS", "Watchdog"]
