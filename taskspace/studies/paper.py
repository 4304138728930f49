"""The paper's two-link study (section 6) as one library call: runs, Figs. 5–10, a table.

:func:`run_paper_study` simulates, for each reading of the second link length
(the text says ``l2 = 5 m``, which may be a typo for 0.5 m; both are run):

* the two-link arm of Fig. 1 (``m1 = 2 kg, m2 = 1 kg, l1 = 1 m``, :meth:`Arm.two_link`),
  each joint driven by a PMDC motor (:meth:`DCMotor.paper_default`, voltage input);
* the desired path :func:`~taskspace.trajectories.paper_two_link` (det J never zero and
  lowest at the start, Fig. 7), the arm starting at rest on the path;
* the control system of Fig. 4: task PID → J⁻¹ or Jᵀ → + g(q), with the paper's gains as
  printed — set 1 (KP 1000, KI 4000, KD 100) and set 2 (KP 2000, KI 10000, KD 100) with
  J⁻¹ (Figs. 8, 9), then set 2 with Jᵀ (Fig. 10).

Nothing is tuned to match the paper's numbers. The paper states no units for its gains,
no motor data and no figure data; our reading of the gains' units is that of
:mod:`taskspace.controller` (N·m/rad through J⁻¹, N/m with Jᵀ). Runs that diverge or
saturate the motors, and J⁻¹ runs stopped by a singular J
(:class:`~taskspace.SingularJacobianError`), are kept and marked in the table's
``status`` column.

Outputs (all under ``out_dir``), for each ``l2`` with tag ``l2_<value>m``:
``fig5_desired_x1_<tag>.png``, ``fig6_desired_x2_<tag>.png``, ``fig7_det_j_<tag>.png``,
``fig8_error_set1_inverse_<tag>.png``, ``fig9_error_set2_inverse_<tag>.png``,
``fig10_inverse_vs_transpose_<tag>.png``; and ``paper_table.md``, ``paper_table.csv``.
"""

from __future__ import annotations

import csv
import math
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .._files import atomic_write, save_figure, write_text
from ..arm import Arm
from ..controller import TaskSpaceController
from ..errors import ParameterError, SimulationError, SimulationWarning, SingularJacobianError
from ..motor import DCMotor
from ..pid import PID
from ..plant import Plant
from ..result import Result
from ..simulate import simulate
from ..trajectories import PaperTwoLink, paper_two_link
from ._progress import progress_reporter


class PaperCase(NamedTuple):
    """One controller of section 6: gains as printed in the paper and a mapping."""

    key: str  #: short identifier, e.g. ``"set2_transpose"``
    label: str  #: human label, e.g. ``"set 2, Jᵀ (Fig. 10)"``
    kp: float  #: K_P as printed (unitless in the paper)
    ki: float  #: K_I as printed
    kd: float  #: K_D as printed
    mapping: str  #: ``"inverse"`` (Fig. 2) or ``"transpose"`` (Fig. 3)
    paper_peak: float  #: peak tracking error the paper reports [m]


PAPER_CASES: tuple[PaperCase, ...] = (
    PaperCase("set1_inverse", "set 1, J⁻¹ (Fig. 8)", 1000.0, 4000.0, 100.0, "inverse", 0.7),
    PaperCase("set2_inverse", "set 2, J⁻¹ (Fig. 9)", 2000.0, 10000.0, 100.0, "inverse", 0.01),
    PaperCase("set2_transpose", "set 2, Jᵀ (Fig. 10)", 2000.0, 10000.0, 100.0, "transpose", 0.002),
)
"""The three runs of section 6, with the peak errors the text quotes (≈ 0.7, 0.01, 0.002 m)."""

TABLE_COLUMNS: tuple[str, ...] = (
    "l2_m",
    "case",
    "mapping",
    "kp",
    "ki",
    "kd",
    "peak_error_m",
    "time_of_peak_s",
    "rms_error_m",
    "final_error_m",
    "paper_peak_m",
    "peak_voltage_v",
    "saturated_pct",
    "status",
)
"""Columns of :attr:`PaperStudy.rows` and of ``paper_table.csv``."""


