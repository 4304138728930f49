"""Kinematic calibration of serial URDF arms: Jacobian, exactness, accuracy, statistics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.identify._chain import Chain

SIGMA = 5e-5  # camera noise [m] (0.05 mm)


@pytest.fixture(scope="module")
def panda() -> ts.Arm:
    return ts.Arm.from_example("panda", ee="panda_hand")


@pytest.fixture(scope="module")
def ur5() -> ts.Arm:
    return ts.Arm.from_example("ur5", ee="tool0")


def measure(true: ts.Arm, n: int, seed: int, sigma: float = 0.0):
    rng = np.random.default_rng(seed)
    q = np.array([true.random_configuration(rng) for _ in range(n)])
    x = np.array([true.frame_placement(qk).translation for qk in q])
    return q, x + rng.normal(0.0, sigma, x.shape)


def predict(arm: ts.Arm, q: np.ndarray) -> np.ndarray:
    return np.array([arm.frame_placement(qk).translation for qk in q])


def rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def test_identification_jacobian_matches_finite_differences(panda: ts.Arm) -> None:
    rng = np.random.default_rng(0)
    q = np.array([panda.random_configuration(rng) for _ in range(4)])
    chain = Chain(panda)
    theta = rng.normal(0.0, 0.02, chain.n_params)
    chain.set(theta)
    _, _, Jp, Jo = chain.evaluate(q)
    h = 1e-6
    for i in range(chain.n_params):
        plus, minus = theta.copy(), theta.copy()
        plus[i] += h
        minus[i] -= h
        chain.set(plus)
        Pp, Rp, _, _ = chain.evaluate(q, jacobian=False)
        chain.set(minus)
        Pm, Rm, _, _ = chain.evaluate(q, jacobian=False)
        np.testing.assert_allclose((Pp - Pm) / (2 * h), Jp[:, :, i], atol=1e-8)
        dtheta = np.array([pin.log3(Rp[k] @ Rm[k].T) for k in range(len(q))]) / (2 * h)
        np.testing.assert_allclose(dtheta, Jo[:, :, i], atol=1e-8)


@pytest.mark.parametrize("name", ["panda", "ur5"])
@pytest.mark.parametrize("with_orientation", [False, True])
def test_noise_free_fit_is_exact(name: str, with_orientation: bool, request) -> None:
    arm = request.getfixturevalue(name)
    true = arm.with_link_errors(std=(1e-3, np.deg2rad(0.1)), seed=1)
    q, x = measure(true, 80, seed=2)
    R = np.array([true.frame_placement(qk).rotation for qk in q]) if with_orientation else None
    fit = ts.identify.kinematics(arm, q, x, R)
    assert fit.residual_rms < 1e-12
    qh, xh = measure(true, 50, seed=3)
    np.testing.assert_allclose(predict(fit.arm, qh), xh, atol=1e-9)
    if with_orientation:
        for qk in qh:
            np.testing.assert_allclose(
                fit.arm.frame_placement(qk).rotation, true.frame_placement(qk).rotation, atol=1e-9
            )


def test_two_link_lengths_recovered_exactly() -> None:
    """The paper's arm through the general route: joint2.x = ΔL1, tip.x = ΔL2, to 1e-9."""
    arm = ts.Arm.two_link()
    true = arm.with_link_errors(length_scale=[1.03, 0.98])
    rng = np.random.default_rng(4)
    q = np.array([arm.random_configuration(rng) for _ in range(20)])
    x = np.array([true.task_position(qk) for qk in q])  # (N, 2): the "xy" task
    fit = ts.identify.kinematics(arm, q, x)
    assert fit["joint2.x"] == pytest.approx(0.03, abs=1e-9)
    assert fit["tip.x"] == pytest.approx(-0.01, abs=1e-9)
    assert fit.estimated[fit.names.index("joint2.x")]
    # agrees with the linear planar fit of eq. (9)
    np.testing.assert_allclose(ts.identify.link_lengths(q, x).parameters, [1.03, 0.49], atol=1e-9)
    # undetermined directions are listed: e.g. out-of-plane offsets of the tip
    assert any("tip.z" in u for u in fit.unidentifiable)


