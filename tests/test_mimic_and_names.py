"""URDF <mimic> joints honoured (kinematics, dynamics, plant) and a link and a joint that
share a name (SO-ARM100's ``gripper``) loaded with the link as end effector."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.description import load

needs_mimic = pytest.mark.skipif(
    not load.PIN_HAS_MIMIC, reason=f"pin {pin.__version__} builds no mimic joints"
)

MULTIPLIER, OFFSET = -2.0, 0.01


def gripper_urdf(
    mimic: str = f'<mimic joint="finger_left" multiplier="{MULTIPLIER}" offset="{OFFSET}"/>',
) -> str:
    """A pitching arm with two prismatic fingers; the right one mimics the left."""
    inertia = '<inertia ixx="{0}" iyy="{0}" izz="{0}" ixy="0" ixz="0" iyz="0"/>'
    return f"""<robot name="grip">
  <link name="base"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>{inertia.format(0.01)}
    </inertial></link>
  <joint name="finger_left" type="prismatic"><parent link="arm"/><child link="left"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.1" effort="10" velocity="1"/></joint>
  <link name="left"><inertial><mass value="0.2"/>{inertia.format(1e-4)}</inertial></link>
  <joint name="finger_right" type="prismatic"><parent link="arm"/><child link="right"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.3" upper="0.3" effort="10" velocity="1"/>
    {mimic}</joint>
  <link name="right"><inertial><mass value="0.3"/>{inertia.format(1e-4)}</inertial></link>
</robot>"""


@needs_mimic
def test_mimic_finger_moves_as_the_urdf_says() -> None:
    arm = ts.Arm.from_urdf(gripper_urdf(), ee="right")
    assert arm.nq == arm.nv == 2 and arm.joint_names == ["shoulder", "finger_left"]
    model, data = arm.model, arm.model.createData()
    for q in ([0.0, 0.0], [0.3, 0.02], [-1.1, -0.05]):
        pin.forwardKinematics(model, data, np.array(q))
        pin.updateFramePlacements(model, data)
        arm_frame = data.oMf[model.getFrameId("arm")]
        right = arm_frame.actInv(data.oMf[model.getFrameId("right")]).translation
        left = arm_frame.actInv(data.oMf[model.getFrameId("left")]).translation
        np.testing.assert_allclose(left, [0.4, 0.0, q[1]], atol=1e-12)
        np.testing.assert_allclose(right, [0.4, 0.0, MULTIPLIER * q[1] + OFFSET], atol=1e-12)
        np.testing.assert_allclose(arm.task_position(q), data.oMf[arm.ee_id].translation)


@needs_mimic
def test_mimic_dynamics_equal_the_constrained_full_model() -> None:
    """q̈ = (SᵀMS)⁻¹ Sᵀ(τ_full - b(q_full, v_full)), S = ∂q_full/∂q, on the 3-joint model."""
    arm = ts.Arm.from_urdf(gripper_urdf(), ee="right")
    full = pin.buildModelFromXML(gripper_urdf())  # the follower as an independent joint
    fd = full.createData()
    S = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, MULTIPLIER]])
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v, tau = rng.normal(size=2) * [1, 0.05], rng.normal(size=2), rng.normal(size=2)
        qf, vf = S @ q + [0, 0, OFFSET], S @ v
        M = pin.crba(full, fd, qf)
        M = np.triu(M) + np.triu(M, 1).T
        b = pin.rnea(full, fd, qf, vf, np.zeros(3))
        expected = np.linalg.solve(S.T @ M @ S, tau - S.T @ b)
        np.testing.assert_allclose(arm.forward_dynamics(q, v, tau), expected, rtol=1e-10)
        np.testing.assert_allclose(arm.mass_matrix(q), S.T @ M @ S, rtol=1e-12)


@needs_mimic
def test_mimic_plant_conserves_energy_and_obeys_stops() -> None:
    arm = ts.Arm.from_urdf(gripper_urdf(), ee="right")
    plant = ts.Plant(arm, stops=False)  # the fingers fall freely along gravity
    s = plant.stepper(1e-4, 10)
    s.set_state(plant.state0([0.5, 0.0]))
    energies, qs = [], []
    for _ in range(800):
        s.advance(np.zeros(2))
        qs.append(s.q.copy())
        energies.append(plant.energy(s.state()))
    qs_arr, e = np.array(qs), np.array(energies)
    assert np.abs(qs_arr[:, 0]).max() > 0.4  # it swings
    assert np.ptp(e) < 1e-4 * (1.0 + abs(e[0]))  # no damping, no stops: E constant
    plant = ts.Plant(arm)
    s = plant.stepper(1e-4, 10)
    s.set_state(plant.state0([0.5, 0.0]))
    for _ in range(300):
        s.advance(np.array([0.0, 5.0]))  # push the leader finger onto its upper stop
    assert 0.1 - 1e-3 <= s.q[1] <= 0.1 + 1e-3


def test_mimic_of_itself_is_an_error_and_of_nothing_a_warning() -> None:
    with pytest.raises(ts.UrdfError, match="mimics itself"):
        ts.Arm.from_urdf(gripper_urdf('<mimic joint="finger_right"/>'), ee="right")
    with pytest.warns(ts.UrdfWarning, match="nowhere"):  # urdfdom ignores such a mimic
        arm = ts.Arm.from_urdf(gripper_urdf('<mimic joint="nowhere"/>'), ee="right")
    assert arm.joint_names == ["shoulder", "finger_right"]


def test_mimic_of_a_fixed_joint_is_an_error() -> None:
    text = gripper_urdf().replace(
        '<joint name="finger_left" type="prismatic">', '<joint name="finger_left" type="fixed">'
    )
    with pytest.raises(ts.UrdfError, match="fixed"):
        ts.Arm.from_urdf(text, ee="right")


@needs_mimic
def test_locking_the_leader_locks_its_mimic() -> None:
    arm = ts.Arm.from_urdf(gripper_urdf(), ee="right", lock_joints={"finger_left": 0.03})
    assert arm.joint_names == ["shoulder"]
    np.testing.assert_allclose(
        arm.task_position([0.0]), [0.4, 0.0, MULTIPLIER * 0.03 + OFFSET], atol=1e-12
    )


def test_a_pinocchio_without_mimic_joints_refuses_a_mimic_by_name(monkeypatch) -> None:
    """pin 3.3's parser has no mimic option: a moving follower is refused, never freed."""
    fixed = gripper_urdf("").replace(
        '<joint name="finger_right" type="prismatic">',
        '<joint name="finger_right" type="fixed"><mimic joint="finger_left"/>',
    )
    with pytest.warns(ts.UrdfWarning, match="is fixed: its <mimic>"):
        expected = ts.Arm.from_urdf(fixed, ee="right").joint_names  # with this pin's parser
    monkeypatch.setattr(load, "PIN_HAS_MIMIC", False)
    with pytest.raises(
        ts.UrdfError, match=r"'finger_right' mimics 'finger_left'.*has no mimic joints.*lock both"
    ):
        ts.Arm.from_urdf(gripper_urdf(), ee="right")
    arm = ts.Arm.from_urdf(gripper_urdf(), ee="right", lock_joints=["finger_right", "finger_left"])
    assert arm.joint_names == ["shoulder"]
    with pytest.warns(ts.UrdfWarning, match="is fixed: its <mimic>"):
        assert ts.Arm.from_urdf(fixed, ee="right").joint_names == expected