class PaperRow(NamedTuple):
    """One line of the study's table (units in the field names)."""

    l2_m: float  #: second link length [m]
    case: str  #: :attr:`PaperCase.key`
    mapping: str  #: ``"inverse"`` or ``"transpose"``
    kp: float
    ki: float
    kd: float
    peak_error_m: float  #: max_k ‖e(t_k)‖ [m] (over the samples simulated)
    time_of_peak_s: float  #: time of that peak [s]
    rms_error_m: float  #: sqrt(mean ‖e‖²) [m]
    final_error_m: float  #: ‖e‖ at the last sample [m]
    paper_peak_m: float  #: what the paper reports [m]
    peak_voltage_v: float  #: max |motor voltage| applied [V]
    saturated_pct: float  #: share of control periods with a voltage at the rail [%]
    status: str  #: ``"ok"``, ``"saturated"``, ``"diverged at t = … s"``, ``"singular J at …"``


class PaperStudy(NamedTuple):
    """What :func:`run_paper_study` returns."""

    rows: list[PaperRow]  #: one per (l2, case)
    results: dict[tuple[float, str], Result]  #: (l2, case key) → time series
    files: list[Path]  #: every file written (figures, tables, optional .npz)
    comparisons: list[dict[str, float]]  #: per l2: Jᵀ vs J⁻¹ and set 2 vs set 1 (see table)

    def to_markdown(self) -> str:
        """The table (and the comparison lines) as Markdown."""
        return _markdown(self.rows, self.comparisons)


def run_paper_study(
    out_dir: str | Path,
    l2_values: Sequence[float] = (5.0, 0.5),
    duration: float = 5.0,
    *,
    hold: float = 1.0,
    dt: float = 1e-3,
    l1: float = 1.0,
    m1: float = 2.0,
    m2: float = 1.0,
    motor: DCMotor | None = None,
    cases: Sequence[PaperCase] = PAPER_CASES,
    figures: bool = True,
    save_results: bool = False,
    progress: bool | Callable[[str], None] = False,
) -> PaperStudy:
    """Run the paper's section-6 study and write Figs. 5–10 and the table under ``out_dir``.

    Parameters
    ----------
    out_dir :
        Folder for the outputs (created if missing). Nothing is written elsewhere.
    l2_values :
        Readings of the second link length [m] (paper: 5 m, perhaps a typo for 0.5 m).
    duration :
        Duration ``T`` [s] of the desired motion (:func:`paper_two_link`).
    hold :
        Extra simulated time [s] after the motion, the end point held.
    dt :
        Control period [s] (the physics is integrated in finer substeps).
    l1, m1, m2 :
        First link length [m] and the link masses [kg] (paper: 1 m, 2 kg, 1 kg).
    motor :
        Motor of both joints; default :meth:`DCMotor.paper_default`.
    cases :
        Controllers to run; default :data:`PAPER_CASES` (all three Figs. 8–10 need them).
    figures :
        Write the PNG figures (matplotlib, Agg canvas).
    save_results :
        Also write every run as ``.npz`` (:meth:`Result.save`).
    progress :
        ``True`` for a tqdm bar over the runs, or a callable receiving one line per run.

    Returns
    -------
    PaperStudy
        Table rows, the results, the files written and the Jᵀ / J⁻¹ comparison.
    """
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    if not l2_values:
        raise ParameterError("l2_values must name at least one second-link length [m]")
    motor = DCMotor.paper_default() if motor is None else motor
    runs = [(float(l2), case) for l2 in l2_values for case in cases]
    rows: list[PaperRow] = []
    results: dict[tuple[float, str], Result] = {}
    files: list[Path] = []
    with progress_reporter(progress, len(runs), "paper study") as report:
        for l2, case in runs:
            arm = Arm.two_link(l1=l1, l2=l2, m1=m1, m2=m2)
            traj = paper_two_link(l1, l2, duration)
            res, status = _run_case(arm, traj, case, motor, duration + hold, dt)
            results[(l2, case.key)] = res
            rows.append(_row(l2, case, res, status, motor))
            if save_results:
                files.append(res.save(out / f"run_{_tag(l2)}_{case.key}.npz"))
            report(f"l2 = {l2:g} m, {case.label}: peak {rows[-1].peak_error_m:.3g} m ({status})")
    comparisons = [_compare(l2, results) for l2 in dict.fromkeys(float(v) for v in l2_values)]
    if figures:
        for l2 in dict.fromkeys(float(v) for v in l2_values):
            traj = paper_two_link(l1, l2, duration)
            files += write_figures(out, l2, traj, results, duration + hold, dt)
    files += write_table(out, rows, comparisons)
    return PaperStudy(rows, results, files, comparisons)


