"""Figures of a :class:`~taskspace.Result` (matplotlib imported only when called).

The figure is built with :class:`matplotlib.figure.Figure` directly, without pyplot, so it
works headless (Agg canvas) and shows inline in notebooks.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._files import save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .result import Result


def plot_result(result: Result, path: str | Path | None = None) -> Figure:
    """Task position vs desired, task-error norm, joint angles, drive signals, det J.

    Parameters
    ----------
    result :
        The run to plot.
    path :
        If given, the figure is saved there (format from the suffix).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 9), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 2, sharex=True)
    t = result.t
    ax = axes[0, 0]
    x, x_des = result.x, result.x_des
    angular = np.flatnonzero(np.asarray(result.meta.get("task_rows", []), dtype=int) >= 3)
    if angular.size == 3 and x.shape[1] >= 6:  # rotation vector: no ±π jumps on the plot
        x, x_des = x.copy(), x_des.copy()
        x[:, angular], x_des[:, angular] = (
            unwrap_rotation_vectors(x[:, angular]),
            (unwrap_rotation_vectors(x_des[:, angular])),
        )
    for k in range(x.shape[1]):  # labels as the CSV columns: x0, x1, …
        (line,) = ax.plot(t, x[:, k], label=f"x{k}")
        ax.plot(t, x_des[:, k], "--", color=line.get_color(), label=f"x{k} desired")
    ax.set_ylabel("task position" + (" (rotation vector unwrapped)" if angular.size else ""))
    ax.legend(fontsize="small")
    ax = axes[0, 1]
    ax.plot(t, result.error_norm)
    ax.set_ylabel("‖e‖ task error")
    ax = axes[1, 0]
    angles = result.angles()  # continuous joints as θ, not (cos θ, sin θ)
    ax.plot(t, angles, label=joint_labels(result, angles.shape[1]))
    ax.set_ylabel("joint angle [rad]" if result.q.shape == angles.shape else "joint angle θ [rad]")
    ax.legend(fontsize="small")
    ax = axes[1, 1]
    if np.isfinite(result.voltage).any():
        ax.plot(t, result.voltage)
        ax.set_ylabel("voltage [V]")
        ax2 = axes[2, 0]
        ax2.plot(t, result.current)
        ax2.set_ylabel("current [A]")
    else:
        ax.plot(t, result.torque)
        ax.set_ylabel("torque [N·m]")
        axes[2, 0].plot(t, result.v)
        axes[2, 0].set_ylabel("joint speed [rad/s]")
    ax = axes[2, 1]
    if np.isfinite(result.det_j).any():
        ax.plot(t, result.det_j)
        ax.set_ylabel("det J (eq. 13)")
    else:
        ax.plot(t, result.manipulability)
        ax.set_ylabel("manipulability")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    title = result.meta.get("arm", "")
    if title:
        fig.suptitle(f"{title}: max ‖e‖ = {result.max_error():.3g}, rms = {result.rms_error():.3g}")
    if path is not None:
        save_figure(fig, Path(path))
    return fig


def joint_labels(result: Result, nv: int) -> list[str]:
    """``"<joint name> [unit]"`` per degree of freedom (``meta["labels"]``), else ``q0 …``."""
    labels = result.meta.get("labels")
    labels = labels if isinstance(labels, dict) else {}
    names, units = labels.get("v"), labels.get("v_units")
    if isinstance(names, list) and isinstance(units, list) and len(names) == len(units) == nv:
        return [f"{n} [{u}]" for n, u in zip(names, units, strict=True)]
    return [f"q{k}" for k in range(nv)]


def unwrap_rotation_vectors(r: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) made continuous in time, for plotting.

    ``r = θ n`` and ``(θ − 2π k) n`` (integer k) are the same rotation; log₃ returns
    ``θ ≤ π``, so a rotation passing θ = π jumps to the opposite side. Each sample is
    replaced by the equivalent vector ``r + 2π k r/‖r‖`` closest to the previous one.
    """
    out = np.array(r, dtype=float)
    for i in range(1, len(out)):
        theta = float(np.linalg.norm(out[i]))
        if not (np.isfinite(theta) and np.isfinite(out[i - 1]).all()) or theta < 1e-9:
            continue
        n = out[i] / theta
        k = np.arange(-2, 3)[:, None]
        candidates = out[i] + 2.0 * np.pi * k * n
        out[i] = candidates[np.argmin(np.linalg.norm(candidates - out[i - 1], axis=1))]
    return out


__all__ = ["joint_labels", "plot_result", "unwrap_rotation_vectors"]
