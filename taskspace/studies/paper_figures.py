"""Figures of the paper study (PNG, matplotlib Agg canvas), linear axes throughout.

For each l₂ (tag ``l2_<value>m``):

* ``fig5_desired_x1_<tag>.png``, ``fig6_desired_x2_<tag>.png``: the desired path (Figs. 5–6);
* ``fig7_det_j_<tag>.png``: det J along the path (eq. 13) and along the runs (Fig. 7);
* ``fig8_9_10_readings_<tag>.png``: ‖e‖ of the three controllers (columns: Figs. 8, 9,
  10) under every reading (rows), starting on the path;
* ``offset_<tag>.png``: the same from ``q₀ + offset``;
* ``stability_<tag>.png``: the frozen-pose rate σ_d along the path (> 0: unstable there);
* ``identification_<tag>.png`` (where identification ran): nominal J, eq. (10) J and
  online J for J⁻¹ and Jᵀ, and the online link-length estimates.

Titles carry the gains, the reading and whether the arm has link errors.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._files import save_figure
from ..trajectories import paper_two_link
from .paper_runs import CASE_BY_KEY, READING_BY_KEY

if TYPE_CHECKING:
    from .paper import PaperStudy

_MODEL_LABEL = {"nominal": "nominal J", "eq10": "J of eq. (10)", "online": "online J"}


def _tag(l2: float) -> str:
    return f"l2_{l2:g}m"


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> Path:
    return save_figure(fig, path, dpi=90)


def figure_names(study: PaperStudy, l2: float) -> list[str]:
    """File names of the figures written for ``l2`` (in the order of the report)."""
    tag = _tag(l2)
    names = [f"fig5_desired_x1_{tag}.png", f"fig6_desired_x2_{tag}.png", f"fig7_det_j_{tag}.png"]
    names.append(f"fig8_9_10_readings_{tag}.png")
    if study.settings["offset"]:
        names.append(f"offset_{tag}.png")
    if study.settings["stability_step"] > 0:
        names.append(f"stability_{tag}.png")
    if l2 in study.settings["fits"]:
        names.append(f"identification_{tag}.png")
    return names


def _key(l2: float, reading: str, case: str, model: str = "exact", offset: float = 0.0) -> str:
    start = "path" if offset == 0.0 else f"offset{offset:g}"
    return f"l2_{l2:g}m/{reading}/{case}/{model}/{start}"


def _path_figures(out: Path, study: PaperStudy, l2: float) -> list[Path]:
    s = study.settings
    traj = paper_two_link(1.0, l2, s["duration"])
    t = np.linspace(0.0, s["duration"] + s["hold"], 601)
    ref = traj.sample_many(t)
    files = []
    for k, num in ((0, 5), (1, 6)):
        fig = _figure(6.4, 3.0)
        ax = fig.subplots()
        ax.plot(t, ref.x[:, k])
        ax.set(xlabel="t [s]", ylabel=f"X{k + 1} desired [m]")
        ax.set_title(f"Fig. {num}: desired X{k + 1} (l2 = {l2:g} m, nominal arm)")
        ax.grid(True, alpha=0.3)
        files.append(_save(fig, out / f"fig{num}_desired_x{k + 1}_{_tag(l2)}.png"))
    fig = _figure(6.4, 3.2)
    ax = fig.subplots()
    ax.plot(t, traj.det_j(np.minimum(t, s["duration"])), label="desired path (eq. 13)")
    for case, style in (("set2_inverse", "--"), ("set2_transpose", ":")):
        key = _key(l2, "g_model", case)
        if key in study.results:
            r = study.results[key]
            ax.plot(r.t, r.det_j, style, label=f"run: {CASE_BY_KEY[case].label}, g(q), motor model")
    ax.set(xlabel="t [s]", ylabel="det J [m²]", title=f"Fig. 7: det J (l2 = {l2:g} m)")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    files.append(_save(fig, out / f"fig7_det_j_{_tag(l2)}.png"))
    return files


def _grid(out: Path, study: PaperStudy, l2: float, offset: float, name: str) -> Path:
    readings = study.settings["readings"]
    fig = _figure(11.0, 2.1 * len(readings) + 0.6)
    axes = np.atleast_2d(fig.subplots(len(readings), 3, sharex=True, squeeze=False))
    for i, reading in enumerate(readings):
        for j, case in enumerate(CASE_BY_KEY.values()):
            ax = axes[i, j]
            key = _key(l2, reading, case.key, "exact", offset)
            if key in study.results:
                r = study.results[key]
                ax.plot(r.t, r.error_norm, lw=1.0)
            ax.axhline(case.paper_peak, color="0.5", ls=":", lw=0.8)
            ax.grid(True, alpha=0.3)
            ax.set_ylim(bottom=0.0)
            if i == 0:
                ax.set_title(f"Fig. {case.figure}: {case.label}\n{case.gains}", fontsize=9)
            if j == 0:
                ax.set_ylabel(f"‖e‖ [m]\n{READING_BY_KEY[reading].label}", fontsize=8)
            if i == len(readings) - 1:
                ax.set_xlabel("t [s]")
    start = "start on the path" if offset == 0.0 else f"start q₀ + {offset:g} rad"
    fig.suptitle(
        f"Tracking error, l2 = {l2:g} m, no link errors, ideal camera, {start} "
        f"(dotted: the paper's peak)",
        fontsize=10,
    )
    return _save(fig, out / name)


def _stability(out: Path, study: PaperStudy, l2: float) -> Path:
    readings = study.settings["readings"]
    fig = _figure(9.0, 5.2)
    axes = np.ravel(fig.subplots(2, (len(readings) + 1) // 2, sharex=True, squeeze=False))
    for ax, reading in zip(axes, readings, strict=False):
        for case in CASE_BY_KEY.values():
            o = study.outputs.get(_key(l2, reading, case.key))
            if o is not None and o.stability is not None:
                ax.plot(o.stability.t, o.stability.sigma_d, ".-", ms=3, label=case.label)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_title(READING_BY_KEY[reading].label, fontsize=9)
        ax.set(xlabel="t [s]", ylabel="σ_d = ln max|z| / dt [s⁻¹]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(
        f"Frozen-pose stability of the sampled loop with motors, l2 = {l2:g} m, no link errors "
        "(> 0: a perturbation grows)",
        fontsize=10,
    )
    return _save(fig, out / f"stability_{_tag(l2)}.png")


def _identification(out: Path, study: PaperStudy, l2: float) -> Path:
    s = study.settings
    reading = s["identification_reading"]
    sc = s["link_scale"]
    fig = _figure(12.0, 3.6)
    axes = fig.subplots(1, 3)
    for ax, case in zip(axes[:2], ("set2_inverse", "set2_transpose"), strict=True):
        for model, label in _MODEL_LABEL.items():
            key = _key(l2, reading, case, model)
            if key in study.results:
                r = study.results[key]
                ax.plot(r.t, r.error_norm, lw=1.0, label=label)
        c = CASE_BY_KEY[case]
        ax.set(xlabel="t [s]", ylabel="‖e‖ [m]")
        ax.set_title(f"{c.label}, {c.gains}", fontsize=9)
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    o = study.outputs.get(_key(l2, reading, "set2_inverse", "online"))
    ax = axes[2]
    if o is not None and o.online is not None:
        t, lengths = o.online
        true = np.array([1.0 * sc[0], l2 * sc[1]])
        for k in range(2):
            ax.plot(t, 1e3 * (lengths[:, k] - true[k]), label=f"L{k + 1} estimate − true")
    ax.set(xlabel="t [s]", ylabel="[mm]", title="online estimator (J⁻¹ run)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(
        f"Identification, l2 = {l2:g} m: true links ×{sc[0]:g} and ×{sc[1]:g} the nominal, "
        f"camera σ = {1e3 * s['camera_noise']:g} mm, {READING_BY_KEY[reading].label}",
        fontsize=10,
    )
    return _save(fig, out / f"identification_{_tag(l2)}.png")


def write_figures(out_dir: str | Path, study: PaperStudy) -> list[Path]:
    """Write every figure of :func:`figure_names` for every l₂ of the study."""
    out = Path(out_dir)
    files: list[Path] = []
    for l2 in study.settings["l2_values"]:
        files += _path_figures(out, study, l2)
        files.append(_grid(out, study, l2, 0.0, f"fig8_9_10_readings_{_tag(l2)}.png"))
        if study.settings["offset"]:
            off = study.settings["offset"]
            files.append(_grid(out, study, l2, off, f"offset_{_tag(l2)}.png"))
        if study.settings["stability_step"] > 0:
            files.append(_stability(out, study, l2))
        if l2 in study.settings["fits"]:
            files.append(_identification(out, study, l2))
    return files


__all__ = ["figure_names", "write_figures"]
