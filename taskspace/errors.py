"""Errors and warnings raised by taskspace.

Every error is a :class:`TaskspaceError`. Leaves also subclass the matching
built-in exception (as python-control does), so ``except ValueError`` keeps
working for callers that do not know about taskspace. Messages name the object,
what was expected, what was found, and how to fix it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .result import Result


class TaskspaceError(Exception):
    """Base class of every error raised by taskspace."""


class UrdfError(TaskspaceError, ValueError):
    """A URDF file or string cannot be loaded, or describes an invalid arm."""


class ExampleNotFoundError(TaskspaceError, LookupError):
    """The requested example-robot-data robot is not known."""


class FrameNotFoundError(TaskspaceError, LookupError):
    """A frame (link or joint) name is not in the model."""


class DimensionError(TaskspaceError, ValueError):
    """An array has the wrong shape or length."""


class NonFiniteError(TaskspaceError, ValueError):
    """An array holds NaN or Inf where finite numbers are required."""


class ParameterError(TaskspaceError, ValueError):
    """A physical or algorithmic parameter is out of its valid range."""


class MappingError(TaskspaceError, ValueError):
    """A task-to-joint mapping cannot be applied to this Jacobian (e.g. J⁻¹ of a rectangular J)."""


class SingularJacobianError(TaskspaceError, ArithmeticError):
    """The Jacobian is (numerically) singular where an inverse is required.

    Attributes
    ----------
    condition_number :
        2-norm condition number of the Jacobian when the error was raised.
    """

    def __init__(self, message: str, condition_number: float = float("inf")) -> None:
        super().__init__(message)
        self.condition_number = condition_number


class NumericalError(TaskspaceError, ArithmeticError):
    """Finite inputs gave a non-finite result (e.g. a singular mass matrix M(q))."""


class NumericalOverflowError(NumericalError, OverflowError):
    """Inputs so large that float64 overflows (beyond ±1.8e308) inside the computation."""


class TrajectoryError(TaskspaceError, ValueError):
    """A trajectory is ill-defined or does not match the task dimension."""


class SimulationError(TaskspaceError, RuntimeError):
    """A simulation diverged or failed.

    Attributes
    ----------
    time :
        Simulated time [s] at which the failure was detected.
    result :
        The :class:`~taskspace.Result` up to the last good sample, or ``None``.
    """

    def __init__(
        self, message: str, time: float = float("nan"), result: Result | None = None
    ) -> None:
        super().__init__(message)
        self.time = time
        self.result = result


class IdentificationError(TaskspaceError, ValueError):
    """Identification data cannot determine the requested parameters."""


class ViewerError(TaskspaceError, RuntimeError):
    """The meshcat viewer cannot be started or reached."""


class FileFormatError(ParameterError):
    """A file cannot be read as what it should be (truncated, corrupt, another format)."""


class OutputError(TaskspaceError, OSError):
    """An output file cannot be written (disk full, no permission, another run writing it).

    The previous file at that path, if any, is left as it was.
    """


class WatchdogError(TaskspaceError, RuntimeError):
    """A measurement handed to the controller is older than the watchdog allows."""


class TaskspaceWarning(UserWarning):
    """Base class of the warnings taskspace issues."""


class UrdfWarning(TaskspaceWarning):
    """A URDF loaded, but contains something odd (named in the message)."""


class SimulationWarning(TaskspaceWarning):
    """Something noteworthy happened during a simulation (saturation, sensor dropout, ...)."""


class LimitWarning(SimulationWarning):
    """A run met the arm's URDF joint limits: the message names the joints, the times and
    the amounts (beyond a position limit, over the speed limit or effort, or held at a
    limit by the controller)."""


class ControlWarning(TaskspaceWarning):
    """The controller runs, but cannot do all it is asked (e.g. more task rows than joints)."""


class ViewerWarning(TaskspaceWarning):
    """The viewer failed during a run; the simulation went on without it."""


class WatchdogWarning(TaskspaceWarning):
    """A stale measurement was replaced by the watchdog's safe command (hold or zero)."""


class IdentificationWarning(TaskspaceWarning):
    """An identification returned a result that needs care (e.g. not converged)."""


class TaskspaceDeprecationWarning(DeprecationWarning):
    """An old spelling was used; it still works for one more release (the message names
    the new one). The ``taskspace`` command shows these as one-line warnings."""


def warn_renamed(old: str, new: str, stacklevel: int = 3) -> None:
    """Warn that ``old`` is a deprecated spelling of ``new`` (kept for one release)."""
    import warnings

    warnings.warn(
        f"{old} is deprecated and will be removed in the next release; use {new}",
        TaskspaceDeprecationWarning,
        stacklevel=stacklevel,
    )


__all__ = [
    "ControlWarning",
    "DimensionError",
    "ExampleNotFoundError",
    "FileFormatError",
    "FrameNotFoundError",
    "IdentificationError",
    "IdentificationWarning",
    "LimitWarning",
    "MappingError",
    "NonFiniteError",
    "NumericalError",
    "NumericalOverflowError",
    "OutputError",
    "ParameterError",
    "SimulationError",
    "SimulationWarning",
    "SingularJacobianError",
    "TaskspaceDeprecationWarning",
    "TaskspaceError",
    "TaskspaceWarning",
    "TrajectoryError",
    "UrdfError",
    "UrdfWarning",
    "ViewerError",
    "ViewerWarning",
    "WatchdogError",
    "WatchdogWarning",
]
