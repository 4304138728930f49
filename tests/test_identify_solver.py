"""The shared solver: exact on linear problems, minimum-norm, robust losses, stall detection."""

from __future__ import annotations

import numpy as np
import pytest

from taskspace.identify._estimate import chi_quantile
from taskspace.identify._solver import Loss, Stall, solve


def linear_problem(seed: int = 0, m: int = 30, p: int = 5, rank: int = 5):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, p))
    b = rng.normal(size=m)
    return A, b, lambda th: (A @ th - b, A)


def test_linear_least_squares_in_one_step() -> None:
    A, b, evaluate = linear_problem()
    sol = solve(evaluate, np.zeros(5), 3, np.linalg.norm(A, axis=0), 1e-10, 20, 1e-10, Loss())
    np.testing.assert_allclose(sol.theta, np.linalg.lstsq(A, b, rcond=None)[0], atol=1e-12)
    assert sol.converged and sol.iterations <= 2


def test_rank_deficient_gives_the_minimum_scaled_norm_solution() -> None:
    """Of all least-squares solutions, the one with the smallest ‖D θ‖ (D: column norms)."""
    A, b, evaluate = linear_problem(p=6, rank=4)
    D = np.linalg.norm(A, axis=0)
    sol = solve(evaluate, np.zeros(6), 3, D, 1e-8, 20, 1e-10, Loss())
    expected = np.linalg.pinv(A / D, rcond=1e-8) @ b / D
    np.testing.assert_allclose(sol.theta, expected, atol=1e-10)


def test_max_iterations_returns_the_best_point_so_far() -> None:
    def evaluate(th):  # Rosenbrock: slow valley, 2 samples of 1 row
        r = np.array([10.0 * (th[1] - th[0] ** 2), 1.0 - th[0]])
        J = np.array([[-20.0 * th[0], 10.0], [-1.0, 0.0]])
        return r, J

    start = np.array([-1.2, 1.0])
    sol = solve(evaluate, start, 1, np.ones(2), 1e-12, 2, 1e-14, Loss())
    assert not sol.converged and sol.iterations == 2
    assert np.sum(sol.r**2) < np.sum(evaluate(start)[0] ** 2)
    full = solve(evaluate, start, 1, np.ones(2), 1e-12, 200, 1e-14, Loss())
    assert full.converged
    np.testing.assert_allclose(full.theta, [1.0, 1.0], atol=1e-6)


def test_a_wrong_jacobian_stalls() -> None:
    """A Jacobian of the wrong sign predicts a decrease that no step achieves."""

    def evaluate(th):
        return th - 1.0, -np.eye(2)

    with pytest.raises(Stall):
        solve(evaluate, np.zeros(2), 1, np.ones(2), 1e-12, 50, 1e-10, Loss())


@pytest.mark.parametrize("kind", ["huber", "soft_l1"])
def test_losses_and_their_weights(kind: str) -> None:
    loss = Loss(kind, 2.0)
    z = np.array([0.0, 1.0, 4.0, 9.0, 100.0])
    h = 1e-6
    np.testing.assert_allclose(
        loss.weight(z + 1.0), (loss.rho(z + 1 + h) - loss.rho(z + 1 - h)) / (2 * h), rtol=1e-6
    )
    assert loss.rho(z)[1] == pytest.approx(1.0, rel=0.1)  # ≈ least squares inside the scale
    assert loss.rho(np.array([1e6]))[0] < 1e-2 * 1e6  # grows like √z beyond it
    if kind == "huber":
        np.testing.assert_allclose(loss.rho(np.array([9.0])), [2 * 2 * 3 - 4])
    with pytest.raises(ValueError, match="loss must be one of"):
        Loss("cauchy")


def test_robust_fit_of_a_line_ignores_outliers() -> None:
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, 50)
    y = 2.0 + 3.0 * t + rng.normal(0.0, 0.01, 50)
    y[[4, 30]] += 5.0
    A = np.column_stack([np.ones(50), t])
    evaluate = lambda th: (A @ th - y, A)  # noqa: E731
    plain = solve(evaluate, np.zeros(2), 1, np.ones(2), 1e-12, 50, 1e-12, Loss())
    robust = solve(evaluate, plain.theta, 1, np.ones(2), 1e-12, 50, 1e-12, Loss("huber", 0.03))
    assert np.abs(plain.theta - [2.0, 3.0]).max() > 0.1
    np.testing.assert_allclose(robust.theta, [2.0, 3.0], atol=0.02)
    assert robust.weights[[4, 30]].max() < 0.01


def test_chi_quantiles() -> None:
    """χ_k quantiles: median of χ_1 = 0.6745 (the normal's MAD), χ_3 95 % = 2.7955."""
    assert chi_quantile(0.5, 1) == pytest.approx(0.674490, abs=1e-6)
    assert chi_quantile(0.95, 3) == pytest.approx(2.795483, abs=1e-6)
