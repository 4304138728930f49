"""The paper's section-6 study: verdicts follow from numbers, the linearisation predicts the
simulation, the readings and identification runs do what they say, docs cannot drift."""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import taskspace as ts
from taskspace.errors import ParameterError
from taskspace.studies import paper_verdicts as pv
from taskspace.studies.paper import TABLE_COLUMNS, case_metrics, run_paper_study
from taskspace.studies.paper_report import docs_block, report_markdown, update_docs
from taskspace.studies.paper_runs import (
    PAPER_CASES,
    RunSpec,
    VoltageIsU,
    _arms,
    identify_eq10,
    make_controller,
    run_spec,
)
from taskspace.studies.paper_stability import loop_matrices, zero_order_hold
from taskspace.trajectories import paper_two_link, two_link_ik

DOCS = Path(__file__).resolve().parents[1] / "docs" / "paper.md"


def metrics(**kw: float) -> pv.CaseMetrics:
    base = dict(
        peak_m=0.7,
        t_peak_s=0.3,
        rms_motion_m=0.1,
        final_m=1e-6,
        offset_peak_m=0.8,
        sigma_max=-1.0,
        det_at_peak=0.0,
        paper_peak_m=0.7,
    )
    base.update(kw)
    return pv.CaseMetrics(**base)


# ----------------------------------------------------------------- verdicts from numbers
def test_matches_is_a_factor_of_two():
    assert pv.matches(1.4, 0.7) and pv.matches(0.35, 0.7)
    assert not pv.matches(1.41, 0.7) and not pv.matches(0.34, 0.7)
    assert not pv.matches(0.0, 0.7) and not pv.matches(math.nan, 0.7)


def test_grade_count_branches():
    assert pv.grade_count(3, 3) == pv.REPRODUCES
    assert pv.grade_count(1, 3) == pv.PARTLY
    assert pv.grade_count(0, 3) == pv.DOES_NOT
    assert pv.grade_count(0, 0) == pv.DOES_NOT


def test_grade_peak_branches():
    ok = metrics()
    assert pv.grade_peak(ok, needs_decay=True)[0] == pv.REPRODUCES
    late = metrics(t_peak_s=4.9)  # magnitude right, at the wrong time
    assert pv.grade_peak(late, needs_decay=False)[0] == pv.PARTLY
    small = metrics(peak_m=0.02)  # at the start, 35 times too small
    assert pv.grade_peak(small, needs_decay=False)[0] == pv.PARTLY
    assert pv.grade_peak(metrics(peak_m=0.02, t_peak_s=3.0), needs_decay=False)[0] == pv.DOES_NOT
    unstable = metrics(sigma_max=0.26)
    verdict, evidence = pv.grade_peak(unstable, needs_decay=True)
    assert verdict == pv.PARTLY and "+0.26" in evidence
    assert pv.grade_peak(unstable, needs_decay=False)[0] == pv.REPRODUCES
    assert "0.7 m" in pv.grade_peak(ok, needs_decay=False)[1]


@pytest.mark.parametrize("seed", range(20))
def test_a_loop_unstable_anywhere_is_never_called_stable(seed):
    rng = np.random.default_rng(seed)
    sigmas = rng.normal(-0.5, 1.0, 3)
    cases = {c.key: metrics(sigma_max=float(s)) for c, s in zip(PAPER_CASES, sigmas, strict=True)}
    verdict, _evidence = pv.grade_stable(cases)
    if (sigmas >= 0).any():
        assert verdict != pv.REPRODUCES
    else:
        assert verdict == pv.REPRODUCES
    assert verdict == (pv.DOES_NOT if (sigmas >= 0).all() else verdict)
    for s in sigmas:
        label = pv.stability_label(float(s), 1.0)
        assert (label == "stable") == (s < 0)
    assert pv.stability_label(math.nan, math.nan) == "not analysed"
    assert pv.is_stable(0.0) is False


