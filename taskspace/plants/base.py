"""The plant protocol: what :func:`~taskspace.simulate` needs from the arm that moves.

:class:`~taskspace.Plant` implements it; so does
:class:`~taskspace.plants.MuJoCoPlant`, and any object of your own can. The simulator
uses exactly these members:

* ``arm`` — the true :class:`~taskspace.Arm` (its forward kinematics and Jacobian give
  the logged ``x``, ``det J`` and manipulability), ``nq``, ``nv``;
* ``motors`` — ``None`` for a torque-driven plant (the controller's ``reset(plant)``
  reads it), ``motor_arrays`` — the stacked :class:`~taskspace.motor.MotorArrays` or
  ``None`` (voltage clipping and the logged torque ``N Km i − N² Bm q̇``),
  ``output`` (``"voltage"`` or ``"torque"``: the controller output the plant takes; a
  plant with the deprecated ``voltage_driven`` or ``input_name`` instead still works for
  one release, with a :class:`~taskspace.TaskspaceDeprecationWarning`);
* ``state0(q0)`` → :class:`~taskspace.PlantState`, the initial state at rest;
* ``stepper(h, substeps, integrator)`` → a :class:`StepperProtocol` that advances one
  control period of ``substeps`` substeps of ``h`` [s] under a held input.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from .._drive import has_output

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
    "output",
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
    def output(self) -> str:
        """``"voltage"`` (motor voltages [V]) or ``"torque"`` (joint torques [N·m])."""
        ...

    def state0(self, q0: ArrayLike | None = None) -> PlantState:
        """Initial state: ``q0`` (default neutral), at rest, zero motor current."""
        ...

    def stepper(self, h: float, substeps: int, integrator: str = ...) -> StepperProtocol:
        """A stepper for ``substeps`` substeps of ``h`` [s] per control period."""
        ...


def missing_members(plant: object) -> list[str]:
    """The :data:`PLANT_MEMBERS` that ``plant`` lacks (``output`` may still be spelled
    ``voltage_driven`` or ``input_name``, deprecated)."""
    return [
        name
        for name in PLANT_MEMBERS
        if not (has_output(plant) if name == "output" else hasattr(plant, name))
    ]


__all__ = ["PLANT_MEMBERS", "PlantProtocol", "StepperProtocol", "missing_members"]
