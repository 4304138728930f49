"""A calibrated URDF the user can put back into the stack: the source file with new origins."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest
from lxml import etree
from test_identify_robust import load

import taskspace as ts
from taskspace.description.examples import example_urdf

ERRORS = (1e-3, np.deg2rad(0.1))


def calibrated(arm: ts.Arm, seed: int = 1) -> ts.Arm:
    true = arm.with_link_errors(std=ERRORS, seed=seed)
    rng = np.random.default_rng(seed + 1)
    q = np.array([arm.random_configuration(rng) for _ in range(60)])
    x = np.array([true.frame_placement(qk).translation for qk in q])
    return ts.identify.kinematics(arm, q, x).arm


def fk_gap(a: ts.Arm, b: ts.Arm, n: int = 30) -> float:
    rng = np.random.default_rng(0)
    gap = 0.0
    for _ in range(n):
        q = a.random_configuration(rng)
        diff = a.frame_placement(q).homogeneous - b.frame_placement(q).homogeneous
        gap = max(gap, float(np.abs(diff).max()))
    return gap


def without_origins(text: str, ee: str) -> bytes:
    """The URDF without joint origins and without the origins inside the ee link."""
    root = etree.fromstring(text.encode())
    for element in [*root.findall("joint"), *root.findall(f"link[@name='{ee}']/*")]:
        for origin in element.findall("origin"):
            element.remove(origin)
    return etree.tostring(root, method="c14n")


@pytest.fixture(scope="module")
def ur5_source() -> str:
    """The UR5 of example-robot-data with a ros2_control block and a comment added."""
    path, _, _ = example_urdf("ur5")
    text = path.read_text()
    extra = '<!-- keep me --><ros2_control name="ur5" type="system"><hardware/></ros2_control>'
    return text.replace("</robot>", extra + "</robot>")


def test_ur5_round_trip_keeps_meshes_and_everything_else(ur5_source: str, tmp_path) -> None:
    """Acceptance: mesh count unchanged, FK of the written file = the fit's to 1e-12."""
    _, _, dirs = example_urdf("ur5")
    arm = ts.Arm.from_urdf(ur5_source, "tool0", package_dirs=dirs)
    fit_arm = calibrated(arm)
    path = fit_arm.to_urdf(tmp_path / "ur5_calibrated.urdf")
    text = path.read_text()
    assert text.count("<mesh") == ur5_source.count("<mesh") == 14
    back = ts.Arm.from_urdf(path, "tool0", package_dirs=dirs)
    assert fk_gap(back, fit_arm) < 1e-12
    assert fk_gap(back, arm) > 1e-4  # the calibration is in the file
    # only joint origins differ: materials, limits, dynamics, comments, unknown tags are kept
    assert without_origins(text, "tool0") == without_origins(ur5_source, "tool0")
    # the ee frame moved, its link's body did not: dynamics are the model's
    q = arm.random_configuration(np.random.default_rng(1))
    np.testing.assert_allclose(back.mass_matrix(q), fit_arm.mass_matrix(q), atol=1e-12)
    assert "keep me" in text and "<ros2_control" in text
    # an unchanged arm writes its source back with the same joint origins
    same = arm.to_urdf(tmp_path / "ur5_same.urdf").read_text()
    assert etree.tostring(etree.fromstring(same.encode()), method="c14n") == etree.tostring(
        etree.fromstring(ur5_source.encode()), method="c14n"
    )


@pytest.mark.parametrize("name", ["talos", "kinova"])  # a locked gripper joint; continuous joints
def test_reduced_and_continuous_arms_round_trip(name: str, tmp_path) -> None:
    arm = load(name)
    dirs = arm.package_dirs
    fit_arm = calibrated(arm, seed=3)
    path = fit_arm.to_urdf(tmp_path / "calibrated.urdf")
    with warnings.catch_warnings():  # the Talos file's <mimic> tags on fixed joints are kept
        warnings.filterwarnings("ignore", "(?s).*is fixed: its <mimic>", ts.UrdfWarning)
        back = ts.Arm.from_urdf(path, arm.ee, package_dirs=dirs)
    assert fk_gap(back, fit_arm) < 1e-12
    assert path.read_text().count("<mesh") == arm.source_urdf.count("<mesh")
    q = arm.random_configuration(np.random.default_rng(1))
    np.testing.assert_allclose(back.mass_matrix(q), fit_arm.mass_matrix(q), atol=1e-12)


def test_a_tool_frame_becomes_a_fixed_joint(tmp_path) -> None:
    arm = ts.Arm.from_example("ur5").with_tool([0.0, 0.0, 0.12], name="probe")
    fit_arm = calibrated(arm, seed=5)
    path = fit_arm.to_urdf(tmp_path / "probe.urdf")
    back = ts.Arm.from_urdf(path, "probe", package_dirs=arm.package_dirs)
    assert fk_gap(back, fit_arm) < 1e-12
    assert '<joint name="probe_joint" type="fixed">' in path.read_text()


def test_generated_urdf_and_its_limits(tmp_path) -> None:
    arm = ts.Arm.from_example("ur5")
    generated = arm.to_urdf(tmp_path / "gen.urdf", keep_source=False).read_text()
    assert "<mesh" not in generated
    dh_arm = ts.DH.from_arm(arm).to_arm()
    with pytest.raises(ts.UrdfError, match="no source URDF"):
        dh_arm.to_urdf(tmp_path / "x.urdf", keep_source=True)
    changed = arm.copy()
    changed.model.effortLimit = changed.model.effortLimit * 0.5
    with pytest.warns(ts.UrdfWarning, match="effort limits"):
        changed.to_urdf(tmp_path / "limits.urdf")
    moved = copy.copy(arm)
    moved.source_model = None  # no source model: generated from the model
    assert "<mesh" not in moved.to_urdf(tmp_path / "moved.urdf").read_text()
    with pytest.raises(ts.UrdfError, match="does not exist"):
        arm.to_urdf(tmp_path / "missing" / "a.urdf")


def test_gravity_hint_follows_the_model(tmp_path) -> None:
    path, _, dirs = example_urdf("ur5")
    tilted = ts.Arm.from_urdf(path, "tool0", gravity=[0.0, -9.81, 0.0], package_dirs=dirs)
    text = tilted.to_urdf(tmp_path / "tilted.urdf").read_text()
    assert '<gravity xyz="0 -9.8100000000000005 0"/>' in text
    back = ts.Arm.from_urdf(tmp_path / "tilted.urdf", "tool0", package_dirs=dirs)
    np.testing.assert_array_equal(back.gravity_vector, [0.0, -9.81, 0.0])
    plain = ts.Arm.from_example("ur5").to_urdf(tmp_path / "plain.urdf").read_text()
    assert "<gravity" not in plain


def test_an_end_effector_on_a_moving_joint_cannot_take_an_offset(tmp_path) -> None:
    """ee = the last link itself: its fitted offset has no fixed joint to go into."""
    arm = ts.Arm.from_example("ur5", ee="wrist_3_link")
    fit_arm = calibrated(arm, seed=7)
    with pytest.raises(ts.UrdfError, match="not the child of a fixed joint"):
        fit_arm.to_urdf(tmp_path / "x.urdf")
    path = fit_arm.to_urdf(tmp_path / "generated.urdf", keep_source=False)
    back = ts.Arm.from_urdf(path, "wrist_3_link")
    assert fk_gap(back, fit_arm) < 1e-9
