"""The plant protocol: what :func:`~taskspace.simulate` needs from the arm that moves.

:class:`~taskspace.Plant` implements it; so does
:class:`~taskspace.plants.MuJoCoPlant`, and any object of your own can. The simulator
uses exactly these members:

* ``arm`` — the true :class:`~taskspace.Arm` (its forward kinematics and Jacobian give
  the logged ``x``, ``det J`` and manipulability), ``nq``, ``nv``;
* ``motors`` — ``None`` for a torque-driven plant (the controller's ``reset(plant)``
  reads it), ``motor_arrays`` — the stacked :class:`~taskspace.motor.MotorArrays` or
  ``None`` (voltage clipping and the logged torque ``N Km i − N² Bm q̇``),
  ``voltage_driven``, ``input_name`` (``"voltage"`` or ``"torque"``);
* ``state0(q0)`` → :class:`~taskspace.PlantState`, the initial state at rest;
* ``stepper(h, substeps, integrator)`` → a :class:`StepperProtocol` that advances one
  control period of ``substeps`` substeps of ``h`` [s] under a held input.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..arm import Arm
    from ..motor import DCMotor, MotorArrays
    from ..stepper import PlantState

PLANT_MEMBERS = (
    "arm",
    "nq",
    "nv",
    "motors",
    "motor_arrays",
    "voltage_driven",
    "input_name",
    "state0",
    "stepper",
)
"""Attributes :func:`~taskspace.simulate` reads from a plant."""


@runtime_checkable
class StepperProtocol(Protocol):
    """One control period of a plant's dynamics."""

    def set_state(self, state: PlantState) -> None:
        """Load ``state`` (q, v, motor current) as the current state."""

    def advance(self, u: np.ndarray) -> np.ndarray:
        """Integrate one control period under the held input ``u`` (already clipped).

        Returns the new physical state ``[q, v, i]`` as one array (a view is fine; the
        caller copies it before the next call). A diverged step returns NaN/Inf entries.
        """
        ...

    def physical_state(self) -> np.ndarray:
        """The current ``[q, v, i]`` (same layout as :meth:`advance` returns)."""
        ...


@runtime_checkable
class PlantProtocol(Protocol):
    """What :func:`~taskspace.simulate` accepts as ``plant`` (module docstring)."""

    arm: Arm
    nq: int
    nv: int
    motors: list[DCMotor] | None
    motor_arrays: MotorArrays | None

    @property
    def voltage_driven(self) -> bool:
        """True when the input is motor voltages [V], False for joint torques [N·m]."""
        ...

    @property
    def input_name(self) -> str:
        """``"voltage"`` or ``"torque"``."""
        ...

    def state0(self, q0: ArrayLike | None = None) -> PlantState:
        """Initial state: ``q0`` (default neutral), at rest, zero motor current."""
        ...

    def stepper(self, h: float, substeps: int, integrator: str = ...) -> StepperProtocol:
        """A stepper for ``substeps`` substeps of ``h`` [s] per control period."""
        ...


def missing_members(plant: object) -> list[str]:
    """The :data:`PLANT_MEMBERS` that ``plant`` lacks."""
    return [name for name in PLANT_MEMBERS if not hasattr(plant, name)]


__all__ = ["PLANT_MEMBERS", "PlantProtocol", "StepperProtocol", "missing_members"]