def _run_case(
    arm: Arm, traj: PaperTwoLink, case: PaperCase, motor: DCMotor, sim_time: float, dt: float
) -> tuple[Result, str]:
    """Simulate one case from rest on the path; a divergence is kept, not raised."""
    plant = Plant(arm, motors=[motor] * arm.nv)
    pid = PID(case.kp, case.ki, case.kd)
    ctrl = TaskSpaceController(arm, pid, mapping=case.mapping, gravity=True)
    n = max(1, round(sim_time / dt))
    try:
        with warnings.catch_warnings():  # saturation is reported in the table's status column
            warnings.filterwarnings("ignore", "motor voltage saturated", SimulationWarning)
            return simulate(plant, ctrl, traj, duration=n * dt, dt=dt, q0=traj.start_q()), "ok"
    except SimulationError as err:
        if err.result is None or len(err.result) == 0:
            raise
        return err.result, f"diverged at t = {err.time:.3g} s"
    except SingularJacobianError as err:  # J⁻¹ met a singularity: keep the run so far
        result = getattr(err, "result", None)
        if result is None or len(result) == 0:
            raise
        return result, f"singular J at t = {getattr(err, 'time', math.nan):.3g} s"


def _row(l2: float, case: PaperCase, res: Result, status: str, motor: DCMotor) -> PaperRow:
    norm = res.error_norm
    k = int(np.nanargmax(norm)) if np.isfinite(norm).any() else 0
    volts = np.abs(res.voltage)
    rail = np.any(volts >= motor.max_voltage * (1.0 - 1e-9), axis=1)
    sat = 100.0 * float(np.mean(rail)) if len(rail) else 0.0
    if status == "ok" and sat > 0.0:
        status = "saturated"
    return PaperRow(
        l2_m=l2,
        case=case.key,
        mapping=case.mapping,
        kp=case.kp,
        ki=case.ki,
        kd=case.kd,
        peak_error_m=float(norm[k]),
        time_of_peak_s=float(res.t[k]),
        rms_error_m=res.rms_error(),
        final_error_m=float(norm[-1]),
        paper_peak_m=case.paper_peak,
        peak_voltage_v=float(np.nanmax(volts)) if np.isfinite(volts).any() else math.nan,
        saturated_pct=sat,
        status=status,
    )


def _compare(l2: float, results: dict[tuple[float, str], Result]) -> dict[str, float]:
    """Jᵀ vs J⁻¹ (set 2) and set 2 vs set 1 (J⁻¹) for one l2."""
    out: dict[str, float] = {"l2_m": l2}
    inv, tr, s1 = (results.get((l2, k)) for k in ("set2_inverse", "set2_transpose", "set1_inverse"))
    if inv is not None and tr is not None:
        n = min(len(inv), len(tr))
        out["transpose_below_inverse_pct"] = 100.0 * float(
            np.mean(tr.error_norm[:n] < inv.error_norm[:n])
        )
        out["peak_ratio_transpose_to_inverse"] = tr.max_error() / inv.max_error()
    if inv is not None and s1 is not None:
        out["peak_ratio_set2_to_set1"] = inv.max_error() / s1.max_error()
    return out


# --------------------------------------------------------------------------- table
def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _markdown(rows: Iterable[PaperRow], comparisons: Iterable[dict[str, float]]) -> str:
    head = (
        "| l2 [m] | case | mapping | KP | KI | KD | peak ‖e‖ [m] | t at peak [s] | "
        "RMS ‖e‖ [m] | final ‖e‖ [m] | paper peak [m] | peak \\|V\\| [V] | "
        "saturated [% steps] | status |"
    )
    lines = [head, "|" + "---|" * len(TABLE_COLUMNS)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(v) for v in r) + " |")
    names = {
        "transpose_below_inverse_pct": "Jᵀ error below J⁻¹ error (set 2) [% of samples]",
        "peak_ratio_transpose_to_inverse": "peak Jᵀ / peak J⁻¹ (set 2)",
        "peak_ratio_set2_to_set1": "peak set 2 / peak set 1 (J⁻¹)",
    }
    lines += ["", "| l2 [m] | comparison | value |", "|---|---|---|"]
    for c in comparisons:
        for key, name in names.items():
            if key in c:
                lines.append(f"| {c['l2_m']:g} | {name} | {c[key]:.4g} |")
    return "\n".join(lines) + "\n"


