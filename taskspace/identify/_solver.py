"""Robust truncated-SVD Levenberg–Marquardt shared by the batch kinematic estimators.

The problem is min_θ Σ_k ρ(‖r_k(θ)‖²) over the samples k (r_k: the rows of one
sample, m rows in all) with ρ the loss:

* ``"linear"``: ρ(z) = z (least squares);
* ``"huber"``: ρ(z) = z for z ≤ c², 2c√z − c² beyond;
* ``"soft_l1"``: ρ(z) = 2c²(√(1 + z/c²) − 1);

c [m] is the loss scale. Each iteration is a Gauss–Newton step on the weighted
quadratic with weights w_k = ρ'(z_k) (iteratively reweighted least squares; for
these concave ρ the quadratic majorises the cost, so a step that lowers it lowers
the cost), damped à la Levenberg–Marquardt in the column-scaled coordinates
θ_s = D θ (D: column norms of the nominal Jacobian). With A_s = U S Vᵀ the step is

.. math::

    Δ_s = −\\sum_{i<r} v_i \\frac{v_iᵀ A_sᵀ r}{s_i² + μ} − \\sum_{i≥r} v_i v_iᵀ θ_s,

damped Gauss–Newton in the r determined directions (s_i > rcond · s₁) and a
projection that removes the undetermined components: the fixed point is the
least-squares solution closest to the nominal arm.

Stopping (all scaled, so independent of units and of the noise level): the cost
is at the rounding floor; or the relative cost decrease of a step is below
``tolerance``; or the scaled step is below √tolerance of the scaled parameters;
or no step lowers the cost while the Gauss–Newton model predicts a relative
decrease below ``tolerance`` (a minimum). Noisy data stop at the noise floor in a
handful of iterations, exactly like noise-free data.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

LOSSES = ("linear", "huber", "soft_l1")
FLOOR = 1e-13
"""[m] residual RMS treated as zero (rounding of the forward kinematics)."""

Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""θ ↦ (stacked residual r (m,), Jacobian ∂r/∂θ (m, p))."""


class Stall(Exception):  # noqa: N818 (internal signal, never leaves the package)
    """No step lowers the cost although the Gauss–Newton model predicts a decrease."""

    def __init__(self, theta: np.ndarray, iterations: int, rms: float) -> None:
        super().__init__("stall")
        self.theta, self.iterations, self.rms = theta, iterations, rms


@dataclass
class Loss:
    """A robust loss ρ on the squared per-sample residual norm z = ‖r_k‖² (module docstring)."""

    kind: str = "linear"
    scale: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in LOSSES:
            raise ParameterError(f"loss must be one of {LOSSES}, got {self.kind!r}")

    def rho(self, z: np.ndarray) -> np.ndarray:
        c2 = self.scale**2
        if self.kind == "huber":
            return np.where(z <= c2, z, 2.0 * np.sqrt(z * c2) - c2)
        if self.kind == "soft_l1":
            return 2.0 * c2 * (np.sqrt(1.0 + z / c2) - 1.0)
        return z

    def weight(self, z: np.ndarray) -> np.ndarray:
        """ρ'(z): the IRLS weight of each sample."""
        c2 = self.scale**2
        if self.kind == "huber":
            return np.where(z <= c2, 1.0, np.sqrt(c2 / np.maximum(z, 1e-300)))
        if self.kind == "soft_l1":
            return 1.0 / np.sqrt(1.0 + z / c2)
        return np.ones_like(z)


@dataclass
class Solution:
    """Where the solver stopped: parameters, residual, Jacobian, weights, iterations."""

    theta: np.ndarray
    r: np.ndarray
    J: np.ndarray
    weights: np.ndarray
    iterations: int
    converged: bool


def right_svd(As: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Singular values (descending, p of them, zero-padded) and right vectors V (p × p) of A_s.

    Through the R factor of A_s = Q R when A_s is tall: same s and V, and the
    LAPACK call stays p × p.
    """
    m, p = As.shape
    R = np.linalg.qr(As, mode="r") if m > p else As
    _, s, Vt = np.linalg.svd(R, full_matrices=True)
    return np.concatenate([s, np.zeros(p - s.size)]), Vt.T


class _State:
    """Parameters, residual, Jacobian, per-sample weights and robust cost at one point."""

    def __init__(self, theta: np.ndarray, evaluate: Evaluate, k: int, loss: Loss) -> None:
        self.theta = theta
        self.r, self.J = evaluate(theta)
        z = np.sum(self.r.reshape(-1, k) ** 2, axis=1)
        self.cost = float(np.sum(loss.rho(z)))
        self.w = loss.weight(z)
        self.sqrt_w = np.repeat(np.sqrt(self.w), k)


def solve(
    evaluate: Evaluate,
    theta0: np.ndarray,
    rows_per_sample: int,
    scale: np.ndarray,
    rcond: float,
    max_iterations: int,
    tolerance: float,
    loss: Loss,
) -> Solution:
    """Minimise the robust cost from ``theta0`` (module docstring); never raises on non-convergence.

    Returns the best point found; ``converged`` is False when ``max_iterations``
    ran out. Raises :class:`Stall` when no step can lower the cost.
    """
    cur = _State(theta0, evaluate, rows_per_sample, loss)
    m = cur.r.size
    mu = 0.0
    for it in range(1, max_iterations + 1):
        if cur.cost <= FLOOR**2 * m:
            return Solution(cur.theta, cur.r, cur.J, cur.w, it - 1, True)
        As = cur.sqrt_w[:, None] * cur.J / scale
        s, V = right_svd(As)
        rank = int(np.count_nonzero(s > rcond * s[0]))
        V_row, V_null = V[:, :rank], V[:, rank:]
        g = V_row.T @ (As.T @ (cur.sqrt_w * cur.r))
        lam = s[:rank] ** 2
        null_part = V_null @ (V_null.T @ (cur.theta * scale))
        predicted = float(g @ (g / lam))  # Gauss-Newton decrease of the weighted quadratic
        beta = 1.0
        while True:
            step_s = -V_row @ (g / (lam + mu)) - beta * null_part
            new = _State(cur.theta + step_s / scale, evaluate, rows_per_sample, loss)
            if new.cost <= cur.cost:
                break
            if predicted <= tolerance * cur.cost:  # at the minimum: the model sees no gain
                return Solution(cur.theta, cur.r, cur.J, cur.w, it, True)
            mu = max(mu * 10.0, 1e-6 * lam[0])
            beta *= 0.5
            if mu > 1e8 * lam[0]:
                raise Stall(cur.theta, it, float(np.sqrt(np.mean(cur.r**2))))
        decrease = cur.cost - new.cost
        size = np.linalg.norm(new.theta * scale)
        small_step = np.linalg.norm(step_s) <= np.sqrt(tolerance) * (size + np.sqrt(tolerance))
        cur = new
        mu = mu / 10.0 if mu > 1e-9 * lam[0] else 0.0
        if decrease <= tolerance * (cur.cost + decrease) or small_step:
            return Solution(cur.theta, cur.r, cur.J, cur.w, it, True)
    return Solution(cur.theta, cur.r, cur.J, cur.w, max_iterations, False)
