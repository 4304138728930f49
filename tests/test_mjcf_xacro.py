"""Arm.from_mjcf (same dynamics as the URDF it was written from) and xacro detection."""

from __future__ import annotations

import sys
import types
from pathlib import Path

import numpy as np
import pytest

import taskspace as ts
from taskspace.plants.mujoco import mjcf


def test_mjcf_written_from_a_urdf_arm_has_the_same_dynamics(tmp_path: Path) -> None:
    urdf_arm = ts.Arm.from_example("panda", ee="panda_hand").with_armature(np.full(7, 0.1))
    path = tmp_path / "panda.xml"
    path.write_text(mjcf(urdf_arm), encoding="utf-8")
    arm = ts.Arm.from_mjcf(path, ee="panda_joint7", task="position")
    assert (arm.nq, arm.nv) == (7, 7) and arm.joint_names == urdf_arm.joint_names
    np.testing.assert_array_equal(arm.model.armature, urdf_arm.model.armature)
    np.testing.assert_array_equal(arm.model.damping, urdf_arm.model.damping)
    np.testing.assert_array_equal(arm.model.lowerPositionLimit, urdf_arm.model.lowerPositionLimit)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, v = urdf_arm.random_configuration(rng), rng.normal(size=7)
        np.testing.assert_allclose(arm.mass_matrix(q), urdf_arm.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(arm.gravity(q), urdf_arm.gravity(q), atol=1e-12)
        np.testing.assert_allclose(arm.rnea(q, v, v), urdf_arm.rnea(q, v, v), atol=1e-11)
        # the body frame of joint 7 is where the URDF arm's joint 7 is
        pin_data = urdf_arm.model.createData()
        import pinocchio as pin

        pin.forwardKinematics(urdf_arm.model, pin_data, q)
        np.testing.assert_allclose(arm.task_position(q), pin_data.oMi[7].translation, atol=1e-14)


def test_mjcf_gravity_and_errors(tmp_path: Path) -> None:
    two = ts.Arm.two_link()
    path = tmp_path / "two.xml"
    path.write_text(mjcf(two), encoding="utf-8")
    arm = ts.Arm.from_mjcf(path, task="xy")
    np.testing.assert_array_equal(arm.gravity_vector, two.gravity_vector)  # in the plane
    q = np.array([0.3, 0.9])
    np.testing.assert_allclose(arm.gravity(q), two.gravity(q), atol=1e-12)
    with pytest.raises(ts.UrdfError, match="no such file"):
        ts.Arm.from_mjcf(tmp_path / "missing.xml")
    (tmp_path / "robot.xml").write_text("<robot name='r'/>")
    with pytest.raises(ts.UrdfError, match="not <mujoco>"):
        ts.Arm.from_mjcf(tmp_path / "robot.xml")
    (tmp_path / "bad.xml").write_text("<mujoco><worldbody>")
    with pytest.raises(ts.UrdfError, match="not a readable MJCF"):
        ts.Arm.from_mjcf(tmp_path / "bad.xml")
    free = "<mujoco><worldbody><body name='b'><freejoint/><inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/></body></worldbody></mujoco>"  # noqa: E501
    (tmp_path / "free.xml").write_text(free)
    with pytest.raises(ts.UrdfError, match="free or ball joint"):
        ts.Arm.from_mjcf(tmp_path / "free.xml")


XACRO = """<?xml version="1.0"?>
<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="l" value="0.5"/>
  <link name="base"/>
</robot>
"""


def test_xacro_is_named_with_the_fix(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "xacrodoc", None)  # not installed
    for path in (tmp_path / "arm.urdf.xacro", tmp_path / "arm.urdf"):
        path.write_text(XACRO)
        with pytest.raises(ts.UrdfError, match=r"is a xacro file.*xacro arm\.urdf\.xacro"):
            ts.Arm.from_urdf(path)
    with pytest.raises(ts.UrdfError, match="this text is a xacro file"):
        ts.Arm.from_urdf(XACRO)


def test_commented_out_xacro_is_plain_urdf(tmp_path: Path) -> None:
    """Real URDFs (example-robot-data's Talos) keep ``<xacro:…>`` inside comments."""
    from taskspace.description.two_link import two_link_urdf

    text = two_link_urdf().replace("<link", '<!-- <xacro:include filename="x"/> -->\n  <link', 1)
    assert text.count("<xacro:") == 1
    (tmp_path / "arm.urdf").write_text(text)
    for source in (text, tmp_path / "arm.urdf"):
        assert ts.Arm.from_urdf(source).nq == 2
    # outside the comment it is xacro: refused as text, whether or not xacrodoc is installed
    with pytest.raises(ts.UrdfError, match=r"is a xacro file|xacro given as text"):
        ts.Arm.from_urdf(text.replace("<!-- <xacro", "<xacro").replace("/> -->", "/>"))


def test_xacro_is_expanded_by_xacrodoc_when_installed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A stand-in xacrodoc whose expansion is the two-link URDF: the arm loads from it."""
    from taskspace.description.two_link import two_link_urdf

    expanded = two_link_urdf(1.0, 0.5, 2.0, 1.0)
    seen: list[str] = []

    class XacroDoc:
        @classmethod
        def from_file(cls, path: str) -> XacroDoc:
            seen.append(path)
            return cls()

        def to_urdf_string(self) -> str:
            return expanded

    monkeypatch.setitem(sys.modules, "xacrodoc", types.SimpleNamespace(XacroDoc=XacroDoc))
    path = tmp_path / "two.urdf.xacro"
    path.write_text(XACRO)
    arm = ts.Arm.from_urdf(path, ee="tip", task="xy")
    assert seen == [str(path)] and arm.nv == 2
    ref = ts.Arm.from_urdf(expanded, ee="tip", task="xy")
    q = np.array([0.2, 0.4])
    np.testing.assert_array_equal(arm.mass_matrix(q), ref.mass_matrix(q))