def test_grade_set2_beats_set1_needs_the_offset_run_too():
    s1, s2 = metrics(peak_m=0.1, offset_peak_m=0.125), metrics(peak_m=0.01, offset_peak_m=0.27)
    assert pv.grade_set2_beats_set1(s1, s2)[0] == pv.PARTLY  # fragile: worse from q0 + 0.01
    assert pv.grade_set2_beats_set1(s1, s2._replace(offset_peak_m=0.1))[0] == pv.REPRODUCES
    assert pv.grade_set2_beats_set1(s2, s1)[0] == pv.PARTLY
    worse = s2._replace(peak_m=0.2)
    assert pv.grade_set2_beats_set1(s1, worse)[0] == pv.DOES_NOT


def test_grade_transpose_below_and_near_singular():
    assert pv.grade_transpose_below(99.0, 99.0)[0] == pv.REPRODUCES
    assert pv.grade_transpose_below(51.0, 20.0)[0] == pv.PARTLY
    assert pv.grade_transpose_below(40.0, 50.0)[0] == pv.DOES_NOT
    near, far = metrics(det_at_peak=0.04), metrics(det_at_peak=0.96)
    got = pv.grade_near_singular({"set1_inverse": near, "set2_inverse": far})
    assert got[0] == pv.PARTLY and "set 1 peak 4 %" in got[1] and "set 2 peak 96 %" in got[1]
    assert pv.grade_near_singular({"set1_inverse": far, "set2_inverse": far})[0] == pv.DOES_NOT


def test_grade_regulation_start_and_identification():
    settled = {k: metrics(final_m=1e-5, rms_motion_m=0.01) for k in ("a", "b")}
    assert pv.grade_regulation(settled)[0] == pv.REPRODUCES
    settled["b"] = metrics(final_m=0.01, rms_motion_m=0.01)
    assert pv.grade_regulation(settled)[0] == pv.PARTLY
    assert pv.grade_start_high({"a": metrics(t_peak_s=1.2)})[0] == pv.DOES_NOT
    rms = {"inverse": {"nominal": 1.0, "eq10": 0.5, "online": 0.6}}
    assert pv.grade_identification(rms)[0] == pv.REPRODUCES
    rms["transpose"] = {"nominal": 1.0, "eq10": 0.99, "online": 0.95}
    assert pv.grade_identification(rms)[0] == pv.PARTLY
    del rms["inverse"]
    assert pv.grade_identification(rms)[0] == pv.DOES_NOT


# ----------------------------------------------------------------- linearisation vs simulation
def test_zero_order_hold_scalar():
    a, b, dt = -3.0, 2.0, 0.01
    Phi, Gam = zero_order_hold(np.array([[a]]), np.array([[b]]), dt)
    assert Phi[0, 0] == pytest.approx(math.exp(a * dt), rel=1e-12)
    assert Gam[0, 0] == pytest.approx((math.exp(a * dt) - 1.0) * b / a, rel=1e-10)


@pytest.mark.parametrize(
    "l2, case, reading, t_pose, windows",
    [
        (0.5, "set2_transpose", "g_model", 0.0, (1.0, 3.5)),  # σ_d ≈ +0.9 s⁻¹
        (5.0, "set2_inverse", "g_model", 0.0, (1.0, 3.5)),  # σ_d ≈ +0.35 s⁻¹
        # no g(q): the integral holds the arm (the equilibrium must be found off the rails)
        (5.0, "set2_transpose", "nog_model", 5.0, (0.6, 1.2)),  # σ_d ≈ −6.8 s⁻¹
    ],
)
def test_frozen_pose_rate_predicts_the_simulated_growth(l2, case, reading, t_pose, windows):
    """Held at a pose of the path, a small offset grows (or decays) like e^{σ_d t}."""
    spec = RunSpec(l2, case, reading, "exact", 0.0, 5.0, 1.0, 1e-3)
    arm = _arms(spec)[0]
    plant = ts.Plant(arm, [ts.DCMotor.paper_default()] * 2)
    x_d = paper_two_link(1.0, l2, 5.0).sample(t_pose).x
    q_star = two_link_ik(x_d, 1.0, l2)
    M, _ = loop_matrices(plant, *make_controller(arm, spec), q_star, 1e-3)
    sigma = math.log(np.max(np.abs(np.linalg.eigvals(M)))) / 1e-3
    assert abs(sigma) > 0.2
    a, b = windows
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.SimulationWarning)
        res = ts.simulate(plant, make_controller(arm, spec)[0], x_d, b + 0.5, 1e-3, q_star + 1e-4)
    early = res.error_norm[(res.t >= a) & (res.t < a + 0.5)].max()
    late = res.error_norm[(res.t >= b) & (res.t < b + 0.5)].max()
    measured = math.log(late / early) / (b - a)
    assert measured == pytest.approx(sigma, rel=0.15)


