"""Planar link-length identification, eq. (9)-(10): exactness, statistics, degeneracy."""

from __future__ import annotations

import numpy as np
import pytest

import taskspace as ts
from taskspace.identify.planar import regressor


def planar_fk(q: np.ndarray, lengths: np.ndarray, base=(0.0, 0.0)) -> np.ndarray:
    """Eq. (6) generalised to n links: X = Σ L_i [cos θ_i, sin θ_i] + b."""
    theta = np.cumsum(q, axis=1)
    return np.column_stack([np.cos(theta) @ lengths + base[0], np.sin(theta) @ lengths + base[1]])


def samples(n_samples: int, lengths, seed: int, sigma: float = 0.0, base=(0.0, 0.0)):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n_samples, len(lengths)))
    x = planar_fk(q, np.asarray(lengths), base) + rng.normal(0.0, sigma, (n_samples, 2))
    return q, x


def test_eq10_single_sample_inversion_matches() -> None:
    """Two samples of the paper's arm: least squares equals eq. (10) applied to each sample."""
    q, x = samples(2, [1.03, 0.49], seed=0)
    fit = ts.identify.link_lengths(q, x)
    for qk, xk in zip(q, x, strict=True):
        A = np.array([[np.cos(qk[0]), np.cos(qk.sum())], [np.sin(qk[0]), np.sin(qk.sum())]])
        np.testing.assert_allclose(np.linalg.solve(A, xk), fit.parameters, atol=1e-12)


@pytest.mark.parametrize(
    "lengths", [[1.03, 0.49], [0.4, 0.3, 0.2], [0.7], [0.5, 0.4, 0.3, 0.2, 0.1]]
)
@pytest.mark.parametrize("base_offset", [False, True])
def test_noise_free_recovers_to_1e9(lengths, base_offset: bool) -> None:
    base = (0.12, -0.07) if base_offset else (0.0, 0.0)
    q, x = samples(50, lengths, seed=1, base=base)
    fit = ts.identify.link_lengths(q, x, base_offset=base_offset)
    expected = np.concatenate([lengths, base]) if base_offset else np.asarray(lengths)
    np.testing.assert_allclose(fit.parameters, expected, atol=1e-9)
    assert fit.rank == expected.size
    assert fit.residual_rms < 1e-12
    assert fit.names[0] == "L1"
    assert np.all(fit.std_errors < 1e-10)


def test_identified_arm_reproduces_data() -> None:
    """fit.arm is the two-link arm with the identified lengths: its FK predicts x."""
    true = np.array([1.03, 0.49])
    q, x = samples(20, true, seed=2)
    fit = ts.identify.link_lengths(q, x)
    arm = fit.arm
    assert isinstance(arm, ts.Arm) and arm.nq == 2 and arm.task_dim == 2
    pred = np.array([arm.task_position(qk) for qk in q])
    np.testing.assert_allclose(pred, x, atol=1e-9)


def test_three_link_arm_and_base_offset_arm() -> None:
    true = np.array([0.4, 0.3, 0.2])
    q, x = samples(20, true, seed=3, base=(0.1, 0.2))
    fit = ts.identify.link_lengths(q, x, base_offset=True)
    pred = np.array([fit.arm.task_position(qk) for qk in q])
    np.testing.assert_allclose(pred, x, atol=1e-9)
    q2, x2 = samples(20, [1.0, 0.5], seed=4, base=(0.1, 0.2))
    fit2 = ts.identify.link_lengths(q2, x2, base_offset=True)
    pred2 = np.array([fit2.arm.task_position(qk) for qk in q2])
    np.testing.assert_allclose(pred2, x2, atol=1e-9)


