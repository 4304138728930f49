"""The arm: eqs. (6), (7), (13) of the paper, Pinocchio dynamics identities, finite differences."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.description.two_link import two_link_urdf
from taskspace.tasks import TaskRows

G = 9.81
RNG = np.random.default_rng(20261212)
EXAMPLE_ARMS = [
    "ur3",
    "ur5",
    "ur10",
    "panda",
    "so101",
    "double_pendulum",
    "double_pendulum_continuous",
]


def paper_x(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Eq. (6)."""
    return np.array(
        [l1 * np.cos(q[0]) + l2 * np.cos(q[0] + q[1]), l1 * np.sin(q[0]) + l2 * np.sin(q[0] + q[1])]
    )


def paper_jacobian(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Eq. (7)."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


@pytest.fixture(scope="module", params=[0.5, 5.0], ids=["l2=0.5", "l2=5"])
def two_link(request: pytest.FixtureRequest) -> ts.Arm:
    return ts.Arm.two_link(l1=1.0, l2=request.param, m1=2.0, m2=1.0)


@pytest.fixture(scope="module", params=EXAMPLE_ARMS)
def example_arm(request: pytest.FixtureRequest) -> ts.Arm:
    if request.param == "double_pendulum":  # its URDF gives revolute joints lower = upper = 0
        with pytest.warns(ts.UrdfWarning, match="lower = upper = 0"):
            return ts.Arm.from_example(request.param)
    return ts.Arm.from_example(request.param)


def test_two_link_kinematics_match_paper_eqs_6_7_13(two_link: ts.Arm) -> None:
    l1, l2 = 1.0, float(two_link.link_placements()[2].translation[0])
    for _ in range(50):
        q = RNG.uniform(-np.pi, np.pi, 2)
        np.testing.assert_allclose(two_link.task_position(q), paper_x(q, l1, l2), atol=1e-9)
        J = two_link.jacobian(q)
        np.testing.assert_allclose(J, paper_jacobian(q, l1, l2), atol=1e-9)
        det13 = l1 * l2 * (np.cos(q[0]) * np.sin(q[0] + q[1]) - np.sin(q[0]) * np.cos(q[0] + q[1]))
        assert np.linalg.det(J) == pytest.approx(det13, abs=1e-9)
        assert two_link.manipulability(q) == pytest.approx(abs(det13), abs=1e-9)


def test_two_link_gravity_is_uniform_rods_in_the_plane(two_link: ts.Arm) -> None:
    m1, m2, l1 = 2.0, 1.0, 1.0
    l2 = float(two_link.link_placements()[2].translation[0])
    for _ in range(20):
        q = RNG.uniform(-np.pi, np.pi, 2)
        c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
        g2 = G * m2 * l2 / 2 * c12
        g1 = G * (m1 / 2 + m2) * l1 * c1 + g2
        np.testing.assert_allclose(two_link.gravity(q), [g1, g2], atol=1e-9)


def test_two_link_mass_matrix_is_analytic(two_link: ts.Arm) -> None:
    m1, m2, l1, r = 2.0, 1.0, 1.0, 0.02
    l2 = float(two_link.link_placements()[2].translation[0])
    I1 = m1 * (3 * r**2 + l1**2) / 12
    I2 = m2 * (3 * r**2 + l2**2) / 12
    q = np.array([0.3, -1.1])
    c2 = np.cos(q[1])
    m22 = I2 + m2 * l2**2 / 4
    m12 = m22 + m2 * l1 * l2 / 2 * c2
    m11 = I1 + m1 * l1**2 / 4 + m2 * l1**2 + 2 * m12 - m22
    np.testing.assert_allclose(two_link.mass_matrix(q), [[m11, m12], [m12, m22]], atol=1e-9)


def _shipped_two_link() -> Path:
    """``taskspace.urdf/two_link.urdf`` as installed; the repository's ``urdf/`` (the source
    of that package data) when taskspace is imported from a source tree, where the
    ``taskspace.urdf`` -> ``urdf/`` mapping of pyproject.toml does not apply."""
    try:
        return Path(str(importlib.resources.files("taskspace.urdf") / "two_link.urdf"))
    except ModuleNotFoundError:
        return Path(ts.__file__).resolve().parents[1] / "urdf" / "two_link.urdf"


def test_shipped_two_link_urdf_equals_template() -> None:
    shipped = _shipped_two_link()
    assert shipped.read_text() == two_link_urdf()
    arm = ts.Arm.from_urdf(str(shipped), "tip", "xy")
    np.testing.assert_allclose(arm.gravity_vector, [0, -G, 0])
    q = np.array([0.4, 0.2])
    np.testing.assert_allclose(arm.gravity(q), ts.Arm.two_link().gravity(q), atol=1e-12)


def test_rnea_equals_m_a_plus_c_v_plus_g(example_arm: ts.Arm) -> None:
    for _ in range(3):
        q = example_arm.random_configuration(RNG)
        v, a = RNG.normal(size=(2, example_arm.nv))
        M = example_arm.mass_matrix(q)
        C = example_arm.coriolis(q, v)
        expected = M @ a + C @ v + example_arm.gravity(q)
        np.testing.assert_allclose(example_arm.rnea(q, v, a), expected, atol=1e-8)
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0
        tau = example_arm.rnea(q, v, a)
        np.testing.assert_allclose(example_arm.forward_dynamics(q, v, tau), a, atol=1e-7)


def _fd_jacobian(arm: ts.Arm, q: np.ndarray, h: float = 1e-5) -> np.ndarray:
    cols = []
    for k in range(arm.nv):
        dq = np.zeros(arm.nv)
        dq[k] = h
        xp = arm.task_position(pin.integrate(arm.model, q, dq))
        xm = arm.task_position(pin.integrate(arm.model, q, -dq))
        cols.append(arm.task_difference(xp, xm) / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("task", ["position", "pose"])
def test_task_jacobian_matches_central_differences(example_arm: ts.Arm, task: object) -> None:
    arm = example_arm.copy(task=task)  # type: ignore[arg-type]
    for _ in range(3):
        q = arm.random_configuration(RNG)
        J = arm.jacobian(q)
        assert J.shape == (arm.task_dim, arm.nv)
        np.testing.assert_allclose(J, _fd_jacobian(arm, q), atol=1e-6)
        x, J2 = arm.task_position_and_jacobian(q)
        np.testing.assert_allclose(J2, J, atol=1e-14)
        np.testing.assert_allclose(x, arm.task_position(q), atol=1e-14)


def test_partial_angular_rows_are_exact_for_a_planar_arm() -> None:
    arm = ts.Arm.two_link(task=(0, 1, 5))  # X1, X2 and the yaw of the tip
    for _ in range(5):
        q = RNG.uniform(-3, 3, 2)
        np.testing.assert_allclose(arm.jacobian(q), _fd_jacobian(arm, q), atol=1e-6)
        yaw = (q.sum() + np.pi) % (2 * np.pi) - np.pi
        assert arm.task_position(q)[2] == pytest.approx(yaw, abs=1e-9)


def test_panda_is_rectangular_with_fingers_locked() -> None:
    panda = ts.Arm.from_example("panda", ee="panda_hand", task="position")
    assert (panda.nq, panda.nv) == (7, 7)
    assert panda.jacobian(panda.neutral()).shape == (3, 7)
    assert ts.Arm.from_example("panda", task="pose").jacobian(panda.neutral()).shape == (6, 7)


def test_continuous_joints_have_nq_different_from_nv() -> None:
    arm = ts.Arm.from_example("double_pendulum_continuous")
    assert (arm.nq, arm.nv) == (4, 2)
    q = arm.random_configuration(3)
    assert arm.jacobian(q).shape == (3, 2)
    assert arm.gravity(q).shape == (2,)


def test_pose_orientation_is_rotation_vector(ur5_pose) -> None:
    arm = ur5_pose
    q = arm.random_configuration(5)
    M = arm.frame_placement(q)
    x = arm.task_position(q)
    np.testing.assert_allclose(x[:3], M.translation, atol=1e-12)
    np.testing.assert_allclose(pin.exp3(x[3:]), M.rotation, atol=1e-12)


@pytest.mark.parametrize(
    "name", ["two_link", "panda", "ur5", "double_pendulum_continuous", "so101"]
)
def test_to_urdf_round_trip_keeps_kinematics_and_inertias(name: str, tmp_path) -> None:
    arm = (
        ts.Arm.two_link()
        if name == "two_link"
        else ts.Arm.from_example(name, task="pose" if name != "two_link" else "xy")
    )
    arm = arm.with_link_errors(std=(0.002, 0.01), seed=1)
    path = arm.to_urdf(tmp_path / f"{name}.urdf")
    back = ts.Arm.from_urdf(path, ee=arm.ee, task=arm.task)
    assert (back.nq, back.nv) == (arm.nq, arm.nv)
    np.testing.assert_allclose(back.gravity_vector, arm.gravity_vector)
    for _ in range(5):
        q = arm.random_configuration(RNG)
        np.testing.assert_allclose(back.task_position(q), arm.task_position(q), atol=1e-9)
        np.testing.assert_allclose(back.mass_matrix(q), arm.mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(back.gravity(q), arm.gravity(q), atol=1e-9)


def test_with_tool_offsets_the_end_effector_rigidly(ur5_pose) -> None:
    """x_tool = p_ee + R_ee d; its Jacobian matches central differences; rotation composes."""
    arm = ur5_pose
    d = np.array([0.01, -0.02, 0.15])
    R = pin.utils.rpyToMatrix(0.1, -0.2, 0.3)
    tool = arm.with_tool(d, R, name="pen")
    assert (tool.ee, arm.ee) == ("pen", "tool0")  # the original is unchanged
    for _ in range(3):
        q = arm.random_configuration(RNG)
        M = arm.frame_placement(q)
        T = tool.frame_placement(q)
        np.testing.assert_allclose(T.translation, M.translation + M.rotation @ d, atol=1e-12)
        np.testing.assert_allclose(T.rotation, M.rotation @ R, atol=1e-12)
        np.testing.assert_allclose(tool.jacobian(q), _fd_jacobian(tool, q), atol=1e-6)


def test_with_tool_errors() -> None:
    arm = ts.Arm.two_link()
    with pytest.raises(ts.DimensionError, match="translation"):
        arm.with_tool([0.1, 0.0])
    with pytest.raises(ts.ParameterError, match="proper rotation"):
        arm.with_tool([0.1, 0.0, 0.0], np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ts.ParameterError, match="already exists"):
        arm.with_tool([0.1, 0.0, 0.0], name="link1")


def test_double_pendulum_end_effector_is_the_tip_of_link_2() -> None:
    """Its URDF ends on joint 2's axis; the default ee is 0.2095 m further (mesh end)."""
    arm = ts.Arm.from_example("double_pendulum_continuous")
    assert arm.ee == "tip"
    q = pin.neutral(arm.model)
    v = np.array([0.0, 1.0])  # joint 2 alone moves the tip at 0.2095 m/s per rad/s
    assert np.linalg.norm(arm.jacobian(q) @ v) == pytest.approx(0.2095, rel=1e-12)
    at_axis = ts.Arm.from_example("double_pendulum_continuous", ee="link2")
    assert np.linalg.norm(at_axis.jacobian(q) @ v) == pytest.approx(0.0, abs=1e-12)


def test_with_link_errors_changes_lengths_by_the_requested_amount() -> None:
    nominal = ts.Arm.two_link(l1=1.0, l2=0.5)
    true = nominal.with_link_errors(length_scale=[1.03, 0.98])
    for _ in range(10):
        q = RNG.uniform(-np.pi, np.pi, 2)
        np.testing.assert_allclose(true.task_position(q), paper_x(q, 1.03, 0.49), atol=1e-12)
    np.testing.assert_allclose(
        nominal.task_position([0, 0]), [1.5, 0.0]
    )  # the original is untouched


def test_with_link_errors_base_translation_shifts_the_end_effector(ur5) -> None:
    arm = ur5
    n = arm.nv
    dp = np.zeros((n + 1, 3))
    dp[0] = [1e-3, -2e-3, 0.5e-3]
    moved = arm.with_link_errors(translation=dp)
    for _ in range(5):
        q = arm.random_configuration(RNG)
        np.testing.assert_allclose(moved.task_position(q) - arm.task_position(q), dp[0], atol=1e-12)


def test_with_link_errors_random_offsets_have_the_requested_size(panda) -> None:
    arm = panda
    moved = arm.with_link_errors(std=(1e-3, 0.0), seed=7)
    offsets = np.array(
        [
            a.translation - b.translation
            for a, b in zip(moved.link_placements(), arm.link_placements(), strict=True)
        ]
    )
    assert 0.3e-3 < offsets.std() < 2e-3
    again = arm.with_link_errors(std=(1e-3, 0.0), seed=7)
    q = arm.random_configuration(1)
    np.testing.assert_array_equal(again.task_position(q), moved.task_position(q))


def test_with_link_errors_by_joint_name() -> None:
    arm = ts.Arm.two_link()
    longer = arm.with_link_errors(length_scale={"joint1": 1.1})
    np.testing.assert_allclose(longer.task_position([0, 0]), [1.6, 0.0])
    with pytest.raises(ts.FrameNotFoundError, match="joint1"):
        arm.with_link_errors(length_scale={"elbow": 1.1})
    with pytest.raises(ts.ParameterError, match="> 0"):
        arm.with_link_errors(length_scale=[1.0, -1.0])


# ----------------------------------------------------------------------------- errors


def test_missing_file_is_a_urdf_error(tmp_path) -> None:
    with pytest.raises(ts.UrdfError, match="does not exist"):
        ts.Arm.from_urdf(tmp_path / "nope.urdf")


@pytest.mark.parametrize("text", ["nope.urdf", "robot", "  my_arm.urdf", "package://arm.urdf"])
def test_a_string_that_is_neither_xml_nor_a_file_says_the_file_does_not_exist(
    text, tmp_path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ts.UrdfError, match=r"URDF file .* does not exist"):
        ts.Arm.from_urdf(text)
    with pytest.raises(ts.UrdfError, match="is a directory"):
        ts.Arm.from_urdf(str(tmp_path))


def test_malformed_xml_is_a_urdf_error() -> None:
    with pytest.raises(ts.UrdfError):
        ts.Arm.from_urdf("<robot name='x'><link name='a'></robot>")


def test_unknown_example_lists_the_names() -> None:
    with pytest.raises(ts.ExampleNotFoundError, match="ur5") as info:
        ts.Arm.from_example("ur55")
    assert isinstance(info.value, LookupError)
    assert "panda" in str(info.value)
    assert set(EXAMPLE_ARMS) <= set(ts.available_examples())


def test_missing_frame_lists_the_frames() -> None:
    with pytest.raises(ts.FrameNotFoundError, match="tool0") as info:
        ts.Arm.from_example("ur5", ee="tool9")
    assert "wrist_3_link" in str(info.value)


def test_link_wins_over_joint_of_the_same_name() -> None:
    text = (
        two_link_urdf()
        .replace('link name="tip"', 'link name="tip_joint"')
        .replace('child link="tip"', 'child link="tip_joint"')
    )
    arm = ts.Arm.from_urdf(text, ee="tip_joint", task="xy")
    assert arm.model.frames[arm.ee_id].type == pin.BODY
    np.testing.assert_allclose(arm.task_position([0, 0]), [1.5, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("q", "error", "match"),
    [
        (np.zeros(3), ts.DimensionError, r"shape \(2,\)"),
        (np.zeros((2, 2)), ts.DimensionError, "shape"),
        ([0.0, np.nan], ts.NonFiniteError, "NaN"),
        (np.array([np.inf, 0.0]), ts.NonFiniteError, "NaN or Inf"),
        ("ab", ts.DimensionError, "numbers"),
    ],
)
def test_bad_configuration_is_refused(q: object, error: type, match: str) -> None:
    arm = ts.Arm.two_link()
    with pytest.raises(error, match=match):
        arm.jacobian(q)
    with pytest.raises(error, match=match):
        arm.gravity(q)


def test_lists_and_integer_arrays_are_accepted() -> None:
    arm = ts.Arm.two_link()
    np.testing.assert_allclose(arm.task_position([0, 0]), arm.task_position(np.zeros(2, dtype=int)))
    view = np.zeros(4)[::2]
    np.testing.assert_allclose(arm.jacobian(view), arm.jacobian(np.zeros(2)))


def test_unknown_task_is_refused() -> None:
    with pytest.raises(ts.ParameterError, match="position"):
        ts.Arm.two_link(task="orientation")
    with pytest.raises(ts.ParameterError, match=r"0\.\.5"):
        ts.Arm.two_link(task=[0, 7])


def test_lock_unknown_joint_is_refused() -> None:
    with pytest.raises(ts.FrameNotFoundError, match="shoulder_pan_joint"):
        ts.Arm.from_example("ur5", lock_joints=["nope"])


def test_lock_joints_at_value_reduces_the_model() -> None:
    arm = ts.Arm.from_example("ur5", lock_joints={"wrist_3_joint": 0.3})
    assert arm.nv == 5


@pytest.mark.parametrize(
    ("task", "index", "linear", "angular"),
    [
        ("xy", slice(0, 2), [0, 1], []),
        ("pose", slice(0, 6), [0, 1, 2], [3, 4, 5]),
        ([0, 2, 5], None, [0, 1], [2]),
    ],
)
def test_task_rows_slice_the_frame_jacobian_once_for_every_layer(task, index, linear, angular):
    arm = ts.Arm.two_link(task=task) if task == "xy" else ts.Arm.from_example("ur5", task=task)
    rows = arm.rows
    assert rows == TaskRows(arm.task_rows) and rows.size == arm.task_dim
    assert rows.index == index if index is not None else list(rows.index) == [0, 2, 5]
    assert rows.linear.tolist() == linear and rows.angular.tolist() == angular
    assert rows.has_angular == bool(angular)
    q = arm.random_configuration(np.random.default_rng(0))
    np.testing.assert_array_equal(arm.jacobian(q), arm.frame_jacobian(q)[rows.index])
    with pytest.raises(ValueError):  # a shared value: nobody may edit it in place
        arm.task_rows[0] = 1


def test_manipulability_of_a_one_joint_arm_and_of_more_task_rows_than_joints() -> None:
    """sqrt(det(J Jᵀ)): |J| for one row on one joint; 0 (exactly) for more rows than joints."""
    lock = {
        "shoulder_lift_joint": -1.2,
        "elbow_joint": 1.5,
        "wrist_1_joint": -0.4,
        "wrist_2_joint": -1.5708,
        "wrist_3_joint": 0.0,
    }
    one = ts.Arm.from_example("ur5", task=[1], lock_joints=lock)
    assert one.nv == 1
    J = one.frame_jacobian([1.0]).reshape(6, 1)
    assert one.manipulability([1.0]) == pytest.approx(abs(J[1, 0]), rel=1e-12)
    assert abs(J[1, 0]) > 0.1
    assert one.copy(task="position").manipulability([1.0]) == 0.0
    five = ts.Arm.from_example("ur5", task="pose", lock_joints={"wrist_3_joint": 0.3})
    assert five.manipulability(np.array([1.0, -1.2, 1.5, -0.4, -1.5708])) == 0.0
