"""Time series of one simulation run (:func:`~taskspace.simulate` returns it)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import DimensionError, ParameterError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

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
        Run description (dt, substeps, integrator, arm name, …), JSON-serializable.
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
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.t)
        for name in _ARRAYS:
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape[:1] != (n,):
                raise DimensionError(f"Result.{name} must have {n} rows (len(t)), got {arr.shape}")
            setattr(self, name, arr)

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
        kw: dict[str, Any] = {name: getattr(self, name)[:n] for name in _ARRAYS}
        return Result(**kw, meta=dict(self.meta))

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write every series and ``meta`` to a compressed ``.npz`` file."""
        path = Path(path)
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        np.savez_compressed(path, **arrays, meta=np.array(json.dumps(self.meta, default=str)))
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read a file written by :meth:`save`."""
        try:
            with np.load(Path(path), allow_pickle=False) as f:
                kw: dict[str, Any] = {name: f[name] for name in _ARRAYS}
                meta = json.loads(str(f["meta"])) if "meta" in f else {}
        except KeyError as err:
            raise ParameterError(f"{path} is not a taskspace Result file: missing {err}") from err
        return cls(**kw, meta=meta)

    def columns(self) -> dict[str, np.ndarray]:
        """Flat named columns (``q0``, ``x_des1``, …) as used by :meth:`to_csv`."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for name in _ARRAYS[1:]:
            arr = getattr(self, name)
            if arr.ndim == 1:
                cols[name] = arr
            else:
                for k in range(arr.shape[1]):
                    cols[f"{name}{k}"] = arr[:, k]
        return cols

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per sample with a header line (t, q0…, v0…, x0…, …)."""
        path = Path(path)
        cols = self.columns()
        data = np.column_stack(list(cols.values())) if len(self) else np.zeros((0, len(cols)))
        np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
        return path

    def plot(self, path: str | Path | None = None) -> Figure:
        """Plot task tracking, error, joints and drive signals (matplotlib, imported lazily).

        Returns the :class:`matplotlib.figure.Figure`; saves it to ``path`` if given.
        """
        from .plotting import plot_result

        return plot_result(self, path)


__all__ = ["Result"]
