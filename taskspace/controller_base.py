"""The controller protocol that :func:`~taskspace.simulate` drives.

Every control period ``dt`` the simulator hands the controller a
:class:`Measurement` and the desired task-space :class:`~taskspace.trajectories.Reference`
and holds the returned command constant (zero-order hold) until the next period:

.. code-block:: text

    reset(plant)                        once, before the run
    u_k = step(meas_k, ref_k, dt)       at t_k = k dt, k = 0, 1, ...; u_k acts on [t_k, t_k+1)

``u_k`` is an ``(nv,)`` array of joint torques [N·m] when ``output == "torque"``
(plant without motors) or of motor terminal voltages [V] when ``output == "voltage"``
(plant with motors; the plant clips them to ``±max_voltage``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np


class Measurement(NamedTuple):
    """What the controller sees at one control instant.

    The arrays are read-only views into the simulation log: copy them before
    modifying them.
    """

    t: float
    """Time [s]."""
    q: np.ndarray
    """Joint configuration (nq,) from the joint encoders (exact unless sensors are configured)."""
    v: np.ndarray
    """Joint velocities (nv,) [rad/s] (exact, or encoder differences when configured)."""
    x: np.ndarray
    """End-effector task position (task_dim,) from the camera: exact forward kinematics of the
    true arm unless a camera is configured; NaN while no camera frame is available (dropout,
    latency at the start)."""


class Controller(ABC):
    """Base class of every controller :func:`~taskspace.simulate` can run.

    Attributes
    ----------
    output :
        ``"torque"`` (command in N·m) or ``"voltage"`` (command in V); set in
        :meth:`reset` to match ``plant.output`` (the command the plant takes).
    last_info :
        Optional (attribute or property) per-step diagnostics, e.g. ``'det_j'``,
        ``'manipulability'``, ``'saturated'``; the simulator does not require it.
    """

    output: str = "torque"

    @abstractmethod
    def reset(self, plant: Any) -> None:
        """Prepare for a run on ``plant`` (clear integrators, choose :attr:`output`).

        ``plant`` is a :class:`~taskspace.Plant` or any object with the plant protocol
        (:class:`~taskspace.plants.PlantProtocol`); ``plant.motors`` is ``None`` for an
        ideal torque-driven plant. A controller meant for loops of your own may accept
        ``reset(output=..., motors=...)`` without a plant, as
        :meth:`~taskspace.TaskSpaceController.reset` does.
        """

    @abstractmethod
    def step(self, meas: Measurement, ref: Any, dt: float) -> np.ndarray:
        """Return the command for the next control period.

        Parameters
        ----------
        meas :
            Sensor readings at this instant.
        ref :
            Desired task position, velocity and acceleration
            (:class:`~taskspace.trajectories.Reference` ``(x, xd, xdd)``).
        dt :
            Control period [s].

        Returns
        -------
        numpy.ndarray
            ``(nv,)`` joint torques [N·m] or motor voltages [V], per :attr:`output`.
        """


__all__ = ["Controller", "Measurement"]
