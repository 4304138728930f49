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

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple, TypedDict

import numpy as np

from ..errors import ParameterError
from ..result import Result
from ._progress import progress_reporter
from .paper_figures import figure_jobs
from .paper_metrics import (
    TABLE_COLUMNS,
    Comparison,
    PaperRow,
    case_metrics,
    comparisons,
    run_row,
    scope_label,
    study_verdicts,
)
from .paper_report import write_table
from .paper_runs import (
    CAMERA_NOISE,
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
)
from .paper_schedule import check_workers, run_all
from .paper_verdicts import Verdict

READING_KEYS: tuple[str, ...] = tuple(r.key for r in READINGS)
"""Keys of every reading, the default of ``readings=``."""


class StudySettings(TypedDict):
    """The parameters of a study, as :func:`run_paper_study` resolved them."""

    l2_values: list[float]  #: nominal l₂ [m]; the first is the primary case
    readings: list[str]  #: :attr:`Reading.key` of the readings run
    identification_l2: list[float]  #: l₂ [m] with identification runs
    identification_reading: str  #: their reading
    offset: float  #: start offset of the robustness runs [rad]; 0 for none
    stability_step: float  #: spacing of the frozen poses [s]; 0 for none
    n_runs: int  #: number of runs
    fits: dict[float, tuple[float, float]]  #: l₂ → eq. (10) lengths (L₁, L₂) [m]
    duration: float  #: desired motion [s]
    hold: float  #: hold at its end [s]
    dt: float  #: control period [s]
    link_scale: tuple[float, float]  #: true / nominal link lengths (identification)
    camera_noise: float  #: camera σ [m] (identification)
    cpu_s: float  #: CPU time of the runs [s] (process time, once they ran), not in the report


class PaperStudy(NamedTuple):
    """What :func:`run_paper_study` returns."""

    rows: list[PaperRow]  #: one per run
    results: dict[str, Result]  #: :attr:`RunSpec.key` → time series
    files: list[Path]  #: every file written
    comparisons: list[Comparison]  #: per (l₂, reading): Jᵀ vs J⁻¹ and set 2 vs set 1
    verdicts: list[Verdict]  #: every claim graded, per set-up
    outputs: dict[str, RunOutput]  #: key → run output (stability trace, online history)
    settings: StudySettings  #: the study's parameters (for the report)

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

    (Over 60 lines only by its signature and the docs of its keywords: the body plans
    with :func:`study_plan` and runs with :mod:`~taskspace.studies.paper_schedule`.)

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
    check_workers(workers)
    study, specs = study_plan(
        l2_values, duration, hold=hold, dt=dt, readings=readings,
        identification_l2=identification_l2, identification_reading=identification_reading,
        offset=offset, stability_step=stability_step, link_scale=link_scale,
        camera_noise=camera_noise, cases=cases,
    )  # fmt: skip
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    return _run(out, study, specs, workers, progress, figures=figures, save=save_results)


def study_plan(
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
) -> tuple[PaperStudy, list[RunSpec]]:
    """The runs of :func:`run_paper_study` (same parameters) and the still empty study
    they will fill (its settings only); nothing is simulated (only eq. (10) is fitted)."""
    l2s, ident = _checked(l2_values, readings, identification_l2, identification_reading)
    scale = (float(link_scale[0]), float(link_scale[1]))
    template = RunSpec(l2s[0], "", "", "exact", 0.0, duration, hold, dt)
    template = template._replace(link_scale=scale, camera_noise=camera_noise)
    specs = _specs(template, l2s, readings, cases, ident, identification_reading, offset)
    specs = [sp._replace(stability_step=stability_step if sp.offset == 0 else 0.0) for sp in specs]
    settings = StudySettings(
        l2_values=l2s,
        readings=list(readings),
        identification_l2=ident,
        identification_reading=identification_reading,
        offset=offset,
        stability_step=stability_step,
        n_runs=len(specs),
        fits={sp.l2: sp.fitted for sp in specs if sp.fitted is not None},
        duration=duration,
        hold=hold,
        dt=dt,
        link_scale=scale,
        camera_noise=camera_noise,
        cpu_s=0.0,
    )
    return PaperStudy([], {}, [], [], [], {}, settings), specs


def _checked(
    l2_values: Sequence[float],
    readings: Sequence[str],
    identification_l2: Sequence[float] | None,
    identification_reading: str,
) -> tuple[list[float], list[float]]:
    """(l₂ values without repeats, l₂ values with identification runs), or a clear error."""
    l2s = list(dict.fromkeys(float(v) for v in l2_values))
    if not l2s:
        raise ParameterError("l2_values must name at least one second-link length [m]")
    for key in (*readings, identification_reading):
        if key not in READING_BY_KEY:
            raise ParameterError(f"unknown reading {key!r}; choose from {sorted(READING_BY_KEY)}")
    ident = l2s[:1] if identification_l2 is None else [float(v) for v in identification_l2]
    return l2s, ident


def _run(
    out: Path,
    study: PaperStudy,
    specs: list[RunSpec],
    workers: int,
    progress: bool | Callable[[str], None],
    *,
    figures: bool,
    save: bool,
) -> PaperStudy:
    """Execute the runs (drawing the figures meanwhile), then the rows, verdicts and tables."""
    jobs = figure_jobs(study, [s.key for s in specs]) if figures else []
    with progress_reporter(progress, len(specs), "paper study") as report:

        def line(o: RunOutput) -> None:
            report(f"{o.spec.key}: peak {np.nanmax(o.result.error_norm):.3g} m ({o.status})")

        files = run_all(out, study, specs, jobs, workers, line)
    outputs = {s.key: study.outputs[s.key] for s in specs}  # in the order of the specs
    s = study.settings
    l2s, readings = s["l2_values"], s["readings"]
    study = study._replace(
        rows=[run_row(o) for o in outputs.values()],
        results={k: o.result for k, o in outputs.items()},
        comparisons=comparisons(outputs, l2s, readings),
        verdicts=study_verdicts(
            outputs, l2s, readings, s["identification_l2"], s["identification_reading"]
        ),
        outputs=outputs,
    )
    s["cpu_s"] = sum(o.cpu_s for o in outputs.values())  # not in the report
    if save:
        files += [
            res.save(out / f"run_{k.replace('/', '_')}.npz") for k, res in study.results.items()
        ]
    return study._replace(files=files + write_table(out, study))


def _specs(
    template: RunSpec,
    l2s: list[float],
    readings: Sequence[str],
    cases: Sequence[PaperCase],
    ident: list[float],
    ident_reading: str,
    offset: float,
) -> list[RunSpec]:
    """Every run: l₂ × reading × case × start, then the identification runs."""
    starts = [0.0, offset] if offset else [0.0]
    specs = [
        template._replace(l2=l2, case=c.key, reading=r, offset=s)
        for l2 in l2s
        for r in readings
        for c in cases
        for s in starts
    ]
    t = template
    for l2 in ident:
        fit = identify_eq10(1.0, l2, t.duration, t.link_scale, t.camera_noise)
        fitted = (float(fit.parameters[0]), float(fit.parameters[1]))
        specs += [
            t._replace(l2=l2, case=key, reading=ident_reading, model=m, offset=s, fitted=fitted)
            for key in IDENTIFICATION_CASES
            for m in ("nominal", "eq10", "online")
            for s in starts
        ]
    return specs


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
    "study_plan",
    "write_table",
]
