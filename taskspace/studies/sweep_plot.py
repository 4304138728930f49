"""Summary figure of a sweep (matplotlib imported only when called, no pyplot: headless)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._files import save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .sweep import SweepResult


def plot_sweep(
    result: SweepResult, path: str | Path | None = None, value: str = "max_error"
) -> Figure:
    """``value`` against the link-length error ε per mapping (and noise level).

    Left: median over seeds with the 10–90 % band, log scale (runs that diverged or
    failed excluded); right: share of runs that diverged or failed.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_err, ax_bad = fig.subplots(1, 2)
    agg = result.aggregate(("mapping", "noise", "link_error"), value)
    curves: dict[tuple[str, float], list[dict]] = {}
    for a in agg:
        curves.setdefault((str(a["mapping"]), a["noise"]), []).append(a)
    styles = ["-", "--", ":", "-."]
    noises = sorted({k[1] for k in curves})
    colors: dict[str, str] = {}
    for (mapping, noise), pts in sorted(curves.items()):
        pts.sort(key=lambda a: a["link_error"])
        eps = 100.0 * np.array([a["link_error"] for a in pts])
        med = np.array([a["median"] for a in pts])
        lo, hi = np.array([a["p10"] for a in pts]), np.array([a["p90"] for a in pts])
        bad = np.array([a["bad"] for a in pts])
        label = mapping if len(noises) == 1 else f"{mapping}, noise {noise:g} m"
        style = styles[noises.index(noise) % len(styles)]
        (line,) = ax_err.plot(eps, med, style, marker="o", color=colors.get(mapping), label=label)
        colors.setdefault(mapping, line.get_color())
        ax_err.fill_between(eps, lo, hi, color=line.get_color(), alpha=0.15)
        ax_bad.plot(eps, 100.0 * bad, style, marker="o", color=line.get_color(), label=label)
    medians = np.array([a["median"] for a in agg], dtype=float)
    if np.any(np.isfinite(medians) & (medians > 0)):
        ax_err.set_yscale("log")
    else:  # every run failed or diverged: nothing on a log axis, say so
        ax_err.text(0.5, 0.5, "no finished run to plot", ha="center", transform=ax_err.transAxes)
    ax_err.set_xlabel("link-length error ε [%] (std of L_true / L_nominal - 1)")
    ax_err.set_ylabel(f"{value.replace('_', ' ')} [m] (median, 10-90 %)")
    ax_err.set_title("Tracking error vs model error")
    ax_bad.set_xlabel("link-length error ε [%]")
    ax_bad.set_ylabel("runs diverged or failed [%]")
    ax_bad.set_ylim(-5, 105)
    ax_bad.set_title("Divergence")
    for ax in (ax_err, ax_bad):
        ax.grid(True, which="both", alpha=0.3)
        if curves:
            ax.legend(fontsize="small")
    n = len(result)
    fig.suptitle(f"Sweep of {n} runs: J⁻¹ / J⁺ / DLS / Jᵀ under link-length errors (eq. 18, 22)")
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


__all__ = ["plot_sweep"]
