"""The mappings side by side (taskspace.studies.compare)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taskspace.errors import ParameterError
from taskspace.studies.compare import (
    COLUMNS,
    MAPPINGS,
    compare_mappings,
    near_singular_configuration,
    near_singular_path,
)


@pytest.fixture(scope="module")
def panda():
    return compare_mappings("panda", "position", duration=1.0)


def test_panda_position_rows(panda):
    assert [r.mapping for r in panda.rows] == list(MAPPINGS)
    rows = {r.mapping: r for r in panda.rows}
    assert rows["inverse"].status.startswith("refused")
    assert "square" in rows["inverse"].status
    assert "inverse" not in panda.results
    for name in ("pinv", "dls", "transpose"):
        r = rows[name]
        # out and back in 1 s is faster than panda's 2.175 rad/s: the controller brakes
        assert r.status in ("ok", "limited"), r.message
        if r.status == "limited":
            assert "panda_joint" in r.message and "% of the run" in r.message
        for field in COLUMNS[1:-2]:
            assert math.isfinite(getattr(r, field)), (name, field)
        assert 0.0 < r.rms_error <= r.peak_error < 0.2
        assert r.us_per_step > 0.0
        assert r.peak_joint_speed > 0.0
    assert panda.task == "position (3×7)"


def test_path_comes_near_the_singularity(panda_position, panda):
    arm = panda_position
    w0, w_near = arm.manipulability(panda.q0), arm.manipulability(panda.q_near)
    assert 0.1 * w0 <= w_near < 0.5 * w0
    for res in panda.results.values():
        assert res.manipulability.min() < 0.5 * w0


def test_near_singular_configuration_does_not_cross(ur5):
    arm = ur5
    q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.5708, 0.0])
    q_near = near_singular_configuration(arm, q0, singular_fraction=0.1)
    w0 = arm.manipulability(q0)
    ws = [arm.manipulability(q0 + s * (q_near - q0)) for s in np.linspace(0, 1, 41)]
    assert min(ws) >= 0.1 * w0 * 0.999
    assert arm.manipulability(q_near) < 0.3 * w0
    assert np.count_nonzero(q_near != q0) == 1  # one joint moved


def test_path_starts_on_the_true_arm(ur5):
    model = ur5
    true_arm = model.with_link_errors(std=(0.005, 0.005), seed=3)
    q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.5708, 0.0])
    q1 = q0 + np.array([0, 0, -1.0, 0, 0, 0])
    path = near_singular_path(true_arm, q0, q1, 2.0)
    np.testing.assert_allclose(path.sample(0.0).x, true_arm.task_position(q0), atol=1e-12)
    np.testing.assert_allclose(path.sample(1.0).x, true_arm.task_position(q1), atol=1e-12)
    np.testing.assert_allclose(path.sample(2.0).x, true_arm.task_position(q0), atol=1e-12)


def test_ur5_pose_all_four_run():
    comp = compare_mappings("ur5", "pose", duration=0.5)
    assert comp.task == "pose (6×6)"
    for r in comp.rows:
        assert r.status in ("ok", "limited", "saturated", "not converged"), (r.mapping, r.message)
        assert r.status != "ok" or r.final_error < 0.05 * max(r.peak_error, 0.02), r.message
        assert math.isfinite(r.peak_error)
    md = comp.to_markdown()
    for name in MAPPINGS:
        assert f"| {name} |" in md


def test_without_limits_the_fast_path_breaks_them(panda):
    """The same run with limits=False: panda's limits are exceeded, and it is not ok."""
    free = compare_mappings("panda", "position", ("dls",), duration=1.0, limits=False)
    row = free.rows[0]
    limited = {r.mapping: r for r in panda.rows}["dls"]
    assert row.peak_joint_speed > 1.1 * 2.175 > limited.peak_joint_speed / 1.1
    assert row.status in ("overspeed", "limit violated"), row.message  # either is first
    assert "limit" in row.message and row.mapping in free.results
    assert free.results["dls"].verdict().details["limits"]["speed_ratio"].max() > 1.1


def test_link_errors_change_the_outcome():
    exact = compare_mappings("panda", mappings=("transpose",), duration=0.5, link_error_std=0.0)
    perturbed = compare_mappings("panda", mappings=("transpose",), duration=0.5)
    assert exact.rows[0].peak_error != perturbed.rows[0].peak_error


def test_empty_mappings_refused():
    with pytest.raises(ParameterError, match="mappings"):
        compare_mappings("panda", mappings=())


def test_joint_segment_path_velocity_is_the_true_arm_twist(ur5_pose):
    """ẋ = J q̇ (angular rows: ω) and ẍ match finite differences of the path (pose task)."""
    arm = ur5_pose
    q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.5708, 0.0])
    path = near_singular_path(arm, q0, q0 + np.array([0, 0, -1.0, 0.5, 0, 0]), 2.0)
    h = 1e-5
    for t in (0.3, 0.7, 1.4):
        ref, a, b = path.sample(t), path.sample(t - h), path.sample(t + h)
        # position rows: plain derivative; angular rows: ω from log₃(R(t+h) R(t−h)ᵀ)/(2h)
        fd = arm.task_difference(b.x, a.x) / (2 * h)
        np.testing.assert_allclose(ref.xd, fd, atol=1e-6)
        np.testing.assert_allclose(ref.xdd, (b.xd - a.xd) / (2 * h), atol=1e-4)
