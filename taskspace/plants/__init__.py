"""Plants: what :func:`~taskspace.simulate` can drive besides :class:`~taskspace.Plant`.

* :class:`PlantProtocol` — the members the simulator uses (:mod:`taskspace.plants.base`);
* :class:`MuJoCoPlant` — MuJoCo as the true arm (optional extra ``taskspace[mujoco]``;
  mujoco is imported only when one is built);
* :class:`SimulatedRobot` — a plant in a background thread, read and commanded like a
  robot driver, to test a control loop of your own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .base import PLANT_MEMBERS, PlantProtocol, StepperProtocol
from .threaded import SimulatedRobot

if TYPE_CHECKING:  # the real class for type checkers; at run time imported on first use
    from .mujoco import MuJoCoPlant


def __getattr__(name: str) -> object:
    if name == "MuJoCoPlant":  # imported on first use: mujoco is an optional extra
        from .mujoco import MuJoCoPlant

        return MuJoCoPlant
    raise AttributeError(f"module 'taskspace.plants' has no attribute {name!r}")


__all__ = ["PLANT_MEMBERS", "MuJoCoPlant", "PlantProtocol", "SimulatedRobot", "StepperProtocol"]
