"""Figures of a :class:`~taskspace.Result` (matplotlib imported only when called).

The figure is built with :class:`matplotlib.figure.Figure` directly, without pyplot, so it
works headless (Agg canvas) and shows inline in notebooks.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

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
    for k in range(result.x.shape[1]):
        (line,) = ax.plot(t, result.x[:, k], label=f"x{k + 1}")
        ax.plot(t, result.x_des[:, k], "--", color=line.get_color(), label=f"x{k + 1} desired")
    ax.set_ylabel("task position")
    ax.legend(fontsize="small")
    ax = axes[0, 1]
    ax.plot(t, result.error_norm)
    ax.set_ylabel("‖e‖ task error")
    ax = axes[1, 0]
    ax.plot(t, result.q, label=[f"q{k + 1}" for k in range(result.q.shape[1])])
    ax.set_ylabel("joint angle [rad]")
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
        fig.savefig(Path(path))
    return fig


__all__ = ["plot_result"]
