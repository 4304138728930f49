"""On-line identification of planar link lengths: recursive least squares, eq. (9).

The paper's "on-line Jacobian identification": each control period brings the
encoder angles q_k and the camera position X_k, and eq. (9), X_k = Φ(q_k) θ, is
one more pair of linear equations in θ = [L₁ … L_n (, b_x, b_y)]. Recursive
least squares with forgetting factor λ ≤ 1 (2 rows per update):

.. math::

    K = P Φᵀ (λ I + Φ P Φᵀ)^{-1}, \\quad
    θ ← θ + K (X − Φ θ), \\quad
    P ← (P − K Φ P) / λ_{eff}.

Anti wind-up: with poor excitation (the arm at rest, or q₂ ≈ 0: eq. 11–12),
dividing by λ < 1 lets P grow without bound, and the next noisy sample throws
the estimate away. Here λ_eff = max(λ, tr(P − KΦP) / max_trace) ≤ 1 bounds the
trace of P by ``max_trace`` (forgetting stops when P is already large).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_measurement, as_vector, positive
from ..errors import DimensionError, ParameterError
from .planar import parameter_names, planar_arm, regressor

if TYPE_CHECKING:
    from ..arm import Arm


class OnlineLinkLengths:
    """Recursive least-squares estimate of a planar chain's link lengths.

    Parameters
    ----------
    forgetting :
        Forgetting factor λ in (0, 1]; the memory is about 1 / (1 − λ) updates
        (0.999 at a 1 ms control period: about 1 s).
    n_links :
        Number of links n.
    initial :
        Initial link lengths [m] (e.g. the nominal ones), shape (n,); default 1 m each.
        With ``base_offset`` the initial offset is zero.
    initial_std :
        Prior standard deviation of the initial lengths, **in units of the camera
        noise σ** (dimensionless), not metres: P₀ = initial_std² I, and P is the
        estimate's covariance divided by σ². So the prior std in metres is
        ``initial_std · σ``: with σ = 1e-4 m the default 10 allows only 1 mm of
        correction quickly; pass ``initial_std = prior_std_m / sigma_m``. The
        estimate after N samples (λ = 1) is the ridge solution
        ``argmin Σ ‖x − Φθ‖² + ‖θ − θ₀‖² / initial_std²``.
    max_trace :
        Bound on tr(P) (covariance wind-up guard), in the same σ² units;
        default 10 · tr(P₀).
    base_offset :
        Also estimate the base offset [m] of joint 1 in the camera frame.

    Attributes
    ----------
    parameters : current θ, shape (n [+ 2],); ``lengths`` its first n entries [m].
    covariance : P, the estimate's covariance divided by the noise variance σ² [m²].
    n_updates, n_skipped : counts of used and skipped (non-finite x) samples.
    """

    def __init__(
        self,
        forgetting: float = 0.999,
        n_links: int = 2,
        *,
        initial: ArrayLike | None = None,
        initial_std: float = 10.0,
        max_trace: float | None = None,
        base_offset: bool = False,
    ) -> None:
        lam = positive("forgetting", forgetting)
        if not 0.0 < lam <= 1.0:
            raise ParameterError(f"forgetting must be in (0, 1], got {forgetting!r}")
        if not isinstance(n_links, (int, np.integer)) or n_links < 1:
            raise ParameterError(f"n_links must be an integer >= 1, got {n_links!r}")
        self.forgetting = lam
        self.n_links = int(n_links)
        self.base_offset = bool(base_offset)
        self.names = parameter_names(self.n_links, self.base_offset)
        p = len(self.names)
        L0 = np.ones(self.n_links) if initial is None else as_vector("initial", initial, n_links)
        self._theta0 = np.concatenate([L0, np.zeros(p - self.n_links)])
        std = positive("initial_std", initial_std)
        self._P0 = np.eye(p) * std**2
        self.max_trace = (
            10.0 * float(np.trace(self._P0))
            if max_trace is None
            else positive("max_trace", max_trace)
        )
        self.reset()

    def reset(self) -> None:
        """Forget every sample: back to the initial estimate and covariance."""
        self.parameters = self._theta0.copy()
        self.covariance = self._P0.copy()
        self.n_updates = 0
        self.n_skipped = 0

    @property
    def lengths(self) -> np.ndarray:
        """Current link-length estimate [m], shape (n,)."""
        return self.parameters[: self.n_links].copy()

    def update(self, q: ArrayLike, x: ArrayLike) -> np.ndarray:
        """Fold in one sample: joint angles q (n,) [rad] and end point x (2,) [m].

        A non-finite ``x`` (camera dropout) is skipped and counted in
        ``n_skipped``; non-finite ``q`` raises :class:`NonFiniteError`.

        Returns
        -------
        numpy.ndarray
            The updated parameter estimate (a copy), shape (n [+ 2],).
        """
        q = as_vector("q", q, self.n_links)
        xv = as_measurement("x", x, "shape (2,) (X1, X2 of eq. 6) [m]").reshape(-1)
        if xv.shape != (2,):
            raise DimensionError(f"x must have shape (2,) (X1, X2 of eq. 6), got {np.shape(x)}")
        if not np.isfinite(xv).all():
            self.n_skipped += 1
            return self.parameters.copy()
        Phi = regressor(q[None, :], self.base_offset)[0]
        P = self.covariance
        PPhiT = P @ Phi.T
        S = self.forgetting * np.eye(2) + Phi @ PPhiT
        K = np.linalg.solve(S, PPhiT.T).T
        self.parameters = self.parameters + K @ (xv - Phi @ self.parameters)
        P = P - K @ PPhiT.T
        lam = min(1.0, max(self.forgetting, float(np.trace(P)) / self.max_trace))
        P = P / lam
        self.covariance = 0.5 * (P + P.T)
        self.n_updates += 1
        return self.parameters.copy()

    def arm(self) -> Arm:
        """The arm with the current estimate (see :func:`~taskspace.identify.planar.planar_arm`)."""
        offset = self.parameters[self.n_links :] if self.base_offset else (0.0, 0.0)
        return planar_arm(self.lengths, offset)
