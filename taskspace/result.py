"""Time series of one simulation run (:func:`~taskspace.simulate` returns it)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import result_files
from ._typing import JsonDict
from .errors import DimensionError, FileFormatError

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from .verdict import Verdict

_ARRAYS = (
    "t",
    "q",
    "v",
    "x",
    "x_des",
    "error",
    "torque",
    "voltage",
    "current",
    "det_j",
    "manipulability",
    "x_measured",
)
_OPTIONAL = ("limit_activity",)  # saved, and read when present (older files lack it)


@dataclass
class Result:
    """Samples at the control instants ``t_k = k dt``, k = 0 … K.

    Attributes
    ----------
    t :
        Time (K+1,) [s].
    q, v :
        True joint configuration (K+1, nq) and velocities (K+1, nv) [rad/s].
    x, x_des :
        True and desired task position (K+1, task_dim).
    error :
        Task error ``e = x_des ⊖ x`` (K+1, task_dim) of the true arm (eq. 16).
    torque :
        Joint torque (K+1, nv) [N·m]: the command of a torque-driven plant, or the motor
        torque ``N Km i - N² Bm q̇`` of a voltage-driven one.
    voltage :
        Applied (clipped) motor voltage held over ``[t_k, t_k+1)`` (K+1, nv) [V]; NaN for a
        torque-driven plant.
    current :
        Armature current (K+1, nv) [A]; NaN for a torque-driven plant.
    det_j :
        ``det J(q)`` of the true arm (eq. 13) when J is square, else NaN (K+1,).
    manipulability :
        ``sqrt(det(J Jᵀ))`` (K+1,).
    x_measured :
        Task position the controller saw (camera), NaN on dropouts (K+1, task_dim).
    meta :
        Run description (dt, substeps, integrator, arm name, URDF ``limits``,
        ``joint_layout``, where the run ``stopped``, the largest condition number of J
        ``max_condition``, …), JSON-serializable.
    limit_activity :
        Per control step and joint (K+1, nv), the bits of :mod:`taskspace.limits` the
        controller set: 1 torque clipped at ``effort``, 2 speed braked, 4 pushed away
        from a position limit (0: no limit acted; all 0 without controller limits).

    :attr:`status` is the verdict on the run (:mod:`taskspace.verdict`): ``"ok"`` only
    when it tracked within the documented tolerances.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    x: np.ndarray
    x_des: np.ndarray
    error: np.ndarray
    torque: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    det_j: np.ndarray
    manipulability: np.ndarray
    x_measured: np.ndarray
    meta: JsonDict = field(default_factory=dict)
    limit_activity: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.t)
        for name in _ARRAYS:
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape[:1] != (n,):
                raise DimensionError(f"Result.{name} must have {n} rows (len(t)), got {arr.shape}")
            setattr(self, name, arr)
        act = self.limit_activity
        nv = self.v.shape[1] if self.v.ndim == 2 else 0
        act = np.zeros((n, nv)) if act is None else np.asarray(act, dtype=float)
        if act.shape != (n, nv):
            raise DimensionError(
                f"Result.limit_activity must have shape ({n}, {nv}) (len(t), nv), got {act.shape}"
            )
        self.limit_activity = act

    @property
    def status(self) -> str:
        """The verdict: ``"ok"`` (tracked), ``"not converged"``, ``"diverged"``,
        ``"singular"``, ``"limit violated"``, ``"overspeed"`` or ``"saturated"``
        (definitions and tolerances in :mod:`taskspace.verdict`)."""
        return self.verdict().status

    def verdict(self) -> Verdict:
        """:class:`taskspace.verdict.Verdict`: the status, the numbers behind it and,
        for a failed run, the likely cause."""
        from .verdict import verdict

        return verdict(self)

    def angles(self) -> np.ndarray:
        """Joint angles (K+1, nv) [rad, m]: ``q`` with each continuous joint's
        ``(cos θ, sin θ)`` as ``θ`` (:mod:`taskspace.joints`); ``q`` itself when nq = nv."""
        from .verdict import angles_of

        return angles_of(self)

    def __len__(self) -> int:
        return len(self.t)

    def __repr__(self) -> str:
        if len(self) == 0:
            return "Result(empty)"
        return (
            f"Result({len(self)} samples, t = {self.t[0]:g}…{self.t[-1]:g} s, "
            f"max_error={self.max_error():.3g}, rms_error={self.rms_error():.3g})"
        )

    @property
    def error_norm(self) -> np.ndarray:
        """‖e(t_k)‖ (K+1,)."""
        return np.linalg.norm(self.error, axis=1)

    def max_error(self) -> float:
        """Peak task-error norm ``max_k ‖e(t_k)‖``."""
        return float(np.max(self.error_norm)) if len(self) else float("nan")

    def rms_error(self) -> float:
        """Root-mean-square task-error norm ``sqrt(mean_k ‖e(t_k)‖²)``."""
        if not len(self):
            return float("nan")
        return float(np.sqrt(np.mean(np.sum(self.error**2, axis=1))))

    def truncated(self, n: int) -> Result:
        """The first ``n`` samples."""
        kw: dict[str, np.ndarray] = {name: getattr(self, name)[:n] for name in _ARRAYS}
        assert self.limit_activity is not None
        return Result(**kw, meta=dict(self.meta), limit_activity=self.limit_activity[:n])

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write every series and ``meta`` to a compressed ``.npz`` file, atomically.

        The data goes to a temporary file in the same folder that replaces ``path`` only
        once complete (:mod:`taskspace.result_files`): an interrupted save or a full disk
        leaves the previous file intact. ``.npz`` is appended to a path without it.

        Raises
        ------
        OutputError
            If the file cannot be written (the message says why).
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        return result_files.write_npz(self, path, (*_ARRAYS, *_OPTIONAL))

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], *, max_bytes: int = result_files.MAX_BYTES
    ) -> Result:
        """Read a file written by :meth:`save`.

        Every header is checked before anything is allocated: the total the arrays need
        must stay under ``max_bytes`` [bytes] (default 2 GiB).

        Raises
        ------
        FileFormatError
            If ``path`` is missing, not a ``.npz`` (a CSV, a ``.npy``, text), damaged
            (truncated, bad zip, corrupt header, invalid JSON meta), holds pickled objects,
            or claims more memory than ``max_bytes``.
        """
        path = Path(path)
        kw, meta = result_files.load_arrays(path, _ARRAYS, max_bytes, optional=_OPTIONAL)
        try:
            return cls(**kw, meta=meta)
        except DimensionError as err:
            raise FileFormatError(f"{str(path)!r} is inconsistent: {err}") from err

    def columns(self) -> dict[str, np.ndarray]:
        """Flat labelled columns as used by :meth:`to_csv` and :meth:`to_pandas`.

        ``t [s]``, ``q.<coordinate> [rad]``, ``v.<joint> [rad/s]``, ``x.x [m]``, …,
        ``torque.<joint> [N m]``, ``voltage.<joint> [V]``, ``current.<joint> [A]``,
        ``det_j``, ``manipulability``; a Result without names in ``meta`` (made by hand)
        gets ``t``, ``q0``, ``q1``, …
        """
        return result_files.columns(self, _ARRAYS)

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per sample under a header of :meth:`columns` labels (atomic).

        Numbers are written with 17 significant digits, so they read back bit for bit.
        """
        return result_files.write_csv(self, Path(path), _ARRAYS)

    def to_pandas(self) -> pd.DataFrame:
        """A :class:`pandas.DataFrame` of :meth:`columns`, indexed by time.

        ``frame.attrs["meta"]`` holds a copy of :attr:`meta`. Needs pandas.
        """
        return result_files.to_pandas(self, _ARRAYS)

    def rerun(self, *, check: bool = True, **overrides: object) -> Result:
        """Simulate this run again from ``meta["run"]`` (:func:`taskspace.rerun`).

        With ``check`` (default) the new samples must equal the stored ones bit for bit;
        a difference (other library versions, a controller swapped mid-run with
        ``set_arm``) raises :class:`~taskspace.SimulationError` naming the first one.
        """
        from .errors import SimulationError
        from .provenance import rerun

        again: Result = rerun(self.meta, **overrides)
        if check:
            for name in _ARRAYS:
                a, b = getattr(self, name), getattr(again, name)
                if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True):
                    bad = _first_difference(a, b)
                    raise SimulationError(
                        f"the rerun differs from the stored run in {name!r}{bad}; stored with "
                        f"{self.meta.get('run', {}).get('versions')}"
                    )
        return again

    def plot(self, path: str | Path | None = None) -> Figure:
        """Plot task tracking, error, joints and drive signals (matplotlib, imported lazily).

        Returns the :class:`matplotlib.figure.Figure`; saves it to ``path`` if given.
        """
        from .plotting import plot_result

        return plot_result(self, path)


def _first_difference(a: np.ndarray, b: np.ndarray) -> str:
    if a.shape != b.shape:
        return f" (shape {a.shape} vs {b.shape})"
    rows = np.flatnonzero(
        ~np.all((a == b) | (np.isnan(a) & np.isnan(b)), axis=tuple(range(1, a.ndim)))
    )
    return f" first at sample {int(rows[0])}" if len(rows) else ""


__all__ = ["Result"]