SAME_NAME = """<robot name="samename">
  <link name="base"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <link name="upper"><inertial><origin xyz="0.15 0 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="gripper"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/>
  </joint>
  <link name="gripper"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="gripper" type="revolute"><parent link="gripper"/><child link="jaw"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="5"/>
  </joint>
  <link name="jaw"><inertial><origin xyz="0.05 0 0"/><mass value="0.1"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>"""


def test_link_and_joint_of_the_same_name_load_with_the_link_as_end_effector() -> None:
    arm = ts.Arm.from_urdf(SAME_NAME, ee="gripper")
    assert arm.joint_names == ["shoulder", "elbow"]  # the jaw joint 'gripper' is locked
    assert arm.model.frames[arm.ee_id].type == pin.BODY
    for q1, q2 in ((0.0, 0.0), (0.7, -0.4)):  # the link 'gripper' sits on the elbow axis
        np.testing.assert_allclose(
            arm.task_position([q1, q2]), [0.3 * np.cos(q1), 0.3 * np.sin(q1), 0.0], atol=1e-12
        )
    # the locked jaw's mass rides on the gripper link: M(q) has the 3-link value
    whole = ts.Arm.from_urdf(SAME_NAME, ee="jaw")
    assert whole.joint_names == ["shoulder", "elbow", "gripper"]
    np.testing.assert_allclose(
        arm.mass_matrix([0.0, 0.3]), whole.mass_matrix([0.0, 0.3, 0.0])[:2, :2], rtol=1e-12
    )


def test_gripper_pinocchio_cannot_build_loads_locked_and_refuses_to_move() -> None:
    """Kinova Gen3 + Robotiq 2F-85: Pinocchio cannot build its finger mimics (closed chain);
    the arm loads with the gripper locked, and a finger end effector is a clear error."""
    path = Path(__file__).resolve().parents[2] / "shared" / "urdf-zoo" / "gen3_2f85.urdf"
    path = path if path.is_file() else Path("/work/shared/urdf-zoo/gen3_2f85.urdf")
    if not path.is_file():
        pytest.skip("urdf-zoo not available")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its meshes are not shipped
        arm = ts.Arm.from_urdf(path)
        assert arm.nv == 7 and all(n.startswith("gen3_joint_") for n in arm.joint_names)
        with pytest.raises(ts.UrdfError, match=r"cannot build it as a mimic joint.*lock both"):
            ts.Arm.from_urdf(path, ee="gen3_robotiq_85_left_finger_tip_link")
