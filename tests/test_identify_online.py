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
