"""On-line link-length identification (RLS with forgetting) for the paper's two-link arm."""

from __future__ import annotations

import numpy as np
import pytest

import taskspace as ts

TRUE = np.array([1.03, 0.49])  # +3 % / −2 % on the nominal (1.0, 0.5) m
DT = 1e-3  # control period [s]


def joint_path(k: int) -> np.ndarray:
    """A smooth tracking motion sampled at the control period; q2 stays away from 0 and π."""
    t = k * DT
    return np.array([0.5 * np.sin(2 * t), 1.0 + 0.5 * np.cos(3 * t)])


def end_point(q: np.ndarray, lengths: np.ndarray = TRUE) -> np.ndarray:
    return np.array(
        [
            lengths[0] * np.cos(q[0]) + lengths[1] * np.cos(q.sum()),
            lengths[0] * np.sin(q[0]) + lengths[1] * np.sin(q.sum()),
        ]
    )


def test_converges_within_50_control_periods_noise_free() -> None:
    """Stated convergence: from the nominal lengths, |L̂ − L| < 1e-5 m after 50 periods (50 ms)."""
    online = ts.identify.OnlineLinkLengths(forgetting=0.999, initial=[1.0, 0.5])
    for k in range(50):
        q = joint_path(k)
        online.update(q, end_point(q))
    np.testing.assert_allclose(online.lengths, TRUE, atol=1e-5)
    for k in range(50, 5000):
        q = joint_path(k)
        online.update(q, end_point(q))
    np.testing.assert_allclose(online.lengths, TRUE, atol=1e-8)


def test_noisy_camera_converges_within_100_periods() -> None:
    """σ = 0.1 mm camera noise: within 0.1 mm after 100 periods, and stays there."""
    rng = np.random.default_rng(0)
    online = ts.identify.OnlineLinkLengths(forgetting=0.999, initial=[1.0, 0.5])
    errors = []
    for k in range(3000):
        q = joint_path(k)
        online.update(q, end_point(q) + rng.normal(0.0, 1e-4, 2))
        if k >= 100:
            errors.append(np.abs(online.lengths - TRUE).max())
    assert max(errors) < 1e-4


def test_online_arm_tracks_the_estimate() -> None:
    online = ts.identify.OnlineLinkLengths(initial=[1.0, 0.5])
    for k in range(200):
        q = joint_path(k)
        online.update(q, end_point(q))
    arm = online.arm()
    assert isinstance(arm, ts.Arm)
    q = np.array([0.3, 0.8])
    np.testing.assert_allclose(arm.task_position(q), end_point(q), atol=1e-6)


@pytest.mark.parametrize("still", ["at rest", "aligned links"])
def test_covariance_windup_is_bounded(still: str) -> None:
    """Poor excitation for 20 s: tr(P) stays ≤ max_trace and the estimate does not drift."""
    rng = np.random.default_rng(1)
    online = ts.identify.OnlineLinkLengths(forgetting=0.99, initial=[1.0, 0.5])
    for k in range(300):
        q = joint_path(k)
        online.update(q, end_point(q))
    before = online.lengths
    q_still = np.array([0.4, 1.0]) if still == "at rest" else np.array([0.4, 0.0])
    for _ in range(20000):
        online.update(q_still, end_point(q_still) + rng.normal(0.0, 1e-5, 2))
        assert np.trace(online.covariance) <= online.max_trace * (1 + 1e-9)
    assert np.abs(online.lengths - before).max() < 1e-3
    # plain RLS with λ = 0.99 would have grown P by 0.99^-20000 (overflow)
    assert np.isfinite(online.covariance).all()


def test_base_offset_and_three_links() -> None:
    lengths = np.array([0.4, 0.3, 0.2])
    online = ts.identify.OnlineLinkLengths(n_links=3, base_offset=True, initial=[0.4, 0.3, 0.2])
    rng = np.random.default_rng(2)
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 3)
        theta = np.cumsum(q)
        x = np.array([np.cos(theta) @ lengths + 0.1, np.sin(theta) @ lengths - 0.2])
        online.update(q, x)
    # the weak prior (P₀ = 100 m² I, offset 0) still pulls by ~1e-5 m after 200 samples
    np.testing.assert_allclose(online.parameters, [0.4, 0.3, 0.2, 0.1, -0.2], atol=1e-4)
    assert online.names[-1] == "base_y"


