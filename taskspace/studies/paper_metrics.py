"""The paper study's numbers per case, the comparisons and the graded claims.

:func:`case_metrics` reads a :class:`~taskspace.studies.paper_verdicts.CaseMetrics` from
a case's runs; :func:`comparisons` compares Jᵀ with J⁻¹ and set 2 with set 1 per set-up;
:func:`study_verdicts` grades every claim of :data:`~taskspace.studies.paper_verdicts.CLAIMS`
for every set-up (l₂ × reading) and the identification runs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

from ..result import Result
from ..trajectories import paper_two_link
from .paper_runs import CASE_BY_KEY, IDENTIFICATION_CASES, READING_BY_KEY, RunOutput
from .paper_verdicts import (
    START_WINDOW,
    CaseMetrics,
    Verdict,
    grade_identification,
    stability_label,
    verdicts_for,
)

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


def _key(l2: float, reading: str, case: str, model: str = "exact", offset: float = 0.0) -> str:
    start = "path" if offset == 0.0 else f"offset{offset:g}"
    return f"l2_{l2:g}m/{reading}/{case}/{model}/{start}"


def _below(inv: Result, tr: Result, window: float = math.inf) -> float:
    """Share [%] of samples (t < window) where Jᵀ's ‖e‖ is below J⁻¹'s."""
    n = min(len(inv), len(tr))
    keep = inv.t[:n] < window
    return 100.0 * float(np.mean(tr.error_norm[:n][keep] < inv.error_norm[:n][keep]))


Comparison = dict[str, float | str]
"""One set-up's comparisons: ``l2_m`` [m], ``reading``, and the ratios and shares
(``transpose_below_inverse_pct``, ``transpose_below_inverse_start_pct`` [%],
``peak_ratio_transpose_to_inverse``, ``peak_ratio_set2_to_set1``) that exist for it."""


def comparisons(
    outputs: dict[str, RunOutput], l2s: Iterable[float], readings: Sequence[str]
) -> list[Comparison]:
    out = []
    for l2 in l2s:
        for r in readings:
            got = {c: outputs.get(_key(l2, r, c)) for c in CASE_BY_KEY}
            inv, tr, s1 = (got[k] for k in ("set2_inverse", "set2_transpose", "set1_inverse"))
            row: Comparison = {"l2_m": l2, "reading": r}
            if inv is not None and tr is not None:
                row["transpose_below_inverse_pct"] = _below(inv.result, tr.result)
                row["transpose_below_inverse_start_pct"] = _below(
                    inv.result, tr.result, START_WINDOW
                )
                row["peak_ratio_transpose_to_inverse"] = (
                    tr.result.max_error() / inv.result.max_error()
                )
            if inv is not None and s1 is not None:
                row["peak_ratio_set2_to_set1"] = inv.result.max_error() / s1.result.max_error()
            out.append(row)
    return out


def case_metrics(outputs: dict[str, RunOutput], path_key: str, offset_key: str) -> CaseMetrics:
    """:class:`CaseMetrics` of one case from its path run (and offset run, if any)."""
    o = outputs[path_key]
    spec, res = o.spec, o.result
    norm = res.error_norm
    k = int(np.nanargmax(norm))
    traj = paper_two_link(spec.l1, spec.l2, spec.duration)
    det = traj.det_j(np.linspace(0.0, spec.duration, 501))
    det_peak = float(np.ravel(traj.det_j([min(float(res.t[k]), spec.duration)]))[0])
    lo, hi = float(det.min()), float(det.max())
    moving = res.t <= spec.duration
    off = outputs.get(offset_key)
    s = o.stability.summary() if o.stability is not None else {"sigma_max": math.nan}
    return CaseMetrics(
        peak_m=float(norm[k]),
        t_peak_s=float(res.t[k]),
        rms_motion_m=float(np.sqrt(np.mean(norm[moving] ** 2))),
        final_m=float(norm[-1]),
        offset_peak_m=float(np.nanmax(off.result.error_norm)) if off is not None else math.nan,
        sigma_max=s["sigma_max"],
        det_at_peak=(det_peak - lo) / (hi - lo) if hi > lo else 0.0,
        paper_peak_m=CASE_BY_KEY[spec.case].paper_peak,
    )


def scope_label(l2: float, reading: str, primary: bool) -> str:
    """``"l2 = 5 m, no g(q), V = u"`` (``"(sensitivity)"`` appended for l₂ ≠ primary)."""
    tail = "" if primary else " (sensitivity)"
    return f"l2 = {l2:g} m{tail}, {READING_BY_KEY[reading].label}"


def study_verdicts(
    outputs: dict[str, RunOutput],
    l2s: list[float],
    readings: Sequence[str],
    ident: list[float],
    ident_reading: str,
) -> list[Verdict]:
    """Claims 1–9 for every complete set-up (l₂ × reading), the identification claim for
    every l₂ in ``ident``."""
    found: list[Verdict] = []
    for l2 in l2s:
        for r in readings:
            keys = {c: (_key(l2, r, c), _offset_key(outputs, l2, r, c)) for c in CASE_BY_KEY}
            if not all(k[0] in outputs for k in keys.values()):
                continue
            cases = {c: case_metrics(outputs, *k) for c, k in keys.items()}
            inv, tr = (outputs[keys[c][0]].result for c in ("set2_inverse", "set2_transpose"))
            below, start = _below(inv, tr), _below(inv, tr, START_WINDOW)
            found += verdicts_for(scope_label(l2, r, l2 == l2s[0]), cases, below, start)
    for l2 in ident:
        rms = {
            CASE_BY_KEY[c].mapping: {
                m: outputs[_key(l2, ident_reading, c, m)].result.rms_error()
                for m in ("nominal", "eq10", "online")
            }
            for c in IDENTIFICATION_CASES
        }
        verdict, evidence = grade_identification(rms)
        scope = scope_label(l2, ident_reading, l2 == l2s[0]) + ", link errors, camera noise"
        found.append(Verdict("identification", scope, verdict, evidence))
    return found


def _offset_key(outputs: dict[str, RunOutput], l2: float, reading: str, case: str) -> str:
    for key, o in outputs.items():
        s = o.spec
        if (s.l2, s.reading, s.case, s.model) == (l2, reading, case, "exact") and s.offset:
            return key
    return ""


def run_row(o: RunOutput) -> PaperRow:
    """The table row of one run: peak, RMS and final error, voltages, stability."""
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
    "TABLE_COLUMNS",
    "Comparison",
    "PaperRow",
    "case_metrics",
    "comparisons",
    "run_row",
    "scope_label",
    "study_verdicts",
]
