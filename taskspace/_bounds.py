"""Bounded work for :func:`taskspace.simulate`, and the checks on what a trajectory returns.

``simulate`` preallocates its log: ``duration / dt + 1`` samples of q, v, i, x, x_d, the
command and more (about 0.4 kB per sample for a 7-joint arm, twice that while the result
is built). The sample count is checked against :data:`MAX_SAMPLES` before anything is
allocated, and the physics substeps per control period against :data:`MAX_SUBSTEPS`, so
``duration=1e9`` or ``dt=1e-300`` is a clear :class:`~taskspace.errors.ParameterError`,
not a 29 TiB allocation or numpy's "maximum allowed dimension exceeded".
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from .errors import ParameterError, TaskspaceError, TrajectoryError

if TYPE_CHECKING:
    from .plants.base import PlantProtocol
    from .trajectories import Reference, Trajectory

MAX_SAMPLES = 2_000_000
"""Default most samples one ``simulate`` call logs (``duration / dt + 1``): 33 min at 1 kHz,
about 1.6 GB for a 7-joint arm with motors. Pass ``simulate(..., max_samples=N)`` to
allow more."""
MAX_SUBSTEPS = 100_000
"""Most physics substeps per control period (``dt / h``)."""
_T = TypeVar("_T")


def allocate(make: Callable[[], _T], samples: int) -> _T:
    """``make()``, with a MemoryError turned into a ParameterError naming the run size."""
    try:
        return make()
    except MemoryError:
        raise ParameterError(
            f"the log of {samples:.4g} samples does not fit in memory; shorten the run, use "
            "a longer dt or a smaller max_samples"
        ) from None


def check_run_size(
    plant: PlantProtocol, n_steps: int, substeps: int, max_samples: int | None
) -> None:
    """Refuse a run whose log or substep count is unbounded (ParameterError)."""
    limit = MAX_SAMPLES if max_samples is None else max_samples
    if isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or limit < 2:
        raise ParameterError(f"max_samples must be an integer >= 2, got {limit!r}")
    samples = n_steps + 1
    if samples > limit:
        per_sample = 16 * (plant.nq + 3 * plant.nv + 3 * plant.arm.task_dim + 2)
        raise ParameterError(
            f"duration / dt = {n_steps:.4g} control periods: the log would hold "
            f"{samples:.4g} samples (about {samples * per_sample / 2**30:.3g} GiB), more than "
            f"max_samples = {limit} (default {MAX_SAMPLES}); shorten the run, use a "
            "longer dt, or pass max_samples= (--max-samples) to allow it"
        )
    if substeps > MAX_SUBSTEPS:
        raise ParameterError(
            f"{substeps:.4g} physics substeps per control period exceed {MAX_SUBSTEPS} "
            "(taskspace._bounds.MAX_SUBSTEPS): dt is far too long for the physics step; use "
            "a shorter dt or pass substeps="
        )


def sample_references(traj: Trajectory, times: np.ndarray, dim: int) -> Reference:
    """``traj.sample_many(times)``, checked: three finite (N, dim) arrays (TrajectoryError).

    A trajectory that raises a non-taskspace error, returns the wrong shape or NaN/Inf is
    blamed on the trajectory, with the time, instead of surfacing as a numpy broadcast
    error or as a NaN command blamed on the controller.
    """
    name = type(traj).__name__
    try:
        ref = traj.sample_many(times)
    except TaskspaceError:
        raise
    except (ValueError, TypeError, IndexError) as err:
        raise TrajectoryError(
            f"{name}.sample failed between t = {times[0]:.6g} and {times[-1]:.6g} s: "
            f"{type(err).__name__}: {err}; it must return (x, xd, xdd), each of shape ({dim},)"
        ) from err
    parts = []
    for label, value in zip(("x", "xd", "xdd"), ref, strict=True):
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (len(times), dim):
            raise TrajectoryError(
                f"{name} returned {label} of shape {arr.shape[1:] or arr.shape} per sample, "
                f"expected ({dim},) (the task dimension)"
            )
        if not np.isfinite(arr).all():
            k = int(np.argwhere(~np.isfinite(arr))[0, 0])
            raise TrajectoryError(
                f"{name} returned a non-finite {label} at t = {times[k]:.6g} s: {arr[k]}; "
                "the trajectory, not the controller, produced the NaN/Inf"
            )
        parts.append(arr)
    return type(ref)(*parts)
