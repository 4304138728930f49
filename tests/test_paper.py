"""The paper's section-6 study (taskspace.studies.paper): files, table, what the physics says."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from taskspace.errors import ParameterError
from taskspace.studies.paper import PAPER_CASES, TABLE_COLUMNS, run_paper_study

FIGURES = (
    "fig5_desired_x1",
    "fig6_desired_x2",
    "fig7_det_j",
    "fig8_error_set1_inverse",
    "fig9_error_set2_inverse",
    "fig10_inverse_vs_transpose",
)


@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_short")
    lines: list[str] = []
    study = run_paper_study(out, l2_values=(0.5,), duration=1.0, hold=0.2, progress=lines.append)
    return out, study, lines


@pytest.fixture(scope="module")
def full_study(tmp_path_factory):
    """The study as `taskspace paper` runs it (both l2 readings, 5 s motion), no figures."""
    return run_paper_study(tmp_path_factory.mktemp("paper_full"), figures=False)


def test_files_written(short_study):
    out, study, lines = short_study
    for name in FIGURES:
        path = out / f"{name}_l2_0.5m.png"
        assert path.is_file() and path.stat().st_size > 1000, path
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "paper_table.md").is_file() and (out / "paper_table.csv").is_file()
    assert all(f.parent == out for f in study.files)
    assert len(lines) == len(PAPER_CASES)  # one progress line per run


def test_table_columns_and_numbers(short_study):
    out, study, _ = short_study
    with (out / "paper_table.csv").open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == TABLE_COLUMNS
    assert len(rows) == 1 + len(PAPER_CASES)
    assert [r[1] for r in rows[1:]] == [c.key for c in PAPER_CASES]
    for row in study.rows:
        for name in ("peak_error_m", "rms_error_m", "final_error_m", "peak_voltage_v"):
            assert math.isfinite(getattr(row, name)), (row.case, name)
        assert 0.0 <= row.rms_error_m <= row.peak_error_m
        assert 0.0 <= row.saturated_pct <= 100.0
        assert row.status in ("ok", "saturated") or row.status.startswith("diverged")
    md = (out / "paper_table.md").read_text()
    assert "peak ‖e‖ [m]" in md and "set2_transpose" in md and "paper peak [m]" in md


def test_paper_gains_as_printed():
    gains = {c.key: (c.kp, c.ki, c.kd, c.mapping) for c in PAPER_CASES}
    assert gains["set1_inverse"] == (1000.0, 4000.0, 100.0, "inverse")
    assert gains["set2_inverse"] == (2000.0, 10000.0, 100.0, "inverse")
    assert gains["set2_transpose"] == (2000.0, 10000.0, 100.0, "transpose")


def test_runs_start_at_rest_on_the_path(full_study):
    for res in full_study.results.values():
        assert np.linalg.norm(res.error[0]) < 1e-9
        assert np.allclose(res.v[0], 0.0)


def test_set2_beats_set1_with_inverse(full_study):
    """Paper: the larger gains of set 2 reduce the J⁻¹ tracking error. True for both l2."""
    peak = {(r.l2_m, r.case): r.peak_error_m for r in full_study.rows}
    rms = {(r.l2_m, r.case): r.rms_error_m for r in full_study.rows}
    for l2 in (5.0, 0.5):
        assert peak[(l2, "set2_inverse")] < peak[(l2, "set1_inverse")]
        assert rms[(l2, "set2_inverse")] < rms[(l2, "set1_inverse")]


def test_transpose_vs_inverse_depends_on_l2(full_study):
    """Our finding (docs/paper.md): Jᵀ beats J⁻¹ by far for l2 = 5 m, not for 0.5 m."""
    peak = {(r.l2_m, r.case): r.peak_error_m for r in full_study.rows}
    assert peak[(5.0, "set2_transpose")] < 0.2 * peak[(5.0, "set2_inverse")]
    assert peak[(0.5, "set2_transpose")] > peak[(0.5, "set2_inverse")]


def test_no_run_reaches_the_papers_0p7_m(full_study):
    """The paper's ≈ 0.7 m start-up error for set 1 does not reproduce: ours stays < 0.1 m."""
    for row in full_study.rows:
        assert row.status == "ok"
        assert row.peak_error_m < 0.1


def test_comparisons(full_study):
    by_l2 = {c["l2_m"]: c for c in full_study.comparisons}
    assert set(by_l2) == {5.0, 0.5}
    assert by_l2[5.0]["transpose_below_inverse_pct"] > 90.0
    for c in by_l2.values():
        assert 0.0 <= c["transpose_below_inverse_pct"] <= 100.0


def test_empty_l2_refused(tmp_path):
    with pytest.raises(ParameterError, match="l2_values"):
        run_paper_study(tmp_path, l2_values=())


def test_fast_motion_saturates_and_a_singular_inverse_run_is_kept(tmp_path):
    """A 1 s motion on the 5 m arm: the rails saturate and set 1 with J⁻¹ drifts into the
    singularity (SingularJacobianError); the run is kept in the table, not raised."""
    study = run_paper_study(
        tmp_path, l2_values=(5.0,), duration=1.0, hold=0.5, cases=PAPER_CASES[:1], figures=False
    )
    (row,) = study.rows
    assert row.status.startswith("singular J at t = ")
    assert row.saturated_pct > 10.0
    assert len(study.results[(5.0, "set1_inverse")]) > 100
    assert (tmp_path / "paper_table.csv").is_file()
