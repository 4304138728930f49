"""Denavit–Hartenberg tables: paper arm, textbook FK, URDF ↔ D-H round trips to 1e-9."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts

CONVENTIONS = ["standard", "modified"]


@pytest.fixture(scope="module", params=["two_link", "panda", "ur5"])
def arm(request) -> ts.Arm:
    if request.param == "two_link":
        return ts.Arm.two_link()
    ee = {"panda": "panda_hand", "ur5": "tool0"}[request.param]
    return ts.Arm.from_example(request.param, ee=ee)


def configurations(arm: ts.Arm, n: int = 20, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [arm.random_configuration(rng) for _ in range(n)]


def test_paper_two_link_table() -> None:
    """Fig. 1 / eq. (6): a = (L1, L2), α = d = θ = 0, base = tool = identity."""
    dh = ts.DH.from_arm(ts.Arm.two_link(l1=1.0, l2=0.5))
    np.testing.assert_allclose(dh.table(), [[1.0, 0, 0, 0], [0.5, 0, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(dh.base, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(dh.tool, np.eye(4), atol=1e-12)
    q = np.array([0.3, 0.4])
    T = dh.forward_kinematics(q)
    np.testing.assert_allclose(
        T[:2, 3], [np.cos(0.3) + 0.5 * np.cos(0.7), np.sin(0.3) + 0.5 * np.sin(0.7)], atol=1e-12
    )


def test_ur5_standard_table_matches_published_values() -> None:
    """Universal Robots' published UR5 D-H lengths (|a|, |d|) come out of the URDF."""
    dh = ts.DH.from_arm(ts.Arm.from_example("ur5", ee="tool0"))
    np.testing.assert_allclose(np.abs(dh.a), [0, 0.425, 0.39225, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(np.abs(dh.d), [0.089159, 0, 0, 0.10915, 0.09465, 0.0823], atol=1e-9)


def test_hand_built_table_matches_textbook_product() -> None:
    """A hand-built table: FK equals the product of Rz Tz Tx Rx written out here."""
    a, alpha, d, theta = [0.1, 0.3, 0.0], [np.pi / 2, 0.0, -np.pi / 2], [0.4, 0.0, 0.2], [0.1, 0, 0]
    dh = ts.DH(a, alpha, d, theta)
    q = np.array([0.3, -0.5, 1.1])

    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rx(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def tr(x, z):
        T = np.eye(4)
        T[0, 3], T[2, 3] = x, z
        return T

    T = np.eye(4)
    for i in range(3):
        T = T @ rz(theta[i] + q[i]) @ tr(0, d[i]) @ tr(a[i], 0) @ rx(alpha[i])
    np.testing.assert_allclose(dh.forward_kinematics(q), T, atol=1e-12)
    np.testing.assert_allclose(dh.to_arm().frame_placement(q).homogeneous, T, atol=1e-12)


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_from_arm_keeps_forward_kinematics(arm: ts.Arm, convention: str) -> None:
    dh = ts.DH.from_arm(arm, convention)
    assert dh.convention == convention
    rebuilt = dh.to_arm(task=arm.task)
    for q in configurations(arm):
        T = arm.frame_placement(q).homogeneous
        np.testing.assert_allclose(dh.forward_kinematics(q), T, atol=1e-9)
        np.testing.assert_allclose(rebuilt.frame_placement(q).homogeneous, T, atol=1e-9)


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_urdf_round_trip_keeps_kinematics_and_dynamics(
    arm: ts.Arm, convention: str, tmp_path
) -> None:
    """URDF → D-H → URDF file → Arm: FK to 1e-9; inertias carried over, so M(q), g(q) too."""
    dh = ts.DH.from_arm(arm, convention)
    path = dh.to_urdf(tmp_path / f"{arm.name}_{convention}.urdf")
    back = ts.Arm.from_urdf(path, ee=arm.ee, package_dirs=arm.package_dirs)
    for q in configurations(arm, 10, seed=1):
        np.testing.assert_allclose(
            back.frame_placement(q).homogeneous, arm.frame_placement(q).homogeneous, atol=1e-9
        )
        np.testing.assert_allclose(back.mass_matrix(q), arm.mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(back.gravity(q), arm.gravity(q), atol=1e-9)
    # and the table of the re-loaded arm is the same table
    again = ts.DH.from_arm(back, convention)
    np.testing.assert_allclose(again.table(), dh.table(), atol=1e-9)


def test_identified_arm_converts_to_dh() -> None:
    """A perturbed (identified-like) arm has non-parallel axes; its table still reproduces FK."""
    arm = ts.Arm.from_example("ur5", ee="tool0").with_link_errors(std=(1e-3, 1e-3), seed=2)
    dh = ts.DH.from_arm(arm)
    for q in configurations(arm, 10, seed=3):
        np.testing.assert_allclose(
            dh.forward_kinematics(q), arm.frame_placement(q).homogeneous, atol=1e-9
        )


def test_planar_and_prismatic_tables() -> None:
    planar = ts.DH.planar([0.4, 0.3, 0.2])
    arm = planar.to_arm(task="xy")
    q = np.array([0.2, 0.3, -0.4])
    theta = np.cumsum(q)
    np.testing.assert_allclose(
        arm.task_position(q),
        [np.cos(theta) @ [0.4, 0.3, 0.2], np.sin(theta) @ [0.4, 0.3, 0.2]],
        atol=1e-12,
    )
    scara = ts.DH(
        [0.3, 0.2, 0.0], [0, 0, 0], [0.5, 0, 0], joint_types=["revolute", "revolute", "prismatic"]
    )
    q = np.array([0.1, 0.2, -0.05])
    T = scara.forward_kinematics(q)
    np.testing.assert_allclose(T[2, 3], 0.5 - 0.05, atol=1e-12)
    back = ts.DH.from_arm(scara.to_arm())
    np.testing.assert_allclose(back.forward_kinematics(q), T, atol=1e-12)


def test_bad_tables() -> None:
    with pytest.raises(ts.DimensionError, match="alpha"):
        ts.DH([0.1, 0.2], [0.0], [0.0, 0.0])
    with pytest.raises(ts.ParameterError, match="convention"):
        ts.DH([0.1], [0.0], [0.0], convention="craig")
    with pytest.raises(ts.ParameterError, match="joint_types"):
        ts.DH([0.1], [0.0], [0.0], joint_types="spherical")
    with pytest.raises(ts.NonFiniteError):
        ts.DH([np.nan], [0.0], [0.0])


@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("tilt", [2e-4, 0.05])
def test_nearly_parallel_axes_use_hayati_beta(convention: str, tilt: float) -> None:
    """A UR5 whose joint 3 is tilted (not exactly parallel to 2): β = the tilt, d stays small.

    This used to raise "internal frame construction is not in D-H form" at 2e-4 rad.
    """
    arm = ts.Arm.from_example("ur5", ee="tool0")
    rotation = np.zeros((7, 3))
    rotation[2, 0] = tilt  # about joint 3's x: tilts its axis against joint 2's
    tilted = arm.with_link_errors(rotation=rotation)
    dh = ts.DH.from_arm(tilted, convention)
    row = 1 if convention == "standard" else 2  # standard: row of joint 2; modified: joint 3
    assert abs(dh.beta[row]) == pytest.approx(tilt, rel=1e-9)
    assert np.count_nonzero(np.abs(dh.beta) > 1e-12) == 1
    assert np.abs(dh.d).max() < 0.2  # no d of metres
    for q in configurations(arm, 10, seed=4):
        T = tilted.frame_placement(q).homogeneous
        np.testing.assert_allclose(dh.forward_kinematics(q), T, atol=1e-12)
        np.testing.assert_allclose(dh.source_arm().frame_placement(q).homogeneous, T, atol=1e-12)
    # plain D-H (parallel_tol tiny) needs a huge d for the same arm, or raises for tiny tilts
    if tilt > 1e-2:
        plain = ts.DH.from_arm(tilted, convention, parallel_tol=1e-6)
        assert plain.beta[row] == 0.0 and np.abs(plain.d).max() > 1.0


def test_beta_in_the_textbook_product() -> None:
    """Standard row with β: R_z(θ + q) T_z(d) T_x(a) R_x(α) R_y(β), written out."""
    dh = ts.DH([0.3, 0.2], [0.1, 0.0], [0.05, 0.0], [0.2, 0.0], beta=[0.03, 0.0])
    q = np.array([0.4, -0.3])

    def rot(axis: int, t: float) -> np.ndarray:
        R = np.eye(4)
        R[:3, :3] = pin.exp3(t * np.eye(3)[axis])
        return R

    def tr(axis: int, s: float) -> np.ndarray:
        T = np.eye(4)
        T[axis, 3] = s
        return T

    T = rot(2, 0.6) @ tr(2, 0.05) @ tr(0, 0.3) @ rot(0, 0.1) @ rot(1, 0.03)
    T = T @ rot(2, -0.3) @ tr(0, 0.2)
    np.testing.assert_allclose(dh.forward_kinematics(q), T, atol=1e-12)
    np.testing.assert_allclose(dh.to_arm().frame_placement(q).homogeneous, T, atol=1e-12)
    assert "beta= 0.03" in repr(dh)
    with pytest.raises(ts.ParameterError, match="unknown row"):
        dh.replace(gamma=[0.0, 0.0])
    with pytest.raises(ts.DimensionError, match="beta"):
        dh.replace(beta=[0.0])
