"""Each claim of the paper's section 6 graded from the study's numbers, never by hand.

A verdict is one of :data:`REPRODUCES`, :data:`PARTLY`, :data:`DOES_NOT`, computed by the
rules below from :class:`CaseMetrics` (one per controller case of a set-up) and written
with the numbers it rests on. The thresholds are fixed here, before any run:

* a magnitude *matches* when ours / paper is within a factor :data:`FACTOR` (2);
* "when starting" means a peak before :data:`START_WINDOW` (1 s of the 5 s motion);
* a loop is *stable along the path* only if the frozen-pose rate ``σ_d`` is negative at
  every pose analysed (:mod:`~taskspace.studies.paper_stability`); a claim that a loop's
  error dies away is never graded "reproduces" for a loop that is unstable somewhere;
* "near the singular area" means det J at the peak is within the lowest
  :data:`NEAR_SINGULAR` (10 %) of its range along the path;
* the error "goes to zero" at rest when the final error (after the hold) is below
  :data:`SETTLED` (1 %) of the RMS error during the motion;
* identification "cancels parametric errors" when the identified model lowers the RMS
  error of the nominal one by more than :data:`IMPROVED` (10 %).

Count-based claims (over cases or mappings) are graded :func:`grade_count`: all →
reproduces, some → partly, none → does not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

REPRODUCES = "reproduces"
PARTLY = "partly"
DOES_NOT = "does not reproduce"
VERDICTS = (REPRODUCES, PARTLY, DOES_NOT)

FACTOR = 2.0
START_WINDOW = 1.0  # [s]
NEAR_SINGULAR = 0.10
SETTLED = 0.01
IMPROVED = 0.10


class CaseMetrics(NamedTuple):
    """What the verdicts read from one controller case (units in the names)."""

    peak_m: float  #: max ‖e‖ on the path run [m]
    t_peak_s: float  #: time of that peak [s]
    rms_motion_m: float  #: RMS ‖e‖ while the path moves [m]
    final_m: float  #: ‖e‖ at the end of the hold [m]
    offset_peak_m: float  #: max ‖e‖ of the q₀ + 0.01 rad run [m] (NaN if not run)
    sigma_max: float  #: largest frozen-pose rate σ_d along the path [s⁻¹] (NaN if not run)
    det_at_peak: float  #: (det J(t_peak) − min) / (max − min) along the path [-]
    paper_peak_m: float  #: what the paper reports [m]


class Claim(NamedTuple):
    """A statement of the paper, where it is made."""

    key: str
    text: str
    where: str


CLAIMS: tuple[Claim, ...] = (
    Claim("set1_peak", "set 1, J⁻¹: the error rises to about 0.7 m when starting", "§6, Fig. 8"),
    Claim("set2_peak", "set 2, J⁻¹: about 0.01 m when starting, then goes down", "§6, Fig. 9"),
    Claim("set2_beats_set1", "set 2's gains improve on set 1 (J⁻¹)", "§6, Figs. 8-9"),
    Claim(
        "transpose_peak",
        "set 2, Jᵀ: about 0.002 m in the first oscillation, then to zero",
        "§6, Fig. 10",
    ),
    Claim(
        "transpose_below_inverse",
        "Jᵀ's error is below J⁻¹'s in most of the range, particularly at the start",
        "§6, Fig. 10",
    ),
    Claim(
        "inverse_near_singular",
        "J⁻¹'s error is high near the singular area (the start, det J lowest)",
        "§6, Fig. 7",
    ),
    Claim("start_high", "errors are highest when starting, in both approaches", "§6"),
    Claim("regulation", "the error goes to zero at rest but not while tracking", "§5, §7"),
    Claim("stable", "the paper's gains give locally stable loops", "§5"),
    Claim("identification", "identifying J cancels the link-length errors", "§3, §7"),
)
CLAIM_BY_KEY = {c.key: c for c in CLAIMS}


class Verdict(NamedTuple):
    """One graded claim: which set-up, the verdict, and the numbers behind it."""

    claim: str  #: :attr:`Claim.key`
    scope: str  #: e.g. ``"l2 = 5 m, no g(q), V = u"``
    verdict: str  #: one of :data:`VERDICTS`
    evidence: str  #: the numbers, e.g. ``"peak 0.037 m (0.052×) at 0.21 s"``


def _g(x: float) -> str:
    return f"{x:.2g}" if math.isfinite(x) else "n/a"


def matches(ours: float, paper: float) -> bool:
    """``ours`` within a factor :data:`FACTOR` of ``paper`` (both > 0)."""
    if not (ours > 0 and paper > 0):
        return False
    return 1.0 / FACTOR <= ours / paper <= FACTOR


def is_stable(sigma_max: float) -> bool | None:
    """True if σ_d < 0 at every pose, False if ≥ 0 somewhere, None if not analysed."""
    if math.isnan(sigma_max):
        return None
    return sigma_max < 0.0


def grade_count(n_ok: int, n: int) -> str:
    """All → reproduces, some → partly, none → does not."""
    if n <= 0 or n_ok <= 0:
        return DOES_NOT
    return REPRODUCES if n_ok >= n else PARTLY


def grade_peak(m: CaseMetrics, *, needs_decay: bool) -> tuple[str, str]:
    """A "peak of about P m when starting" claim: pattern (peak before
    :data:`START_WINDOW`) and magnitude (within :data:`FACTOR`); a claim that the error
    then dies away (``needs_decay``) is capped at partly for a loop unstable somewhere."""
    pattern = m.t_peak_s < START_WINDOW
    size = matches(m.peak_m, m.paper_peak_m)
    stable = is_stable(m.sigma_max)
    ratio = m.peak_m / m.paper_peak_m if m.paper_peak_m > 0 else math.nan
    evidence = (
        f"peak {_g(m.peak_m)} m ({_g(ratio)}× the paper's {m.paper_peak_m:g} m) "
        f"at {m.t_peak_s:.2f} s"
    )
    if needs_decay and stable is False:
        evidence += f"; unstable frozen pose (σ up to {m.sigma_max:+.2f} s⁻¹)"
    if pattern and size and not (needs_decay and stable is False):
        return REPRODUCES, evidence
    return (PARTLY if pattern or size else DOES_NOT), evidence


def grade_set2_beats_set1(set1: CaseMetrics, set2: CaseMetrics) -> tuple[str, str]:
    """Set 2's peak below set 1's on the path and on the q₀ + 0.01 rad run."""
    r_path = set2.peak_m / set1.peak_m
    r_off = set2.offset_peak_m / set1.offset_peak_m
    ok = [r_path < 1.0, r_off < 1.0] if math.isfinite(r_off) else [r_path < 1.0]
    evidence = f"peak set 2 / set 1 = {_g(r_path)} on the path, {_g(r_off)} from q₀ + 0.01 rad"
    return grade_count(sum(ok), len(ok)), evidence


def grade_transpose_below(below_pct: float, below_start_pct: float) -> tuple[str, str]:
    """Jᵀ below J⁻¹ in > 50 % of all samples and > 50 % of the first second."""
    ok = [below_pct > 50.0, below_start_pct > 50.0]
    evidence = (
        f"Jᵀ below J⁻¹ in {below_pct:.0f} % of samples, {below_start_pct:.0f} % of the "
        f"first {START_WINDOW:g} s"
    )
    return grade_count(sum(ok), 2), evidence


def grade_near_singular(cases: Mapping[str, CaseMetrics]) -> tuple[str, str]:
    """Both J⁻¹ peaks where det J is within the lowest :data:`NEAR_SINGULAR` of its range."""
    inv = {k[:4]: cases[k] for k in ("set1_inverse", "set2_inverse") if k in cases}
    ok = sum(m.det_at_peak <= NEAR_SINGULAR for m in inv.values())
    parts = [f"at the {k[:3]} {k[3]} peak {100 * m.det_at_peak:.0f} %" for k, m in inv.items()]
    evidence = "det J " + ", ".join(parts) + " of its range above the minimum"
    return grade_count(ok, len(inv)), evidence


def grade_start_high(cases: Mapping[str, CaseMetrics]) -> tuple[str, str]:
    """Every case peaks before :data:`START_WINDOW`."""
    ok = sum(m.t_peak_s < START_WINDOW for m in cases.values())
    times = ", ".join(f"{m.t_peak_s:.2f}" for m in cases.values())
    return grade_count(ok, len(cases)), f"peaks at t = {times} s"


def grade_regulation(cases: Mapping[str, CaseMetrics]) -> tuple[str, str]:
    """Final error below :data:`SETTLED` of the RMS error during the motion, every case."""
    ratios = [
        m.final_m / m.rms_motion_m if m.rms_motion_m > 0 else math.inf for m in cases.values()
    ]
    ok = sum(r < SETTLED for r in ratios)
    return grade_count(ok, len(ratios)), "final / RMS during motion = " + ", ".join(
        _g(r) for r in ratios
    )


def grade_stable(cases: Mapping[str, CaseMetrics]) -> tuple[str, str]:
    """Every case stable at every frozen pose (σ_d < 0); not analysed counts as not shown."""
    ok = sum(is_stable(m.sigma_max) is True for m in cases.values())
    sig = ", ".join(f"{m.sigma_max:+.2f}" for m in cases.values())
    return grade_count(ok, len(cases)), f"largest σ_d = {sig} s⁻¹"


def grade_identification(rms: Mapping[str, Mapping[str, float]]) -> tuple[str, str]:
    """``rms[mapping][model]``: eq. (10) and online J each lower the nominal J's RMS
    error by more than :data:`IMPROVED`, for every mapping."""
    ok, n, parts = 0, 0, []
    for mapping, by_model in rms.items():
        for model in ("eq10", "online"):
            ratio = by_model[model] / by_model["nominal"]
            n += 1
            ok += ratio < 1.0 - IMPROVED
            parts.append(f"{mapping} {model}/nominal RMS = {ratio:.3g}")
    return grade_count(ok, n), ", ".join(parts)


def verdicts_for(
    scope: str,
    cases: Mapping[str, CaseMetrics],
    below_pct: float,
    below_start_pct: float,
) -> list[Verdict]:
    """Claims 1–9 for one set-up (one l₂ and one reading) from its three cases."""
    c1, c2, ct = cases["set1_inverse"], cases["set2_inverse"], cases["set2_transpose"]
    graded = {
        "set1_peak": grade_peak(c1, needs_decay=False),
        "set2_peak": grade_peak(c2, needs_decay=True),
        "set2_beats_set1": grade_set2_beats_set1(c1, c2),
        "transpose_peak": grade_peak(ct, needs_decay=True),
        "transpose_below_inverse": grade_transpose_below(below_pct, below_start_pct),
        "inverse_near_singular": grade_near_singular(cases),
        "start_high": grade_start_high(cases),
        "regulation": grade_regulation(cases),
        "stable": grade_stable(cases),
    }
    return [Verdict(k, scope, v, ev) for k, (v, ev) in graded.items()]


def stability_label(sigma_max: float, unstable_s: float) -> str:
    """``"stable"`` only if σ_d < 0 at every frozen pose; else how long and how fast."""
    stable = is_stable(sigma_max)
    if stable is None:
        return "not analysed"
    if stable:
        return "stable"
    return f"unstable for {unstable_s:.2g} s (σ up to {sigma_max:+.2f} s⁻¹)"


__all__ = [
    "CLAIMS",
    "DOES_NOT",
    "PARTLY",
    "REPRODUCES",
    "VERDICTS",
    "CaseMetrics",
    "Claim",
    "Verdict",
    "grade_count",
    "grade_identification",
    "grade_near_singular",
    "grade_peak",
    "grade_regulation",
    "grade_set2_beats_set1",
    "grade_stable",
    "grade_start_high",
    "grade_transpose_below",
    "is_stable",
    "matches",
    "stability_label",
    "verdicts_for",
]