def test_dropout_skipped_and_bad_input() -> None:
    online = ts.identify.OnlineLinkLengths(initial=[1.0, 0.5])
    before = online.update(joint_path(0), np.array([np.nan, np.nan]))
    assert online.n_skipped == 1 and online.n_updates == 0
    np.testing.assert_array_equal(before, [1.0, 0.5])
    with pytest.raises(ts.NonFiniteError, match="q contains NaN"):
        online.update(np.array([np.nan, 0.0]), np.zeros(2))
    with pytest.raises(ts.DimensionError, match="x must have shape"):
        online.update(joint_path(0), np.zeros(3))
    with pytest.raises(ts.DimensionError, match="q must have shape"):
        online.update(np.zeros(3), np.zeros(2))
    with pytest.raises(ts.ParameterError, match="forgetting"):
        ts.identify.OnlineLinkLengths(forgetting=1.5)
    with pytest.raises(ts.ParameterError, match="n_links"):
        ts.identify.OnlineLinkLengths(n_links=0)
    online.reset()
    assert online.n_updates == 0 and online.n_skipped == 0


@pytest.mark.parametrize("initial_std", [0.5, 3.0])
def test_initial_std_is_in_units_of_the_noise_sigma(initial_std):
    """With λ = 1 the RLS estimate is the ridge solution with weight 1 / initial_std²
    on ‖θ − θ₀‖² against *unit-weight* residuals: initial_std is relative to σ, not metres."""
    from taskspace.identify.planar import regressor

    rng = np.random.default_rng(3)
    q = np.column_stack([rng.uniform(-1, 1, 6), rng.uniform(0.5, 2.5, 6)])
    x = np.array([end_point(qk) for qk in q]) + rng.normal(0, 1e-3, (6, 2))
    rls = ts.identify.OnlineLinkLengths(forgetting=1.0, initial_std=initial_std)
    for qk, xk in zip(q, x, strict=True):
        rls.update(qk, xk)
    Phi = regressor(q).reshape(-1, 2)
    theta0 = np.ones(2)
    ridge = np.linalg.solve(
        Phi.T @ Phi + np.eye(2) / initial_std**2, Phi.T @ x.ravel() + theta0 / initial_std**2
    )
    np.testing.assert_allclose(rls.lengths, ridge, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# OnlineKinematics: the any-arm counterpart (recursive Gauss-Newton on the joint placements)

SIGMA = 5e-5  # camera noise [m] (0.05 mm)


@pytest.fixture(scope="module")
def ur5_pair() -> tuple[ts.Arm, ts.Arm]:
    """Nominal UR5 and the 'true' one: placements perturbed by σ 1 mm / 0.1°."""
    nominal = ts.Arm.from_example("ur5", ee="tool0")
    return nominal, nominal.with_link_errors(std=(1e-3, np.deg2rad(0.1)), seed=1)


def _positions(arm: ts.Arm, q: np.ndarray) -> np.ndarray:
    return np.array([arm.frame_placement(qk).translation for qk in q])


def _feed(online, true: ts.Arm, n: int, rng: np.random.Generator, sigma: float) -> None:
    for _ in range(n):
        q = true.random_configuration(rng)
        online.update(q, true.frame_placement(q).translation + rng.normal(0.0, sigma, 3))


def test_online_kinematics_noise_free_converges_in_400_updates(ur5_pair) -> None:
    """Stated convergence: held-out positions to < 1e-6 m after 400 updates (nominal: mm)."""
    nominal, true = ur5_pair
    rng = np.random.default_rng(2)
    qh = np.array([true.random_configuration(rng) for _ in range(30)])
    xh = _positions(true, qh)
    assert np.linalg.norm(_positions(nominal, qh) - xh, axis=1).max() > 1e-3
    online = ts.identify.OnlineKinematics(nominal)
    assert online.rank + len(online.unidentifiable) == len(online.names) == 42
    _feed(online, true, 400, rng, 0.0)
    assert np.linalg.norm(_positions(online.arm(), qh) - xh, axis=1).max() < 1e-6
    np.testing.assert_allclose(online.std, np.sqrt(np.diag(online.covariance)))


def test_online_kinematics_noisy_error_within_reported_std(ur5_pair) -> None:
    """σ = 0.05 mm: held-out RMS < 0.1 mm after 200 updates, errors within 4 reported std.

    Every held-out coordinate error divided by its predicted std (from ``predict``) is
    ~N(0, 1) if the covariance is right: |z| < 4 fails with probability 6e-5 per
    coordinate (< 1 % for all 90); the mean of eᵀC⁻¹e over points should be ≈ 3.
    """
    nominal, true = ur5_pair
    rng = np.random.default_rng(5)
    qh = np.array([true.random_configuration(rng) for _ in range(30)])
    xh = _positions(true, qh)
    online = ts.identify.OnlineKinematics(nominal, forgetting=0.999, noise_std=SIGMA)
    _feed(online, true, 200, rng, SIGMA)
    e = _positions(online.arm(), qh) - xh
    assert np.sqrt(np.mean(np.sum(e**2, axis=1))) < 1e-4
    nees = []
    for qk, ek in zip(qh, e, strict=True):
        x_pred, C = online.predict(qk)
        np.testing.assert_allclose(x_pred, online.arm().frame_placement(qk).translation)
        assert np.all(np.abs(ek) < 4.0 * np.sqrt(np.diag(C)))
        assert np.sqrt(np.trace(C)) < 1e-4  # the reported uncertainty is informative
        nees.append(ek @ np.linalg.solve(C, ek))
    assert 0.3 < np.mean(nees) < 9.0


def test_online_kinematics_at_rest_no_windup_no_drift(ur5_pair) -> None:
    """The same q 10 000 times (λ = 0.99: plain RLS would grow P by 0.99⁻¹⁰⁰⁰⁰ ≈ 1e43):
    tr P stays ≤ max_trace and does not grow; held-out predictions move < 0.05 mm."""
    nominal, true = ur5_pair
    rng = np.random.default_rng(4)
    qh = np.array([true.random_configuration(rng) for _ in range(30)])
    xh = _positions(true, qh)
    online = ts.identify.OnlineKinematics(nominal, forgetting=0.99, noise_std=SIGMA)
    _feed(online, true, 200, rng, SIGMA)
    before, trace0 = _positions(online.arm(), qh), online.trace
    q0 = true.random_configuration(rng)
    x0 = true.frame_placement(q0).translation
    traces = []
    for _ in range(10000):
        online.update(q0, x0 + rng.normal(0.0, SIGMA, 3))
        traces.append(online.trace)
    assert max(traces) <= online.max_trace * (1 + 1e-9)
    assert max(traces) <= trace0 * 1.01
    after = _positions(online.arm(), qh)
    assert np.abs(after - before).max() < 5e-5
    assert np.sqrt(np.mean(np.sum((after - xh) ** 2, axis=1))) < 1e-4
    assert np.isfinite(online.covariance).all()


def test_online_kinematics_arm_for_the_controller_and_reset(ur5_pair) -> None:
    nominal, true = ur5_pair
    online = ts.identify.OnlineKinematics(nominal)
    _feed(online, true, 20, np.random.default_rng(6), 0.0)
    assert np.abs(online.parameters).max() > 0
    ctrl = ts.TaskSpaceController(nominal, ts.PID(0.0), "transpose")
    ctrl.set_arm(online.arm())
    assert ctrl.arm.nq == nominal.nq
    online.reset()
    assert online.n_updates == 0 and np.all(online.parameters == 0)
    assert online.trace == pytest.approx(len(online.names))
    q = nominal.random_configuration(7)
    np.testing.assert_allclose(
        online.arm().frame_placement(q).translation, nominal.frame_placement(q).translation
    )


def test_online_kinematics_bad_input(ur5_pair) -> None:
    nominal, _ = ur5_pair
    online = ts.identify.OnlineKinematics(nominal)
    q = np.zeros(nominal.nq)
    online.update(q, [np.nan, 0.0, 0.0])  # camera dropout: skipped
    assert online.n_skipped == 1 and online.n_updates == 0
    with pytest.raises(ts.NonFiniteError, match="q contains NaN"):
        online.update(np.full(nominal.nq, np.nan), np.zeros(3))
    with pytest.raises(ts.DimensionError, match="q must have shape"):
        online.update(np.zeros(nominal.nq + 1), np.zeros(3))
    with pytest.raises(ts.DimensionError, match="x must have shape"):
        online.update(q, np.zeros(4))
    with pytest.raises(ts.DimensionError, match="x must be real"):
        online.update(q, "abc")
    with pytest.raises(ts.DimensionError, match="initial_std"):
        ts.identify.OnlineKinematics(nominal, initial_std=[1e-3, 1e-3, 1e-3])
    with pytest.raises(ts.ParameterError, match="initial_std"):
        ts.identify.OnlineKinematics(nominal, initial_std=(-1e-3, 1e-3))
    with pytest.raises(ts.ParameterError, match="forgetting"):
        ts.identify.OnlineKinematics(nominal, forgetting=1.5)
    with pytest.raises(ts.ParameterError, match="model_arm"):
        ts.identify.OnlineKinematics("ur5")  # type: ignore[arg-type]
    with pytest.raises(ts.ParameterError, match="noise_std"):
        ts.identify.OnlineKinematics(nominal, noise_std=0.0)