def test_std_errors_match_error_statistics() -> None:
    """Over 300 seeded data sets, normalized errors z = (θ̂ − θ)/σ̂ are standard normal.

    Tolerances: 300 × 2 = 600 values of z; the fraction with |z| < 1 has mean 0.683 and
    binomial sd √(0.683·0.317/600) = 0.019 (ignoring the small correlation of the two
    parameters within a data set, which only widens it by ≤ √2): ±0.06 is > 3 sd. The
    mean of z² has sd √(2/600) ≈ 0.058 per set (again ≤ √2 wider): 1 ± 0.25 is > 3 sd.
    """
    true = np.array([1.03, 0.49])
    z = []
    for seed in range(300):
        q, x = samples(30, true, seed=100 + seed, sigma=1e-3)
        fit = ts.identify.link_lengths(q, x)
        z.append((fit.parameters - true) / fit.std_errors)
    z = np.concatenate(z)
    assert abs(np.mean(np.abs(z) < 1.0) - 0.683) < 0.06
    assert abs(np.mean(z**2) - 1.0) < 0.25
    assert abs(np.mean(z)) < 0.2


def test_std_error_scales_as_sigma_over_sqrt_n() -> None:
    true = np.array([1.03, 0.49])
    small = ts.identify.link_lengths(*samples(100, true, seed=5, sigma=1e-3))
    large = ts.identify.link_lengths(*samples(10000, true, seed=6, sigma=1e-3))
    np.testing.assert_allclose(small.std_errors / large.std_errors, 10.0, rtol=0.15)
    np.testing.assert_allclose(large.residual_rms, 1e-3 * np.sqrt(2), rtol=0.05)


@pytest.mark.parametrize("q2", [0.0, np.pi])
def test_degenerate_aligned_links_refused(q2: float) -> None:
    """Eq. (11)-(12): det = sin q2 = 0 in every sample: only L1 ± L2 is seen."""
    rng = np.random.default_rng(7)
    q = np.column_stack([rng.uniform(-np.pi, np.pi, 40), np.full(40, q2)])
    x = planar_fk(q, np.array([1.0, 0.5]))
    with pytest.raises(ts.IdentificationError, match=r"eq\. \(11\)-\(12\).*sin q2"):
        ts.identify.link_lengths(q, x)


def test_degenerate_message_names_the_combination() -> None:
    rng = np.random.default_rng(8)
    q = np.column_stack([rng.uniform(-np.pi, np.pi, 40), np.zeros(40)])
    with pytest.raises(ts.IdentificationError, match=r"1·L1 −1·L2"):
        ts.identify.link_lengths(q, planar_fk(q, np.array([1.0, 0.5])))


def test_base_offset_with_constant_q1_refused() -> None:
    """One link, q1 constant: the length and the base offset are indistinguishable."""
    q = np.full((10, 1), 0.3)
    x = planar_fk(q, np.array([0.7]))
    with pytest.raises(ts.IdentificationError, match="rank"):
        ts.identify.link_lengths(q, x, base_offset=True)


def test_bad_input() -> None:
    q, x = samples(10, [1.0, 0.5], seed=9)
    with pytest.raises(ts.DimensionError, match="same number of samples"):
        ts.identify.link_lengths(q, x[:-1])
    with pytest.raises(ts.DimensionError, match="2 columns"):
        ts.identify.link_lengths(q, np.zeros((10, 3)))
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ts.NonFiniteError, match="x contains NaN"):
        ts.identify.link_lengths(q, bad)
    with pytest.raises(ts.IdentificationError, match="at least 2 samples"):
        ts.identify.link_lengths(q[:1], x[:1])
    with pytest.raises(ts.ParameterError, match="rcond"):
        ts.identify.link_lengths(q, x, rcond=0.0)


def test_regressor_matches_eq9() -> None:
    q = np.array([[0.3, 0.4]])
    Phi = regressor(q)[0]
    expected = [[np.cos(0.3), np.cos(0.7)], [np.sin(0.3), np.sin(0.7)]]
    np.testing.assert_allclose(Phi, expected, atol=1e-15)


def test_ill_conditioned_path_uses_svd() -> None:
    """q2 tiny but nonzero: condition number large; the SVD path still recovers lengths."""
    rng = np.random.default_rng(10)
    q = np.column_stack([rng.uniform(-np.pi, np.pi, 200), rng.uniform(1e-3, 2e-3, 200)])
    x = planar_fk(q, np.array([1.0, 0.5]))
    fit = ts.identify.link_lengths(q, x)
    assert fit.condition_number > 1e3
    np.testing.assert_allclose(fit.parameters, [1.0, 0.5], atol=1e-8)
    assert "condition number" in fit.summary()