def test_panda_calibration_accuracy(panda: ts.Arm, tmp_path) -> None:
    """Acceptance: 1 mm / 0.1° placement errors, 0.05 mm camera noise → held-out < 0.1 mm RMS."""
    true = panda.with_link_errors(std=(1e-3, np.deg2rad(0.1)), seed=5)
    q, x = measure(true, 300, seed=6, sigma=SIGMA)
    fit = ts.identify.kinematics(panda, q, x)
    qh, xh = measure(true, 200, seed=7)
    nominal_err = rms(predict(panda, qh) - xh)
    err = rms(predict(fit.arm, qh) - xh)
    assert nominal_err > 1e-3  # the errors matter: several mm before calibration
    assert err < 1e-4
    # residual RMS ≈ σ √3 (3 noisy coordinates per sample, few parameters per row)
    assert fit.residual_rms == pytest.approx(SIGMA * np.sqrt(3), rel=0.1)
    # 29 combinations at the nominal arm (4·7 + 3 − 2: the hand sits on the joint-7 axis);
    # off-axis placement errors make up to two more weakly visible at the true arm
    assert 29 <= fit.rank <= 31 and fit.observability_index > 0
    assert len(fit.unidentifiable) == len(fit.names) - fit.rank
    # the identified arm is a full Arm: a controller can use it, it writes to URDF
    assert fit.arm.jacobian(qh[0]).shape == (3, 7)
    path = fit.arm.to_urdf(tmp_path / "panda_identified.urdf")
    back = ts.Arm.from_urdf(path, ee="panda_hand")
    np.testing.assert_allclose(predict(back, qh[:10]), predict(fit.arm, qh[:10]), atol=1e-9)


def test_prediction_errors_follow_reported_covariance(ur5: ts.Arm) -> None:
    """Normalized held-out prediction errors are standard normal over 40 seeds.

    For each fit the predicted position covariance at a held-out pose is
    J_h Cov J_hᵀ; z = e/σ_pred per coordinate at 5 poses: 40 × 15 = 600 values.
    The fraction with |z| < 1 (0.683 expected; binomial sd 0.019, correlations
    within a fit widen it at most ~2x) must be within ±0.1 (> 2.5 wide sd); E[z²] = 1 ± 0.3.
    """
    true = ur5.with_link_errors(std=(1e-3, np.deg2rad(0.1)), seed=8)
    z = []
    for seed in range(40):
        q, x = measure(true, 40, seed=100 + seed, sigma=SIGMA)
        fit = ts.identify.kinematics(ur5, q, x)
        qh, xh = measure(true, 5, seed=1000 + seed)
        Jh = ts.identify.identification_jacobian(fit.arm, qh)
        # covariance is in the deviation coordinates of the nominal arm; at the fitted
        # arm the Jacobian differs only at second order (1e-3 relative)
        var = np.einsum("ip,pq,iq->i", Jh, fit.covariance, Jh)
        e = (predict(fit.arm, qh) - xh).reshape(-1)
        z.append(e / np.sqrt(var))
    z = np.concatenate(z)
    assert abs(np.mean(np.abs(z) < 1.0) - 0.683) < 0.1
    assert abs(np.mean(z**2) - 1.0) < 0.3


def test_orientation_as_rotation_vectors(ur5: ts.Arm) -> None:
    true = ur5.with_link_errors(std=(1e-3, np.deg2rad(0.1)), seed=9)
    q, x = measure(true, 40, seed=10)
    rotvec = np.array([pin.log3(true.frame_placement(qk).rotation) for qk in q])
    fit = ts.identify.kinematics(ur5, q, x, rotvec)
    assert fit.orientation_rms < 1e-12
    assert fit.rank > ts.identify.kinematics(ur5, q, x).rank  # orientation sees more


def test_bad_input(ur5: ts.Arm) -> None:
    q, x = measure(ur5, 20, seed=11)
    with pytest.raises(ts.DimensionError, match="same number of samples"):
        ts.identify.kinematics(ur5, q, x[:-1])
    with pytest.raises(ts.DimensionError, match="6 columns"):
        ts.identify.kinematics(ur5, q[:, :5], x)
    with pytest.raises(ts.DimensionError, match=r"shape \(N, 3\)"):
        ts.identify.kinematics(ur5, q, x[:, :2])
    bad = q.copy()
    bad[2, 2] = np.nan
    with pytest.raises(ts.NonFiniteError, match="q contains NaN"):
        ts.identify.kinematics(ur5, bad, x)
    with pytest.raises(ts.DimensionError, match="orientation"):
        ts.identify.kinematics(ur5, q, x, np.zeros((20, 4)))
    with pytest.raises(ts.IdentificationError, match="need more rows"):
        ts.identify.kinematics(ur5, q[:3], x[:3])
    with pytest.raises(ts.ParameterError, match="orientation_weight"):
        ts.identify.kinematics(ur5, q, x, orientation_weight=-1.0)


def test_select_poses_improves_observability(ur5: ts.Arm) -> None:
    """The greedy D-optimal choice beats every one of 10 random 15-pose sets on O₁."""
    rng = np.random.default_rng(12)
    chosen = ts.identify.select_poses(ur5, 15, candidates=400, seed=13)
    assert chosen.shape == (15, ur5.nq)
    o_chosen = ts.identify.observability_index(ur5, chosen)
    for _ in range(10):
        random = np.array([ur5.random_configuration(rng) for _ in range(15)])
        assert o_chosen > 1.05 * ts.identify.observability_index(ur5, random)
    with pytest.raises(ts.IdentificationError, match="candidates"):
        ts.identify.select_poses(ur5, 10, candidates=random[:5])
    with pytest.raises(ts.ParameterError, match="n must be"):
        ts.identify.select_poses(ur5, 0)
