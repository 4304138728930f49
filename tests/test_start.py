"""One start chooser (taskspace.start) and the joint-angle helpers (taskspace.joints)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import taskspace as ts
from taskspace.cli._paths import start_configuration as cli_start
from taskspace.errors import DimensionError
from taskspace.start import conditioning, dof_limits, inner_limits, start_configuration
from taskspace.studies.compare import JointSegmentPath, compare_mappings
from taskspace.studies.sweep_run import RunSpec, nominal_arm, start_and_path

ZOO = Path(__file__).resolve().parents[2] / "shared" / "urdf-zoo"
if not ZOO.is_dir():
    ZOO = Path("/work/shared/urdf-zoo")
IIWA = ZOO / "iiwa14_no_collision.urdf"
GEN3 = ZOO / "gen3_2f85.urdf"


def _load(path: Path, **kw: object) -> ts.Arm:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.errors.UrdfWarning)  # meshes are not shipped
        return ts.Arm.from_urdf(path, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def iiwa() -> ts.Arm:
    return _load(IIWA)


@pytest.fixture(scope="module")
def gen3() -> ts.Arm:
    return _load(GEN3, ee="gen3_end_effector_link")


def test_iiwa_start_is_well_conditioned_and_inside_the_limits(iiwa: ts.Arm) -> None:
    q = start_configuration(iiwa)
    assert conditioning(iiwa, iiwa.neutral()) < 1e-12  # straight up: singular
    assert conditioning(iiwa, q) > 0.1  # [m/rad]; the best of the candidates
    assert iiwa.manipulability(q) > 1e10 * iiwa.manipulability(iiwa.neutral())
    lo, hi = inner_limits(iiwa)
    theta = iiwa.angles(q)
    assert np.all(theta >= lo) and np.all(theta <= hi)
    np.testing.assert_array_equal(start_configuration(iiwa), q)  # deterministic


def test_override_and_a_good_neutral_is_kept(ur5) -> None:
    q = np.array([0.1, -1.0, 1.2, -1.5, -1.5, 0.2])
    np.testing.assert_array_equal(start_configuration(ur5, q), q)
    with pytest.raises(DimensionError):
        start_configuration(ur5, [0.0, 1.0])
    two = ts.Arm.two_link()  # the paper's start (section 6), not a search
    np.testing.assert_allclose(
        start_configuration(two), ts.trajectories.paper_two_link_start_q(1.0, 0.5)
    )


def test_gen3_continuous_joints(gen3: ts.Arm) -> None:
    assert (gen3.nq, gen3.nv) == (11, 7)
    q = start_configuration(gen3)
    assert q.shape == (11,)
    theta = gen3.angles(q)
    assert theta.shape == (7,)
    lo, hi = dof_limits(gen3)
    assert np.isinf(lo).sum() == 4  # four continuous joints
    assert np.all(theta > lo) and np.all(theta < hi)
    np.testing.assert_allclose(gen3.q_from_angles(theta), q, atol=1e-12)  # round trip
    for j in gen3.model.joints[1:]:
        if j.nq == 2:  # a valid (cos θ, sin θ) pair, θ = atan2
            c, s = q[j.idx_q], q[j.idx_q + 1]
            assert c * c + s * s == pytest.approx(1.0, abs=1e-12)
            assert theta[j.idx_v] == pytest.approx(np.arctan2(s, c), abs=1e-12)
    assert conditioning(gen3, q) > 0.05


def test_angles_helpers_on_a_revolute_arm_are_the_identity(ur5) -> None:
    q = np.array([0.3, -1.0, 1.2, -1.5, -1.5, 0.2])
    np.testing.assert_array_equal(ur5.angles(q), q)
    np.testing.assert_array_equal(ur5.q_from_angles(q), q)
    cont = ts.Arm.from_example("double_pendulum_continuous", task="xy")
    np.testing.assert_allclose(cont.q_from_angles([np.pi / 2, -np.pi]), [0, 1, -1, 0], atol=1e-15)
    with pytest.raises(DimensionError, match="one per degree of freedom"):
        cont.q_from_angles([0.1, 0.2, 0.3, 0.4])


def test_every_entry_point_starts_at_the_same_configuration(iiwa: ts.Arm) -> None:
    spec = RunSpec(arm=str(IIWA), mapping="dls", duration=0.01, trajectory="fixed")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.errors.UrdfWarning)
        model = nominal_arm(spec)
    q_sweep = start_and_path(spec, model)[0]
    q_cli = cli_start(iiwa)
    comp = compare_mappings(iiwa, mappings=["transpose"], duration=0.01, link_error_std=0.0)
    np.testing.assert_array_equal(q_sweep, q_cli)
    np.testing.assert_array_equal(comp.q0, q_cli)
    q_own = tuple(np.linspace(0.1, 0.7, 7))
    np.testing.assert_array_equal(start_and_path(RunSpec(arm=str(IIWA), q0=q_own), model)[0], q_own)
    assert RunSpec(q0=(0.1, 0.2)).run_id != RunSpec().run_id


def test_joint_segment_path_on_continuous_joints(gen3: ts.Arm) -> None:
    q0 = start_configuration(gen3)
    q1 = gen3.integrate(q0, np.r_[0.4, 0.0, -0.3, 0.2, 0.0, 0.0, 0.5])
    path = JointSegmentPath(gen3, q0, q1, 2.0)
    np.testing.assert_allclose(path.sample(1.0).x, gen3.task_position(q1), atol=1e-12)
    # ẋ = J q̇ against a finite difference of the path
    h = 1e-6
    fd = (path.sample(0.5 + h).x - path.sample(0.5 - h).x) / (2 * h)
    np.testing.assert_allclose(path.sample(0.5).xd, fd, atol=1e-6)


def test_compare_on_continuous_joints_does_not_crash() -> None:
    arm = ts.Arm.from_example("double_pendulum_continuous", task="xy")
    comp = compare_mappings(arm, mappings=["pinv", "transpose"], duration=0.2)
    for row in comp.rows:
        assert np.isfinite(row.peak_error) and np.isfinite(row.peak_joint_speed), row


def test_continuous_joint_run_in_angles(tmp_path: Path) -> None:
    """CSV and plot show θ with joint names; Result.angles() is atan2 of the (cos, sin) pair."""
    import csv

    arm = ts.Arm.from_example("double_pendulum_continuous", task="xy")
    q0 = arm.q_from_angles([2.5, -0.4])  # past π/2: cos < 0
    ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose", dt=1e-3))
    res = ts.simulate(ts.Plant(arm), ctrl, arm.task_position(q0), 0.05, 1e-3, q0=q0)
    theta = res.angles()
    assert theta.shape == (len(res), 2)
    np.testing.assert_allclose(theta[:, 0], np.arctan2(res.q[:, 1], res.q[:, 0]))
    np.testing.assert_allclose(theta[0], [2.5, -0.4], atol=1e-12)
    header = next(csv.reader(res.to_csv(tmp_path / "run.csv").open()))
    assert "angle.joint1 [rad]" in header and "angle.joint2 [rad]" in header
    fig = res.plot()
    labels = [t.get_text() for t in fig.axes[2].get_legend().get_texts()]
    assert labels == ["joint1 [rad]", "joint2 [rad]"]


@pytest.mark.slow
def test_compare_and_sweep_on_gen3_and_iiwa_urdf_files() -> None:
    """Continuous joints (Gen3, nq = 11) and a URDF file without a preset start (iiwa14)."""
    from taskspace.studies.sweep import sweep
    from taskspace.verdict import STATUSES

    for path, ee in ((GEN3, "gen3_end_effector_link"), (IIWA, None)):
        arm = _load(path, ee=ee)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            comp = compare_mappings(arm, mappings=["dls"], duration=3.0)
        assert conditioning(arm, comp.q0) > 0.05  # not the singular straight-up neutral
        for row in comp.rows:
            assert row.status in STATUSES and row.status != "diverged", row
            assert row.final_error < 0.05, row
        specs = [
            RunSpec(arm=str(path), ee=ee, mapping="dls", duration=0.5, link_error=e)
            for e in (0.0, 0.02)
        ]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = sweep(specs, scheduler="serial", out=None)
        for row in res.rows:
            assert row["status"] in STATUSES and not row["diverged"], row
            assert row["max_error"] < 0.05, row