# ----------------------------------------------------------------- readings, identification
def test_voltage_is_u_applies_the_joint_law_as_volts():
    arm = ts.Arm.two_link(l2=5.0)
    spec = RunSpec(5.0, "set2_transpose", "g_u", "exact", 0.0, 1.0, 0.0, 1e-3)
    runner, ctrl = make_controller(arm, spec)
    assert isinstance(runner, VoltageIsU) and ctrl.gravity
    plant = ts.Plant(arm, ts.DCMotor.paper_default())
    runner.reset(plant)
    q = np.array([0.3, 0.8])
    x = arm.task_position(q) + np.array([0.01, -0.02])
    ref = ts.trajectories.Reference(x, np.zeros(2), np.zeros(2))
    meas = ts.Measurement(0.0, q, np.zeros(2), arm.task_position(q))
    volts = runner.step(meas, ref, 1e-3)
    J = arm.jacobian(q)
    e = x - arm.task_position(q)
    expected = J.T @ (2000.0 * e + 10000.0 * 1e-3 * e) + arm.gravity(q)
    np.testing.assert_allclose(volts, expected, rtol=1e-9)
    assert runner.output == "voltage"


def test_eq10_recovers_the_true_lengths():
    fit = identify_eq10(1.0, 5.0, 5.0, (1.03, 0.98), noise=1e-3, seed=3)
    np.testing.assert_allclose(fit.parameters, [1.03, 4.9], atol=4 * fit.std_errors.max())
    assert fit.std_errors.max() < 2e-3


def test_online_estimator_in_the_loop_converges():
    spec = RunSpec(5.0, "set2_transpose", "g_model", "online", 0.0, 1.0, 0.2, 1e-3)
    out = run_spec(spec)
    t, lengths = out.online
    assert t.size >= 20 and out.status == "ok"
    np.testing.assert_allclose(lengths[0], [1.0, 5.0])  # starts from the nominal lengths
    np.testing.assert_allclose(lengths[-1], [1.03, 4.9], atol=3e-3)


def test_bad_arguments(tmp_path):
    with pytest.raises(ParameterError, match="l2_values"):
        run_paper_study(tmp_path, l2_values=())
    with pytest.raises(ParameterError, match="unknown reading"):
        run_paper_study(tmp_path, readings=("fig9",))
    with pytest.raises(ParameterError, match="workers"):
        run_paper_study(tmp_path, l2_values=(0.5,), duration=0.2, hold=0.0, workers=0)


# ----------------------------------------------------------------- the study, quick
@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_quick")
    lines: list[str] = []
    study = run_paper_study(
        out,
        l2_values=(5.0,),
        duration=0.5,
        hold=0.1,
        readings=("nog_u", "g_model"),
        stability_step=0.25,
        progress=lines.append,
    )
    return out, study, lines


