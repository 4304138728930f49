"""A sweep run's summary row, from its :class:`~taskspace.Result` or its error.

:func:`finish_row` is shared by the one-run runner
(:func:`taskspace.studies.sweep_run.run_spec`) and the batched one
(:func:`taskspace.studies.sweep_batch.run_specs`), so both give the same row for a run.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import TaskspaceError
from ..result import Result

if TYPE_CHECKING:
    from .sweep_run import RunSpec

Row = dict[str, Any]
"""One summary row: JSON values (numbers, strings, lists, None) by field name."""

SUMMARY_KEYS = (
    "max_error",
    "rms_error",
    "final_error",
    "late_max_error",
    "saturation",
    "min_manipulability",
)
"""The row fields computed from the run's samples (``None`` for a failed run)."""


def new_row(spec: RunSpec) -> Row:
    """The row of a resolved spec before it runs: its fields, gains and scales unknown."""
    return {
        "run_id": spec.run_id,
        **spec.to_dict(),
        "kp": None,
        "ki": None,
        "kd": None,
        "length_scales": None,
    }


def finish_row(
    spec: RunSpec, row: Row, value: Result | TaskspaceError, t_start: float, shared: float = 0.0
) -> Row:
    """Fill ``row`` from the run's result, or from the error that stopped it.

    An error with a non-empty ``result`` (stopped mid-run: NaN/Inf, J⁻¹ at a
    singularity) is a diverged run summarised up to that point; any other error is a
    failed run. ``wall_time`` is the time since ``t_start`` [s] plus ``shared`` (this
    run's share of a batch's simulation time).
    """
    res: Result | None
    diverge_time, message = None, None
    if isinstance(value, TaskspaceError):
        res, when = getattr(value, "result", None), getattr(value, "time", None)
        if res is None or when is None or len(res) == 0:
            _failed(row, value)
            res = None
        else:
            diverge_time, message = float(when), f"{type(value).__name__}: {value}"
    else:
        res = value
    if res is not None:
        row.update(_summary(res, row.pop("_vmax")))
        peak = row["max_error"]
        verdict = res.verdict()
        status = verdict.status
        if peak is None or peak > spec.diverge_error:
            status = "diverged"
        row.update(
            status=status,
            diverged=diverge_time is not None or status == "diverged",
            diverge_time=diverge_time,
            message=message if message is not None else verdict.message,
        )
    wall = time.perf_counter() - t_start + shared
    simulated = 0.0 if res is None or len(res) == 0 else float(res.t[-1])
    row.update(wall_time=wall, sim_rate=simulated / wall if wall > 0 else None)
    return row


def _failed(row: Row, err: TaskspaceError) -> None:
    row.pop("_vmax", None)
    row.update(
        {k: None for k in SUMMARY_KEYS},
        samples=0,
        status="failed",
        diverged=None,
        diverge_time=None,
        message=f"{type(err).__name__}: {err}",
    )


def _summary(res: Result, vmax: np.ndarray | None) -> Row:
    err = res.error_norm if len(res) else np.zeros(0)
    finite = err[np.isfinite(err)]
    late = err[len(err) // 2 :]
    late = late[np.isfinite(late)]
    sat = None
    if vmax is not None and len(res):
        clipped = np.abs(res.voltage) >= vmax * (1.0 - 1e-12)
        sat = float(np.mean(clipped.any(axis=1)))
    manip = res.manipulability[np.isfinite(res.manipulability)]
    return {
        "max_error": _num(np.max(finite)) if finite.size else None,
        "rms_error": _num(math.sqrt(float(np.mean(finite**2)))) if finite.size else None,
        "final_error": _num(err[-1]) if err.size else None,
        "late_max_error": _num(np.max(late)) if late.size else None,
        "saturation": sat,
        "min_manipulability": _num(np.min(manip)) if manip.size else None,
        "samples": len(res),
    }


def _num(x: float | np.floating) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def jsonable(x: ArrayLike) -> float | list[float]:
    """A gain as JSON: a number, or a list of per-axis numbers."""
    arr = np.asarray(x, dtype=float)
    return float(arr) if arr.ndim == 0 else [float(v) for v in arr]


__all__ = ["SUMMARY_KEYS", "Row", "finish_row", "jsonable", "new_row"]
