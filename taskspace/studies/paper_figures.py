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

from collections.abc import Callable, Iterable
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._files import save_figure
from ..trajectories import paper_two_link
from .paper_runs import CASE_BY_KEY, IDENTIFICATION_CASES, READING_BY_KEY

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .paper import PaperStudy

_MODEL_LABEL = {"nominal": "nominal J", "eq10": "J of eq. (10)", "online": "online J"}


def _tag(l2: float) -> str:
    return f"l2_{l2:g}m"


def _figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    return save_figure(fig, path, dpi=90)


def figure_names(study: PaperStudy, l2: float) -> list[str]:
    """File names of the figures written for ``l2`` (in the order of the report)."""
    return [job.name for job in _jobs(study, l2, set())]


def _key(l2: float, reading: str, case: str, model: str = "exact", offset: float = 0.0) -> str:
    start = "path" if offset == 0.0 else f"offset{offset:g}"
    return f"l2_{l2:g}m/{reading}/{case}/{model}/{start}"


def _desired(out: Path, study: PaperStudy, l2: float, k: int) -> Path:
    s = study.settings
    traj = paper_two_link(1.0, l2, s["duration"])
    t = np.linspace(0.0, s["duration"] + s["hold"], 601)
    num = 5 + k
    fig = _figure(6.4, 3.0)
    ax = fig.subplots()
    ax.plot(t, traj.sample_many(t).x[:, k])
    ax.set(xlabel="t [s]", ylabel=f"X{k + 1} desired [m]")
    ax.set_title(f"Fig. {num}: desired X{k + 1} (l2 = {l2:g} m, nominal arm)")
    ax.grid(True, alpha=0.3)
    return _save(fig, out / f"fig{num}_desired_x{k + 1}_{_tag(l2)}.png")


def _det_j(out: Path, study: PaperStudy, l2: float) -> Path:
    s = study.settings
    traj = paper_two_link(1.0, l2, s["duration"])
    t = np.linspace(0.0, s["duration"] + s["hold"], 601)
    fig = _figure(6.4, 3.2)
    ax = fig.subplots()
    ax.plot(t, traj.det_j(np.minimum(t, s["duration"])), label="desired path (eq. 13)")
    for key, case, style in _det_j_runs(l2):
        if key in study.results:
            r = study.results[key]
            ax.plot(r.t, r.det_j, style, label=f"run: {CASE_BY_KEY[case].label}, g(q), motor model")
    ax.set(xlabel="t [s]", ylabel="det J [m²]", title=f"Fig. 7: det J (l2 = {l2:g} m)")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, out / f"fig7_det_j_{_tag(l2)}.png")


def _det_j_runs(l2: float) -> list[tuple[str, str, str]]:
    """(run key, case, line style) of the runs drawn in Fig. 7."""
    cases = (("set2_inverse", "--"), ("set2_transpose", ":"))
    return [(_key(l2, "g_model", case), case, style) for case, style in cases]


def _grid(out: Path, study: PaperStudy, l2: float, offset: float) -> Path:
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
    name = "fig8_9_10_readings" if offset == 0.0 else "offset"
    return _save(fig, out / f"{name}_{_tag(l2)}.png")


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


class FigureJob(NamedTuple):
    """One figure of the study: its file name, the runs it draws, how to draw it."""

    name: str  #: file name, e.g. ``"fig7_det_j_l2_5m.png"``
    needs: frozenset[str]  #: :attr:`RunSpec.key` of every run of the study it reads
    draw: Callable[[Path, PaperStudy], Path]  #: ``(out_dir, study) → written file``


def figure_jobs(study: PaperStudy, run_keys: Iterable[str]) -> list[FigureJob]:
    """Every figure of :func:`figure_names` (all l₂, in order) with the runs it reads.

    ``run_keys`` are the keys of the study's runs; a figure may be drawn as soon as
    every run in its ``needs`` has finished (it reads no other run), so the figures
    can be drawn while the remaining runs execute.
    """
    keys = set(run_keys)
    return [job for l2 in study.settings["l2_values"] for job in _jobs(study, l2, keys)]


def _jobs(study: PaperStudy, l2: float, keys: set[str]) -> list[FigureJob]:
    s, tag = study.settings, _tag(l2)
    readings, cases = s["readings"], list(CASE_BY_KEY)
    grid = [_key(l2, r, c) for r in readings for c in cases]
    jobs = [
        FigureJob(f"fig5_desired_x1_{tag}.png", frozenset(), partial(_desired, l2=l2, k=0)),
        FigureJob(f"fig6_desired_x2_{tag}.png", frozenset(), partial(_desired, l2=l2, k=1)),
        FigureJob(
            f"fig7_det_j_{tag}.png",
            frozenset(k for k, _, _ in _det_j_runs(l2)) & keys,
            partial(_det_j, l2=l2),
        ),
        FigureJob(
            f"fig8_9_10_readings_{tag}.png",
            frozenset(grid) & keys,
            partial(_grid, l2=l2, offset=0.0),
        ),
    ]
    if s["offset"]:
        off = frozenset(_key(l2, r, c, "exact", s["offset"]) for r in readings for c in cases)
        jobs.append(
            FigureJob(f"offset_{tag}.png", off & keys, partial(_grid, l2=l2, offset=s["offset"]))
        )
    if s["stability_step"] > 0:
        jobs.append(
            FigureJob(f"stability_{tag}.png", frozenset(grid) & keys, partial(_stability, l2=l2))
        )
    if l2 in s["fits"]:
        reading = s["identification_reading"]
        ident = frozenset(
            _key(l2, reading, c, m) for c in IDENTIFICATION_CASES for m in _MODEL_LABEL
        )
        jobs.append(
            FigureJob(f"identification_{tag}.png", ident & keys, partial(_identification, l2=l2))
        )
    return jobs


def write_figures(out_dir: str | Path, study: PaperStudy) -> list[Path]:
    """Write every figure of :func:`figure_names` for every l₂ of the study."""
    out = Path(out_dir)
    return [job.draw(out, study) for job in figure_jobs(study, study.outputs)]


__all__ = ["FigureJob", "figure_jobs", "figure_names", "write_figures"]