@pytest.mark.slow
def test_quick_study_files_and_table(quick):
    out, study, lines = quick
    n_runs = 2 * 3 * 2 + 2 * 3 * 2  # readings × cases × starts + identification
    assert len(study.rows) == n_runs == len(lines)
    for f in study.files:
        assert f.parent == out and f.stat().st_size > 500
    pngs = [f for f in study.files if f.suffix == ".png"]
    assert len(pngs) == 7 and all(f.read_bytes()[:4] == b"\x89PNG" for f in pngs)
    with (out / "paper_table.csv").open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == TABLE_COLUMNS and len(rows) == 1 + n_runs
    assert {r[4] for r in rows[1:]} == {"exact", "nominal", "eq10", "online"}
    assert {r[5] for r in rows[1:]} == {"path", "q0+0.01rad"}
    md = (out / "paper_table.md").read_text()
    assert md == report_markdown(study)
    for text in ("Identification", "σ_d max", "peak from offset", "Which reading"):
        assert text in md


@pytest.mark.slow
def test_quick_study_verdicts_follow_from_its_numbers(quick):
    _, study, _ = quick
    for row in study.rows:
        if row.start == "path":
            assert (row.stability == "stable") == (row.sigma_max_per_s < 0), row
            assert row.sigma_max_per_s == pytest.approx(
                study.outputs[_key(row)].stability.sigma_d.max()
            )
        else:
            assert row.stability == "not analysed" and math.isnan(row.sigma_max_per_s)
        assert row.status == "ok" or row.status.startswith(("diverged", "singular"))
    stable = [v for v in study.verdicts if v.claim == "stable"]
    assert len(stable) == 2
    for v in stable:
        reading = "nog_u" if "V = u" in v.scope else "g_model"
        sig = [r.sigma_max_per_s for r in study.rows if r.reading == reading and _path(r)]
        assert (v.verdict == pv.REPRODUCES) == all(s < 0 for s in sig)
    for v in study.verdicts:
        assert v.verdict in pv.VERDICTS
        if v.claim == "set1_peak":
            reading = "nog_u" if "V = u" in v.scope else "g_model"
            m = case_metrics(
                study.outputs,
                f"l2_5m/{reading}/set1_inverse/exact/path",
                f"l2_5m/{reading}/set1_inverse/exact/offset0.01",
            )
            assert v.verdict == pv.grade_peak(m, needs_decay=False)[0]
    assert sum(v.claim == "identification" for v in study.verdicts) == 1


def _path(row) -> bool:
    return row.start == "path" and row.model == "exact"


def _key(row) -> str:
    return f"l2_{row.l2_m:g}m/{row.reading}/{row.case}/{row.model}/path"


@pytest.mark.slow
def test_update_docs_rewrites_only_the_block(tmp_path, quick):
    _, study, _ = quick
    page = tmp_path / "page.md"
    page.write_text("# Title\n\nprose\n\n<!-- no block -->\n")
    with pytest.raises(ParameterError, match="generated block"):
        update_docs(page, study)
    from taskspace.studies.paper_report import BEGIN, END

    page.write_text(f"# Title\n\n{BEGIN}\nold\n{END}\n\nafter\n")
    update_docs(page, study)
    text = page.read_text()
    assert text.startswith("# Title\n\n") and text.endswith(f"{END}\n\nafter\n")
    assert docs_block(page) == report_markdown(study, "img/paper")


# ----------------------------------------------------------------- docs/paper.md = the study
@pytest.mark.slow
@pytest.mark.timeout(1800)  # the whole study: under a minute on 2 idle cores, ~8 min loaded
def test_docs_page_is_the_studys_output(tmp_path):
    """docs/paper.md's generated block is what `taskspace paper` computes today."""
    study = run_paper_study(tmp_path, figures=False, workers=2)
    assert docs_block(DOCS) == report_markdown(study, "img/paper"), (
        "docs/paper.md is stale: run `taskspace paper --out docs/img/paper --docs docs/paper.md`"
    )


def test_expm_matches_scipy():
    from scipy.linalg import expm

    from taskspace.studies.paper_stability import _expm

    rng = np.random.default_rng(0)
    for scale in (1e-3, 0.3, 5.0, 400.0):
        X = rng.normal(size=(8, 8)) * scale / 8
        np.testing.assert_allclose(
            _expm(X), expm(X), rtol=1e-10, atol=1e-12 * np.abs(expm(X)).max()
        )
