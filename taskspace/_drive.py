"""The drive type, one word: ``output``, ``"torque"`` [N·m] or ``"voltage"`` [V].

A controller's :attr:`~taskspace.Controller.output` says what its ``step`` returns; a
plant's ``output`` says which of the two it takes (the output its controller must
produce): ``"voltage"`` when it has motors, ``"torque"`` for an ideal torque drive.
:func:`plant_output` reads it from any plant. The old plant spellings ``voltage_driven``
(a bool) and ``input_name`` (the same string) still work for one release: on a
:class:`~taskspace.Plant` or :class:`~taskspace.plants.MuJoCoPlant` they warn
(:class:`~taskspace.TaskspaceDeprecationWarning`) and name the replacement, and a plant
of your own that defines only one of them is read through it, with the same warning.
"""

from __future__ import annotations

from .errors import ParameterError, warn_renamed

OUTPUTS = ("torque", "voltage")
"""The drive types: joint torques [N·m] or motor terminal voltages [V]."""


def plant_output(plant: object) -> str:
    """``"torque"`` or ``"voltage"``: the command ``plant`` takes.

    Reads ``plant.output``; a plant that has only the deprecated ``input_name`` or
    ``voltage_driven`` is read through that (TaskspaceDeprecationWarning).

    Raises
    ------
    ParameterError
        The plant has none of them, or its value is neither ``"torque"`` nor ``"voltage"``.
    """
    name = type(plant).__name__
    if hasattr(plant, "output"):
        output = plant.output
    elif hasattr(plant, "input_name"):
        warn_renamed(f"{name}.input_name", f"{name}.output ('torque' or 'voltage')")
        output = plant.input_name
    elif hasattr(plant, "voltage_driven"):
        warn_renamed(f"{name}.voltage_driven", f"{name}.output ('torque' or 'voltage')")
        output = "voltage" if plant.voltage_driven else "torque"
    else:
        raise ParameterError(f"{name} has no output; give it output = 'torque' or 'voltage'")
    if output not in OUTPUTS:
        raise ParameterError(f"{name}.output must be 'torque' or 'voltage', got {output!r}")
    return str(output)


def has_output(plant: object) -> bool:
    """True if :func:`plant_output` can read ``plant`` (new or deprecated spelling)."""
    return any(hasattr(plant, n) for n in ("output", "input_name", "voltage_driven"))


class DeprecatedDriveNames:
    """``voltage_driven`` and ``input_name``, deprecated spellings of ``output``."""

    @property
    def output(self) -> str:
        """``"voltage"`` or ``"torque"``: the controller output this plant takes."""
        raise NotImplementedError

    @property
    def voltage_driven(self) -> bool:
        """Deprecated: ``output == "voltage"``."""
        name = type(self).__name__
        warn_renamed(f"{name}.voltage_driven", f"{name}.output == 'voltage'")
        return self.output == "voltage"

    @property
    def input_name(self) -> str:
        """Deprecated: :attr:`output`."""
        name = type(self).__name__
        warn_renamed(f"{name}.input_name", f"{name}.output")
        return self.output


__all__ = ["OUTPUTS", "DeprecatedDriveNames", "has_output", "plant_output"]
