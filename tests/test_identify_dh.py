"""D-H calibration: Jacobian, exact fits, PUMA 560 and UR5 tables with noise, source URDF."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.identify.dh_fit import DHChain

SIGMA = 5e-5  # camera noise [m]

# PUMA 560, standard D-H (Corke & Armstrong-Hélouvry 1995; Craig's a2, a3, d3, d4)
PUMA_A = [0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0]
PUMA_ALPHA = [np.pi / 2, 0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0]
PUMA_D = [0.6718, 0.0, 0.15005, 0.4318, 0.0, 0.0]


@pytest.fixture(scope="module")
def puma() -> ts.DH:
    return ts.DH(PUMA_A, PUMA_ALPHA, PUMA_D, tool=_offset([0.0, 0.0, 0.1]), name="puma560")


def _offset(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def perturbed(table: ts.DH, seed: int, size: float = 1e-3) -> ts.DH:
    """The 'true' table: 1 mm / 1 mrad errors on every row, base and tool offsets."""
    rng = np.random.default_rng(seed)
    n = table.n
    rows = {f: getattr(table, f) + rng.normal(0.0, size, n) for f in ("a", "alpha", "d", "theta")}
    base, tool = table.base.copy(), table.tool.copy()
    base[:3, 3] += rng.normal(0.0, size, 3)
    base[:3, :3] = base[:3, :3] @ pin.exp3(rng.normal(0.0, size, 3))
    tool[:3, 3] += rng.normal(0.0, size, 3)
    return table.replace(**rows, beta=rng.normal(0.0, size, n), base=base, tool=tool)


def measure(table: ts.DH, n: int, seed: int, sigma: float = 0.0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, table.n))
    x = np.array([table.forward_kinematics(qk)[:3, 3] for qk in q])
    return q, x + rng.normal(0.0, sigma, x.shape)


def held_out(fitted: ts.DH, true: ts.DH, seed: int = 99) -> float:
    q, x = measure(true, 200, seed)
    p = np.array([fitted.forward_kinematics(qk)[:3, 3] for qk in q])
    return float(np.sqrt(np.mean(np.sum((p - x) ** 2, axis=1))))


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_jacobian_matches_finite_differences(convention: str) -> None:
    arm = ts.Arm.from_example("ur5")
    table = ts.DH.from_arm(arm, convention)
    chain = DHChain(table, 0.1)
    assert chain.beta_rows  # the UR5's parallel joints 2-4 get β
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (3, 6))
    theta = rng.normal(0.0, 0.01, chain.n_params)
    P, _, Jp, Jo = chain.evaluate(theta, q)
    fitted = chain.fitted(theta)
    for k in range(3):
        np.testing.assert_allclose(fitted.forward_kinematics(q[k])[:3, 3], P[k], atol=1e-14)
    h = 1e-6
    for i in range(chain.n_params):
        plus, minus = theta.copy(), theta.copy()
        plus[i] += h
        minus[i] -= h
        Pp, Rp, _, _ = chain.evaluate(plus, q)
        Pm, Rm, _, _ = chain.evaluate(minus, q)
        np.testing.assert_allclose((Pp - Pm) / (2 * h), Jp[:, :, i], atol=1e-8)
        dtheta = np.array([pin.log3(Rp[k] @ Rm[k].T) for k in range(3)]) / (2 * h)
        np.testing.assert_allclose(dtheta, Jo[:, :, i], atol=1e-8)


def test_puma560_with_noise(puma: ts.DH) -> None:
    """Acceptance: PUMA 560 table errors, 0.05 mm noise → held-out < 0.1 mm; 27 combinations."""
    true = perturbed(puma, seed=1)
    q, x = measure(true, 300, seed=2, sigma=SIGMA)
    fit = ts.identify.dh(puma, q, x)
    assert held_out(puma, true) > 1e-3
    assert held_out(fit.dh, true) < 1e-4
    assert fit.converged and fit.extra["iterations"] <= 8
    assert fit.rank == 4 * 6 + 6 - 3  # position data on 6 revolute joints
    assert len(fit.unidentifiable) == len(fit.names) - fit.rank
    # the tool's orientation is invisible to position data, and said so in words
    for axis in ("rx", "ry", "rz"):
        assert f"tool.{axis} has no effect on these data" in fit.unidentifiable
    assert any("act alike" in u for u in fit.unidentifiable)
    # joints 2 and 3 are parallel: β, not d, for row 2 (standard)
    assert "joint2.beta" in fit.names and "joint2.d" not in fit.names
    assert isinstance(fit.dh, ts.DH) and fit.dh.convention == "standard"
    np.testing.assert_allclose(
        fit.arm.frame_placement(q[0]).translation,
        fit.dh.forward_kinematics(q[0])[:3, 3],
        atol=1e-12,
    )


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_noise_free_fit_is_exact(puma: ts.DH, convention: str) -> None:
    table = ts.DH.from_arm(puma.to_arm(), convention)
    true = perturbed(table, seed=3)
    q, x = measure(true, 60, seed=4)
    R = np.array([true.forward_kinematics(qk)[:3, :3] for qk in q])
    fit = ts.identify.dh(table, q, x, orientation=R)
    assert fit.residual_rms < 1e-12 and fit.orientation_rms < 1e-12
    assert held_out(fit.dh, true) < 1e-11


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_ur5_from_arm_with_noise(convention: str, tmp_path) -> None:
    """Acceptance: UR5 table (DH.from_arm), URDF-level errors, 0.05 mm noise → < 0.1 mm."""
    arm = ts.Arm.from_example("ur5")
    true = arm.with_link_errors(std=(1e-3, np.deg2rad(0.1)), seed=5)
    table = ts.DH.from_arm(arm, convention)
    rng = np.random.default_rng(6)
    q = np.array([arm.random_configuration(rng) for _ in range(300)])
    x = np.array([true.frame_placement(qk).translation for qk in q])
    fit = ts.identify.dh(table, q, x + rng.normal(0.0, SIGMA, x.shape))
    qh = np.array([arm.random_configuration(rng) for _ in range(200)])
    err = [fit.dh.forward_kinematics(qk)[:3, 3] - true.frame_placement(qk).translation for qk in qh]
    assert np.sqrt(np.mean(np.sum(np.square(err), axis=1))) < 1e-4
    # readable: the tilts of the parallel joints are in β, no d of metres
    assert np.abs(fit.dh.d).max() < 0.2 and np.abs(fit.dh.beta).max() > 1e-4
    # the calibrated table goes into the UR5's own URDF: meshes kept, FK equal
    path = fit.dh.to_urdf(tmp_path / "ur5_dh.urdf")
    assert path.read_text().count("<mesh") == arm.source_urdf.count("<mesh")
    back = ts.Arm.from_urdf(path, "tool0", package_dirs=arm.package_dirs)
    for qk in qh[:20]:
        np.testing.assert_allclose(
            back.frame_placement(qk).homogeneous, fit.dh.forward_kinematics(qk), atol=1e-12
        )
        np.testing.assert_allclose(
            fit.arm.frame_placement(qk).homogeneous, fit.dh.forward_kinematics(qk), atol=1e-12
        )


def test_robust_dh_fit(puma: ts.DH) -> None:
    true = perturbed(puma, seed=7)
    q, x = measure(true, 200, seed=8, sigma=SIGMA)
    x[[5, 17, 60]] += [0.0, 0.01, 0.0]
    fit = ts.identify.dh(puma, q, x, loss="huber")
    assert fit.outliers == (5, 17, 60)
    assert held_out(fit.dh, true) < 1e-4


def test_bad_input(puma: ts.DH) -> None:
    q, x = measure(puma, 20, seed=9)
    with pytest.raises(ts.ParameterError, match=r"taskspace\.DH"):
        ts.identify.dh(ts.Arm.from_example("ur5"), q, x)
    with pytest.raises(ts.DimensionError, match="6 columns"):
        ts.identify.dh(puma, q[:, :5], x)
    with pytest.raises(ts.IdentificationError, match="millimetres"):
        ts.identify.dh(puma, q, 1000.0 * x)
    with pytest.raises(ts.ParameterError, match="parallel_tol"):
        ts.identify.dh(puma, q, x, parallel_tol=0.0)


def test_prismatic_joint_table_is_fitted_exactly() -> None:
    """A SCARA (R, R, P): the prismatic joint's variable adds to d; noise-free fit is exact."""
    scara = ts.DH(
        [0.4, 0.3, 0.0],
        [0.0, np.pi, 0.0],
        [0.2, 0.0, 0.0],
        joint_types=["revolute", "revolute", "prismatic"],
        tool=_offset([0.02, 0.0, 0.05]),
    )
    true = perturbed(scara, seed=10)
    rng = np.random.default_rng(11)
    q = np.column_stack([rng.uniform(-2, 2, (40, 2)), rng.uniform(-0.1, 0.1, 40)])
    x = np.array([true.forward_kinematics(qk)[:3, 3] for qk in q])
    fit = ts.identify.dh(scara, q, x)
    assert fit.residual_rms < 1e-12
    qh = np.column_stack([rng.uniform(-2, 2, (20, 2)), rng.uniform(-0.1, 0.1, 20)])
    for qk in qh:
        np.testing.assert_allclose(
            fit.dh.forward_kinematics(qk)[:3, 3], true.forward_kinematics(qk)[:3, 3], atol=1e-10
        )