def write_table(
    out_dir: str | Path, rows: Sequence[PaperRow], comparisons: Sequence[dict[str, float]] = ()
) -> list[Path]:
    """Write ``paper_table.md`` and ``paper_table.csv`` (columns :data:`TABLE_COLUMNS`)."""
    out = Path(out_dir)
    md = out / "paper_table.md"
    write_text(md, _markdown(rows, comparisons))
    path = out / "paper_table.csv"
    with atomic_write(path, "w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(TABLE_COLUMNS)
        for r in rows:
            writer.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in r])
    return [md, path]


# --------------------------------------------------------------------------- figures
def _tag(l2: float) -> str:
    return f"l2_{l2:g}m"


def _figure(height: float = 3.2) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> Path:
    return save_figure(fig, path, dpi=110)


def _error_figure(res: Result, title: str) -> Any:
    fig = _figure(3.6)
    ax = fig.subplots()
    ax.plot(res.t, res.error[:, 0], label="e₁ = X₁d − X₁")
    ax.plot(res.t, res.error[:, 1], label="e₂ = X₂d − X₂")
    ax.plot(res.t, res.error_norm, "k", lw=1.0, label="‖e‖")
    ax.set(xlabel="t [s]", ylabel="tracking error [m]", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def write_figures(
    out_dir: str | Path,
    l2: float,
    traj: PaperTwoLink,
    results: dict[tuple[float, str], Result],
    sim_time: float,
    dt: float = 1e-3,
) -> list[Path]:
    """Figs. 5–10 for one ``l2``; a figure whose run is missing from ``results`` is skipped."""
    out, tag = Path(out_dir), _tag(l2)
    t = np.arange(round(sim_time / dt) + 1) * dt
    ref = traj.sample_many(t)
    files = []
    for k, (num, name) in enumerate(((5, "x1"), (6, "x2"))):
        fig = _figure()
        ax = fig.subplots()
        ax.plot(t, ref.x[:, k])
        ax.set(
            xlabel="t [s]",
            ylabel=f"X{k + 1} desired [m]",
            title=f"Fig. {num}: desired X{k + 1} (l2 = {l2:g} m)",
        )
        ax.grid(True, alpha=0.3)
        files.append(_save(fig, out / f"fig{num}_desired_{name}_{tag}.png"))
    fig = _figure()
    ax = fig.subplots()
    ax.plot(t, traj.det_j(t), label="along the desired path (eq. 13)")
    for key, style in (("set2_inverse", "--"), ("set2_transpose", ":")):
        if (l2, key) in results:
            r = results[(l2, key)]
            ax.plot(r.t, r.det_j, style, label=f"actual, {key.replace('_', ', ')}")
    ax.set(xlabel="t [s]", ylabel="det J [m²]", title=f"Fig. 7: det J (l2 = {l2:g} m)")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    files.append(_save(fig, out / f"fig7_det_j_{tag}.png"))
    for num, key, what in ((8, "set1_inverse", "set 1, J⁻¹"), (9, "set2_inverse", "set 2, J⁻¹")):
        if (l2, key) in results:
            fig = _error_figure(
                results[(l2, key)], f"Fig. {num}: tracking error, {what} (l2 = {l2:g} m)"
            )
            files.append(_save(fig, out / f"fig{num}_error_{key}_{tag}.png"))
    if (l2, "set2_inverse") in results and (l2, "set2_transpose") in results:
        files.append(
            _save(_comparison_figure(results, l2), out / f"fig10_inverse_vs_transpose_{tag}.png")
        )
    return files


def _comparison_figure(results: dict[tuple[float, str], Result], l2: float) -> Any:
    fig = _figure(5.0)
    top, bottom = fig.subplots(2, 1, sharex=True)
    for key, label in (("set2_inverse", "J⁻¹ (Fig. 2)"), ("set2_transpose", "Jᵀ (Fig. 3)")):
        r = results[(l2, key)]
        top.plot(r.t, r.error_norm, label=label)
        bottom.semilogy(r.t, np.maximum(r.error_norm, 1e-12), label=label)
    top.set(ylabel="‖e‖ [m]", title=f"Fig. 10: J⁻¹ vs Jᵀ, gains set 2 (l2 = {l2:g} m)")
    bottom.set(xlabel="t [s]", ylabel="‖e‖ [m] (log)")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return fig


__all__ = [
    "PAPER_CASES",
    "TABLE_COLUMNS",
    "PaperCase",
    "PaperRow",
    "PaperStudy",
    "run_paper_study",
    "write_figures",
    "write_table",
]
