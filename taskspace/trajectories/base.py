"""Base of the trajectories: :class:`Reference`, :class:`Trajectory`, :class:`Fixed`.

Also the min-jerk time scaling :func:`min_jerk_profile` shared by the shapes, and
:func:`as_trajectory` (a plain array is a :class:`Fixed` target).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike

from .._validation import positive, real
from ..errors import TrajectoryError
from .poses import task_vector


class Reference(NamedTuple):
    """Desired task position ``x``, velocity ``xd`` and acceleration ``xdd``.

    Each field is a ``(dim,)`` array from :meth:`Trajectory.sample`, or an
    ``(N, dim)`` array from :meth:`Trajectory.sample_many`. Units follow the task
    rows: [m], [m/s], [m/s²] for positions; [rad], [rad/s], [rad/s²] for angles.

    Orientation convention (the three angular rows of a ``"pose"`` task): ``x`` holds
    the rotation vector ``θ = log₃(R_d)`` of the desired world orientation ``R_d``
    (any θ with ``exp₃(θ) = R_d`` is equivalent), while ``xd`` and ``xdd`` hold the
    desired **world-frame angular velocity** ``ω_d`` [rad/s], ``[ω_d]× = Ṙ_d R_dᵀ``,
    and **angular acceleration** ``ω̇_d`` [rad/s²] — not ``dθ/dt``, which differs from
    ω as soon as the rotation axis moves or ``|θ|`` is large. This matches the frame
    Jacobian's angular rows (LOCAL_WORLD_ALIGNED: ``ω = J_ω q̇``) and the controller's
    error ``log₃(R_d Rᵀ)``. Every trajectory in this package follows it (orientation
    along SO(3) geodesics or splines, :mod:`taskspace.trajectories.so3`).
    """

    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray


def _time(t: float) -> float:
    return real("time t [s]", t, error=TrajectoryError)


def _times(ts: ArrayLike) -> np.ndarray:
    try:
        arr = np.asarray(ts, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise TrajectoryError(f"times ts must be numbers [s], got {ts!r:.80}") from err
    if not np.isfinite(arr).all():
        raise TrajectoryError("times ts passed to sample_many must all be finite [s]")
    return arr


def _positive(name: str, value: float, owner: str) -> float:
    return positive(f"{owner}: {name}", value, error=TrajectoryError)


class Trajectory(ABC):
    """A desired task-space motion ``t ↦ (x, ẋ, ẍ)``.

    Attributes
    ----------
    dim :
        Task dimension (number of task rows the reference has).
    duration :
        Time [s] from ``t = 0`` after which the reference stays constant, or ``None``
        if it moves forever (e.g. :class:`Circle`).
    """

    dim: int
    duration: float | None

    @abstractmethod
    def sample(self, t: float) -> Reference:
        """Return the reference at time ``t`` [s] as three ``(dim,)`` arrays."""

    def sample_many(self, ts: ArrayLike) -> Reference:
        """Return the reference at the times ``ts`` [s] as three ``(N, dim)`` arrays.

        The base implementation loops over :meth:`sample`; subclasses vectorise it.
        """
        arr = _times(ts)
        out = np.empty((3, arr.shape[0], self.dim))
        for k, t in enumerate(arr):
            out[:, k, :] = self.sample(float(t))
        return Reference(out[0], out[1], out[2])

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dim={self.dim}, duration={self.duration})"


# ---------------------------------------------------------------------------- min-jerk


@overload
def min_jerk_profile(t: float, duration: float) -> tuple[float, float, float]: ...
@overload
def min_jerk_profile(
    t: np.ndarray, duration: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
def min_jerk_profile(t: Any, duration: float) -> tuple[Any, Any, Any]:
    """Quintic min-jerk time scaling ``s(t)`` and its first two time derivatives.

    .. math::
        τ = \\mathrm{clip}(t/T, 0, 1),\\quad s = 10τ^3 - 15τ^4 + 6τ^5,\\quad
        \\dot s = 30τ^2(1-τ)^2/T,\\quad \\ddot s = 60τ(1-τ)(1-2τ)/T^2

    so ``s(0) = 0``, ``s(T) = 1`` and ``ṡ = s̈ = 0`` at both ends (and outside [0, T]).

    Parameters
    ----------
    t :
        Time [s], a float or an array.
    duration :
        Duration ``T`` [s] of the motion (> 0, not checked here).

    Returns
    -------
    s, sd, sdd :
        Progress [-], its rate [1/s] and its second derivative [1/s²].
    """
    T = duration
    tau: Any
    if isinstance(t, np.ndarray):
        tau = np.clip(t / T, 0.0, 1.0)
    else:
        tau = min(max(t / T, 0.0), 1.0)
    u = 1.0 - tau
    tau2 = tau * tau
    s = tau2 * tau * (10.0 + tau * (6.0 * tau - 15.0))
    sd = 30.0 * tau2 * u * u / T
    sdd = 60.0 * tau * u * (1.0 - 2.0 * tau) / (T * T)
    return s, sd, sdd


# ---------------------------------------------------------------------------- Fixed


class Fixed(Trajectory):
    """A constant target ``x`` (regulation): ``ẋ = ẍ = 0`` for all ``t``.

    Parameters
    ----------
    x :
        Target task position, shape ``(dim,)``, or a pose (``pin.SE3``,
        ``(position, rotation)``; :func:`~taskspace.trajectories.pose_vector`).
    """

    def __init__(self, x: Any) -> None:
        self.x = task_vector("Fixed target x", x).copy()  # own copy: the caller's stays writable
        self.x.setflags(write=False)
        self.dim = int(self.x.shape[0])
        self.duration = None
        self._zero = np.zeros(self.dim)
        self._zero.setflags(write=False)

    def sample(self, t: float) -> Reference:
        _time(t)
        return Reference(self.x, self._zero, self._zero)

    def sample_many(self, ts: ArrayLike) -> Reference:
        n = _times(ts).shape[0]
        zero = np.zeros((n, self.dim))
        return Reference(np.tile(self.x, (n, 1)), zero, zero.copy())

    def __repr__(self) -> str:
        return f"Fixed({self.x.tolist()})"


# ---------------------------------------------------------------------------- as_trajectory


def as_trajectory(obj: Any, dim: int | None = None) -> Trajectory:
    """Return ``obj`` as a :class:`Trajectory` of task dimension ``dim``.

    A :class:`Trajectory` is returned as is; a plain array (list, tuple, ndarray) or a
    pose (``pin.SE3``, ``(position, rotation matrix | quaternion (x, y, z, w))``, see
    :func:`~taskspace.trajectories.pose_vector`) is a fixed target, :class:`Fixed`
    (regulation, ``ẋ = ẍ = 0``).

    Raises
    ------
    TrajectoryError
        A trajectory whose ``dim`` differs from ``dim``.
    DimensionError
        An array of the wrong length (or not an array of numbers).
    NonFiniteError
        An array holding NaN or Inf.
    """
    if isinstance(obj, Trajectory):
        if dim is not None and obj.dim != dim:
            raise TrajectoryError(
                f"{obj!r} has dim {obj.dim} but the task has {dim} rows; build the trajectory "
                f"in the task's coordinates (arm.task_dim = {dim}, see arm.task_position(q))"
            )
        return obj
    if callable(obj):
        raise TrajectoryError(
            f"a bare callable ({obj!r:.60}) is not a trajectory; subclass "
            "taskspace.trajectories.Trajectory and implement sample(t) -> Reference"
        )
    x = task_vector("target (fixed trajectory)", obj, dim)
    return Fixed(x)


__all__ = ["Fixed", "Reference", "Trajectory", "as_trajectory", "min_jerk_profile"]
