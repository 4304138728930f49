"""The paper's two-link study (section 6) as one library call: runs, figures, table, verdicts.

:func:`run_paper_study` simulates the arm of Fig. 1 (m₁ = 2 kg, m₂ = 1 kg, l₁ = 1 m and
**l₂ = 5 m as printed, the primary case**; l₂ = 0.5 m as a labelled sensitivity run),
each joint driven by a PMDC motor (:meth:`DCMotor.paper_default`), along the path
:func:`~taskspace.trajectories.paper_two_link` (det J never zero, lowest at the start,
Fig. 7), with the paper's gains as printed: set 1 (KP 1000, KI 4000, KD 100) and set 2
(KP 2000, KI 10000, KD 100) with J⁻¹ (Figs. 8, 9), set 2 with Jᵀ (Fig. 10). Three
dimensions the paper leaves open or only motivates are part of the study
(:mod:`~taskspace.studies.paper_runs`):

* **readings** of the set-up: gravity compensation off (Figs. 2–3, which §6 names) or
  on (Fig. 4, the conclusions) × motor voltage from the inverse motor model or
  ``V = u`` — four readings, each run with the three controllers;
* **identification**: a true arm with link-length errors (:data:`LINK_SCALE`) and a
  noisy camera, run with the nominal J, the J of eq. (10) fitted on camera + encoder
  samples, and the online estimator in the loop (J⁻¹ and Jᵀ, set 2);
* **robustness**: every case also from ``q₀ + offset`` (default 0.01 rad on both joints),
  and the frozen-pose stability of every loop along the path
  (:mod:`~taskspace.studies.paper_stability`).

Each claim of the paper then gets a verdict computed from the numbers
(:mod:`~taskspace.studies.paper_verdicts`). Nothing is tuned to match the paper.
Outputs under ``out_dir``: figures (:mod:`~taskspace.studies.paper_figures`),
``paper_table.csv`` (every run, :data:`TABLE_COLUMNS`) and ``paper_table.md`` (the
report of :meth:`PaperStudy.to_markdown`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .._files import atomic_write, write_text
from ..errors import ParameterError, SimulationError
from ..result import Result
from ._progress import progress_reporter
from .paper_metrics import case_metrics, comparisons, scope_label, study_verdicts
from .paper_runs import (
    CAMERA_NOISE,
    CASE_BY_KEY,
    IDENTIFICATION_CASES,
    LINK_SCALE,
    PAPER_CASES,
    READING_BY_KEY,
    READINGS,
    PaperCase,
    Reading,
    RunOutput,
    RunSpec,
    identify_eq10,
    run_spec,
)
from .paper_verdicts import Verdict, stability_label

TABLE_COLUMNS: tuple[str, ...] = (
    "l2_m",
    "case",
    "mapping",
    "reading",
    "model",
    "start",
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
    "sigma_max_per_s",
    "sigma_c_max_per_s",
    "unstable_s",
    "stability",
    "status",
)
"""Columns of :attr:`PaperStudy.rows` and of ``paper_table.csv``."""

READING_KEYS: tuple[str, ...] = tuple(r.key for r in READINGS)
"""Keys of every reading, the default of ``readings=``."""


class PaperRow(NamedTuple):
    """One run of the study (units in the field names)."""

    l2_m: float  #: nominal second link length [m]
    case: str  #: :attr:`PaperCase.key`
    mapping: str  #: ``"inverse"`` or ``"transpose"``
    reading: str  #: :attr:`Reading.key`
    model: str  #: ``"exact"``, ``"nominal"``, ``"eq10"`` or ``"online"``
    start: str  #: ``"path"`` or ``"q0+0.01rad"``
    kp: float
    ki: float
    kd: float
    peak_error_m: float  #: max_k ‖e(t_k)‖ [m]
    time_of_peak_s: float  #: time of that peak [s]
    rms_error_m: float  #: sqrt(mean ‖e‖²) over the run [m]
    final_error_m: float  #: ‖e‖ at the last sample [m]
    paper_peak_m: float  #: what the paper reports [m]
    peak_voltage_v: float  #: max |motor voltage| applied [V]
    saturated_pct: float  #: share of control periods with a voltage at the rail [%]
    sigma_max_per_s: float  #: largest frozen-pose σ_d along the path [s⁻¹] (path runs)
    sigma_c_max_per_s: float  #: the same, controller taken as continuous [s⁻¹]
    unstable_s: float  #: time along the path with σ_d > 0 [s]
    stability: str  #: :func:`~taskspace.studies.paper_verdicts.stability_label`
    status: str  #: ``"ok"``, ``"diverged at t = … s"``, ``"singular J at t = … s"``


class PaperStudy(NamedTuple):
    """What :func:`run_paper_study` returns."""

    rows: list[PaperRow]  #: one per run
    results: dict[str, Result]  #: :attr:`RunSpec.key` → time series
    files: list[Path]  #: every file written
    comparisons: list[dict[str, Any]]  #: per (l₂, reading): Jᵀ vs J⁻¹ and set 2 vs set 1
    verdicts: list[Verdict]  #: every claim graded, per set-up
    outputs: dict[str, RunOutput]  #: key → run output (stability trace, online history)
    settings: dict[str, Any]  #: the study's parameters (for the report)

    def to_markdown(self, images: str | None = None) -> str:
        """The report as Markdown; ``images`` = folder prefix to embed the figures."""
        from .paper_report import report_markdown

        return report_markdown(self, images)


def run_paper_study(
    out_dir: str | Path,
    l2_values: Sequence[float] = (5.0, 0.5),
    duration: float = 5.0,
    *,
    hold: float = 1.0,
    dt: float = 1e-3,
    readings: Sequence[str] = READING_KEYS,
    identification_l2: Sequence[float] | None = None,
    identification_reading: str = "g_model",
    offset: float = 0.01,
    stability_step: float = 0.2,
    link_scale: tuple[float, float] = LINK_SCALE,
    camera_noise: float = CAMERA_NOISE,
    cases: Sequence[PaperCase] = PAPER_CASES,
    figures: bool = True,
    save_results: bool = False,
    workers: int = 1,
    progress: bool | Callable[[str], None] = False,
) -> PaperStudy:
    """Run the study and write its figures and tables under ``out_dir``.

    Parameters
    ----------
    out_dir :
        Folder for the outputs (created if missing). Nothing is written elsewhere.
    l2_values :
        Second link lengths [m]; the first is the primary case (paper: 5 m), the others
        sensitivity runs.
    duration, hold, dt :
        Duration of the desired motion [s], extra time held at its end [s], control
        period [s] (the physics is integrated in the motor plant's default substeps,
        :data:`~taskspace.stepper.MOTOR_SUBSTEP`).
    readings :
        Keys of :data:`READINGS` to run (default all four).
    identification_l2 :
        The l₂ values [m] that get identification runs; default the primary one.
    identification_reading :
        The reading of the identification runs (default ``"g_model"``: Fig. 4 with the
        library's motor model, the conclusions' set-up).
    offset :
        Start offset [rad] added to both joints for the robustness runs; 0 for none.
    stability_step :
        Spacing [s] of the frozen poses along the path; 0 skips the analysis.
    link_scale, camera_noise :
        True / nominal link lengths and the camera σ [m] of the identification runs.
    cases :
        Controllers (default :data:`PAPER_CASES`; the verdicts need all three).
    figures, save_results :
        Write the PNG figures; also write every run as ``.npz`` (:meth:`Result.save`).
    workers :
        Processes to run the runs in; 1 (default) runs them in-line. More than 1 starts
        fresh worker processes, which import ``__main__``: call from a script only under
        ``if __name__ == "__main__":`` (the ``taskspace paper`` command uses 2).
    progress :
        ``True`` for a tqdm bar over the runs, or a callable receiving one line per run.
    """
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    l2s = list(dict.fromkeys(float(v) for v in l2_values))
    if not l2s:
        raise ParameterError("l2_values must name at least one second-link length [m]")
    for key in (*readings, identification_reading):
        if key not in READING_BY_KEY:
            raise ParameterError(f"unknown reading {key!r}; choose from {sorted(READING_BY_KEY)}")
    ident = l2s[:1] if identification_l2 is None else [float(v) for v in identification_l2]
    base = {"duration": duration, "hold": hold, "dt": dt, "link_scale": tuple(link_scale)}
    base["camera_noise"] = camera_noise
    specs = _specs(
        l2s, readings, cases, ident, identification_reading, offset, stability_step, base
    )
    outputs: dict[str, RunOutput] = {}
    with progress_reporter(progress, len(specs), "paper study") as report:
        for o in _execute(specs, workers):
            outputs[o.spec.key] = o
            report(f"{o.spec.key}: peak {np.nanmax(o.result.error_norm):.3g} m ({o.status})")
    outputs = {s.key: outputs[s.key] for s in specs}
    rows = [_row(o) for o in outputs.values()]
    compared = comparisons(outputs, l2s, readings)
    verdicts = study_verdicts(outputs, l2s, readings, ident, identification_reading)
    settings = {
        "l2_values": l2s,
        "readings": list(readings),
        "identification_l2": ident,
        "identification_reading": identification_reading,
        "offset": offset,
        "stability_step": stability_step,
        "n_runs": len(specs),
        "fits": {l2: s.fitted for s in specs if s.fitted is not None for l2 in [s.l2]},
        **base,
    }
    settings["cpu_s"] = sum(o.cpu_s for o in outputs.values())  # not in the report
    results = {k: o.result for k, o in outputs.items()}
    study = PaperStudy(rows, results, [], compared, verdicts, outputs, settings)
    files: list[Path] = []
    if save_results:
        for k, res in results.items():
            files.append(res.save(out / f"run_{k.replace('/', '_')}.npz"))
    if figures:
        from .paper_figures import write_figures

        files += write_figures(out, study)
    files += write_table(out, study)
    return study._replace(files=files)


def write_table(out_dir: str | Path, study: PaperStudy) -> list[Path]:
    """Write ``paper_table.md`` (the report) and ``paper_table.csv`` (every run, one row)."""
    from .paper_report import report_markdown

    out = Path(out_dir)
    md = write_text(out / "paper_table.md", report_markdown(study))
    path = out / "paper_table.csv"
    with atomic_write(path, "w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(TABLE_COLUMNS)
        for r in study.rows:
            writer.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in r])
    return [md, path]


def _specs(
    l2s: list[float],
    readings: Sequence[str],
    cases: Sequence[PaperCase],
    ident: list[float],
    ident_reading: str,
    offset: float,
    step: float,
    base: dict[str, Any],
) -> list[RunSpec]:
    starts = [0.0, offset] if offset else [0.0]
    specs = [
        RunSpec(l2, c.key, r, "exact", s, **base, stability_step=step if s == 0.0 else 0.0)
        for l2 in l2s
        for r in readings
        for c in cases
        for s in starts
    ]
    for l2 in ident:
        fit = identify_eq10(1.0, l2, base["duration"], base["link_scale"], base["camera_noise"])
        fitted = (float(fit.parameters[0]), float(fit.parameters[1]))
        for key in IDENTIFICATION_CASES:
            for model in ("nominal", "eq10", "online"):
                for s in starts:
                    stab = step if s == 0.0 else 0.0
                    specs.append(
                        RunSpec(
                            l2, key, ident_reading, model, s, **base, fitted=fitted,
                            stability_step=stab,
                        )
                    )  # fmt: skip
    return specs


def _execute(specs: list[RunSpec], workers: int) -> Iterator[RunOutput]:
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")
    if workers == 1 or len(specs) == 1:
        yield from map(run_spec, specs)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    try:
        with ProcessPoolExecutor(max_workers=min(workers, len(specs)), mp_context=ctx) as pool:
            futures = [pool.submit(run_spec, s) for s in specs]
            for fut in as_completed(futures):
                yield fut.result()
    except BrokenProcessPool as err:
        raise SimulationError(
            "a paper-study worker process died: it was killed (out of memory?), or it re-ran "
            "your script on start-up, because workers start fresh and import __main__: call "
            'run_paper_study under `if __name__ == "__main__":`, or pass workers=1'
        ) from err


def _row(o: RunOutput) -> PaperRow:
    spec, res = o.spec, o.result
    case = CASE_BY_KEY[spec.case]
    norm = res.error_norm
    k = int(np.nanargmax(norm)) if np.isfinite(norm).any() else 0
    volts = np.abs(res.voltage)
    rail = np.any(volts >= 40.0 * (1.0 - 1e-9), axis=1)  # DCMotor.paper_default's rail
    s = o.stability.summary() if o.stability is not None else None
    nan = math.nan
    return PaperRow(
        l2_m=spec.l2,
        case=spec.case,
        mapping=case.mapping,
        reading=spec.reading,
        model=spec.model,
        start="path" if spec.offset == 0.0 else f"q0+{spec.offset:g}rad",
        kp=case.kp,
        ki=case.ki,
        kd=case.kd,
        peak_error_m=float(norm[k]),
        time_of_peak_s=float(res.t[k]),
        rms_error_m=res.rms_error(),
        final_error_m=float(norm[-1]),
        paper_peak_m=case.paper_peak,
        peak_voltage_v=float(np.nanmax(volts)) if np.isfinite(volts).any() else nan,
        saturated_pct=100.0 * float(np.mean(rail)) if len(rail) else 0.0,
        sigma_max_per_s=s["sigma_max"] if s else nan,
        sigma_c_max_per_s=s["sigma_c_max"] if s else nan,
        unstable_s=s["unstable_s"] if s else nan,
        stability=stability_label(s["sigma_max"], s["unstable_s"]) if s else "not analysed",
        status=o.status,
    )


__all__ = [
    "IDENTIFICATION_CASES",
    "PAPER_CASES",
    "READINGS",
    "TABLE_COLUMNS",
    "PaperCase",
    "PaperRow",
    "PaperStudy",
    "Reading",
    "case_metrics",
    "run_paper_study",
    "scope_label",
    "write_table",
]
