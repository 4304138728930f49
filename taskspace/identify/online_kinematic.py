"""On-line kinematic calibration of any serial arm: recursive Gauss–Newton (extended Kalman).

The on-line counterpart of :func:`~taskspace.identify.kinematics`: the same
joint-placement deviations δ (six per placement, see :mod:`._chain`), estimated
recursively from one sample (q_k encoders, x_k camera position [m]) per update.

**State and prior.** The estimate is whitened by the prior,
z = S⁻¹ δ with S = diag(initial_std) [m or rad per parameter], so z has the
identity prior covariance and the identification Jacobian becomes column-scaled
H = ∂p/∂δ · S [m]. Combinations that position
data cannot determine (found at construction from the column-scaled nominal
Jacobian at ``n_poses`` random configurations, :func:`~taskspace.identify.fit.analyse`,
and listed in ``unidentifiable``) are regularised by the prior: the estimate is
the one closest to the nominal arm in the prior metric, hence unique.

**Update** (recursive Gauss–Newton / extended Kalman filter in information form,
with *directional* forgetting factor λ, Kulhavý 1987): linearise the position
prediction at the current estimate, e = x − p(q; δ̂), R = σ² I (σ =
``noise_std`` [m]), H = R^{-1/2} ∂p/∂δ S, and

.. math::

    M = Λ Hᵀ (H Λ Hᵀ)^{+} H Λ, \\quad
    Λ ← Λ − (1 − λ_{eff}) M + Hᵀ H, \\quad
    z ← z + Λ^{-1} Hᵀ R^{-1/2} e.

M ≤ Λ is the information held along the directions this sample measures: only
that part is forgotten (and immediately refreshed by the sample), so Λ ≥ λΛ
stays positive definite; Λ and Λ⁻¹ are symmetrised after every update.
``covariance`` is S Λ⁻¹ S [m², m·rad, rad²].

**Anti wind-up.** Plain exponential forgetting divides the whole covariance by
λ each update; with poor excitation (arm at rest) the unexcited directions grow
like λ⁻ᵏ and the next noisy sample throws the estimate away. Directional
forgetting never forgets what the current sample does not re-measure, so at
rest the covariance of the unexcited directions stays put and the estimate does
not drift. In addition, as in :class:`~taskspace.identify.OnlineLinkLengths`,
λ_eff = max(λ, tr (Λ + HᵀH)⁻¹ / max_trace) ≤ 1: forgetting stops when the
whitened covariance trace reaches ``max_trace`` (default p, the prior's).
With λ = 1 the estimate after N samples is (to first order) the ridge solution
argmin Σ‖x − p(q; δ)‖²/σ² + ‖S⁻¹ δ‖².
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_measurement, as_vector, positive
from ..errors import DimensionError, IdentificationError, ParameterError
from ._chain import Chain
from ._estimate import explain as _explain
from .fit import analyse

if TYPE_CHECKING:
    from ..arm import Arm


class OnlineKinematics:
    """Recursive estimate of a serial arm's joint placements from (q, x) samples.

    Parameters
    ----------
    model_arm :
        The nominal arm; its end effector's support-chain placements are identified.
    forgetting :
        Forgetting factor λ in (0, 1]; the memory is about 1 / (1 − λ) updates.
    noise_std :
        σ [m], the camera's position noise (one-sigma, per axis). It weighs the
        data against the prior and scales ``covariance``.
    initial_std :
        Prior standard deviations **in metres and radians**: a pair
        (translation [m], rotation [rad]) for every placement, or an array of
        shape (p,) [m or rad per ``names``]. Directions the data have not
        excited (yet) stay near the nominal arm within about this much.
    max_trace :
        Bound on tr Λ⁻¹, the whitened covariance trace (dimensionless: the
        prior's is p); forgetting stops at the bound. Default p.
    rcond :
        Relative threshold on the scaled singular values of the nominal
        identification Jacobian (as in :func:`~taskspace.identify.kinematics`).
    n_poses, seed :
        Random configurations (and their seed) of the nominal arm used to find
        ``rank`` and ``unidentifiable``; default max(30, 2p / 3 + 1).

    Attributes
    ----------
    names : parameter names ``"<joint>.x|y|z|rx|ry|rz"``, p of them.
    rank : r, the number of combinations position data determine.
    estimated : mask (p,) of parameters that move (alone or in a combination).
    unidentifiable : the combinations position data cannot determine, one line each
        (held near zero by the prior).
    n_updates, n_skipped : counts of used and skipped (non-finite x) samples.
    """

    def __init__(
        self,
        model_arm: Arm,
        forgetting: float = 0.999,
        *,
        noise_std: float = 5e-5,
        initial_std: ArrayLike = (5e-3, 5e-3),
        max_trace: float | None = None,
        rcond: float = 1e-7,
        n_poses: int | None = None,
        seed: int = 0,
    ) -> None:
        from ..arm import Arm as _Arm  # runtime import (the module imports Arm for typing only)

        if not isinstance(model_arm, _Arm):
            raise ParameterError(
                f"model_arm must be a taskspace.Arm, got {type(model_arm).__name__}"
            )
        lam = positive("forgetting", forgetting)
        if not 0.0 < lam <= 1.0:
            raise ParameterError(f"forgetting must be in (0, 1], got {forgetting!r}")
        self.forgetting = lam
        self.noise_std = positive("noise_std", noise_std)
        self.nominal = model_arm
        self._chain = chain = Chain(model_arm)
        self.names = chain.names
        p = chain.n_params
        linear = model_arm.rows.linear_axes.tolist()
        self._rows_alt = linear if linear and len(linear) < 3 else None
        prior = _prior_std(initial_std, p)
        if n_poses is None:
            n_poses = max(30, 2 * p // 3 + 1)
        if isinstance(n_poses, bool) or not isinstance(n_poses, (int, np.integer)) or n_poses < 1:
            raise ParameterError(f"n_poses must be an integer >= 1, got {n_poses!r}")
        rng = np.random.default_rng(seed)
        Q = np.array([model_arm.random_configuration(rng) for _ in range(int(n_poses))])
        _, _, Jp, _ = chain.evaluate(Q)
        assert Jp is not None
        info = analyse(Jp.reshape(-1, p), positive("rcond", rcond))
        self.rank = r = info.rank
        if r == 0:
            raise IdentificationError(
                f"OnlineKinematics: the end-effector position of {model_arm.name!r} does not "
                "depend on any placement parameter"
            )
        # orthonormal bases of the scaled null space of A_s and of its complement (row space)
        basis, _ = np.linalg.qr(info.nullspace * info.scale[:, None], mode="complete")
        V_null, V_row = basis[:, : p - r], basis[:, p - r :]
        self.unidentifiable = _explain(V_null, info.scale, self.names)
        self.estimated = np.linalg.norm(V_row, axis=1) > 1e-6
        self._S = prior
        self.max_trace = float(p) if max_trace is None else positive("max_trace", max_trace)
        self.reset()

    def reset(self) -> None:
        """Forget every sample: back to the nominal arm and the prior (Λ = I)."""
        p = self._chain.n_params
        self._z = np.zeros(p)
        self._info = np.eye(p)
        self._cov = np.eye(p)
        self._chain.set(np.zeros(p))
        self.n_updates = 0
        self.n_skipped = 0

    @property
    def parameters(self) -> np.ndarray:
        """Current deviations δ̂ = S z from the nominal placements, shape (p,), [m] or [rad]."""
        return self._S * self._z

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of ``parameters``, S Λ⁻¹ S, shape (p, p) [m², m·rad, rad²]."""
        return self._cov * np.outer(self._S, self._S)

    @property
    def std(self) -> np.ndarray:
        """One-sigma uncertainty of ``parameters`` [m or rad], shape (p,)."""
        return self._S * np.sqrt(np.clip(np.diag(self._cov), 0.0, None))

    @property
    def trace(self) -> float:
        """tr Λ⁻¹, the whitened covariance trace (dimensionless; the prior's is p)."""
        return float(np.trace(self._cov))

    def predict(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Predicted end-effector position [m] (3,) at q and its covariance (3, 3) [m²]."""
        q = as_vector("q", q, self.nominal.nq)
        P, _, Jp, _ = self._chain.evaluate(q[None, :])
        assert Jp is not None
        H = Jp[0] * self._S
        return P[0], H @ self._cov @ H.T

    def update(self, q: ArrayLike, x: ArrayLike) -> np.ndarray:
        """Fold in one sample: joint configuration q (nq,) and measured position x (3,) [m].

        ``x`` may also have the length of the arm's linear task rows (e.g. 2 for
        ``"xy"``). A non-finite ``x`` (camera dropout) is skipped and counted in
        ``n_skipped``; non-finite ``q`` raises :class:`~taskspace.NonFiniteError`.

        Returns
        -------
        numpy.ndarray
            The updated deviations δ̂ (a copy), shape (p,).

        Raises
        ------
        DimensionError, NonFiniteError
            On a wrong shape of q or x, or NaN / Inf in q.
        """
        q = as_vector("q", q, self.nominal.nq)
        xv, rows = self._measurement(x)
        if not np.isfinite(xv).all():
            self.n_skipped += 1
            return self.parameters
        P_ee, _, Jp, _ = self._chain.evaluate(q[None, :])
        assert Jp is not None
        H = Jp[0, rows] * self._S / self.noise_std  # whitened: R = I
        e = (xv - P_ee[0, rows]) / self.noise_std
        info = self._info
        new = info + H.T @ H
        if self.forgetting < 1.0:
            LH = info @ H.T
            M = LH @ np.linalg.pinv(H @ LH, rcond=1e-12, hermitian=True) @ LH.T
            tr = float(np.trace(np.linalg.inv(new)))
            lam = min(1.0, max(self.forgetting, tr / self.max_trace))
            new = new - (1.0 - lam) * M
        self._info = 0.5 * (new + new.T)
        cov = np.linalg.inv(self._info)
        self._cov = 0.5 * (cov + cov.T)
        self._z = self._z + self._cov @ (H.T @ e)
        self._chain.set(self.parameters)
        self.n_updates += 1
        return self.parameters

    def arm(self) -> Arm:
        """The arm with the current estimate, for ``TaskSpaceController.set_arm`` or ``to_urdf``."""
        return self._chain.identified_arm()

    def _measurement(self, x: ArrayLike) -> tuple[np.ndarray, list[int]]:
        xv = as_measurement("x", x, "shape (3,) (end-effector position [m])").reshape(-1)
        if xv.shape == (3,):
            return xv, [0, 1, 2]
        if self._rows_alt is not None and xv.shape == (len(self._rows_alt),):
            return xv, self._rows_alt
        alt = f" or ({len(self._rows_alt)},) for the task rows" if self._rows_alt else ""
        raise DimensionError(
            f"x must have shape (3,){alt} (end-effector position [m]), got {np.shape(x)}"
        )


def _prior_std(initial_std: ArrayLike, p: int) -> np.ndarray:
    """Prior standard deviations (p,) [m, rad] from a (translation, rotation) pair or (p,)."""
    v: np.ndarray = np.asarray(initial_std, dtype=float).reshape(-1)
    if v.shape == (2,):
        v = np.tile(np.repeat(v, 3), p // 6)
    if v.shape != (p,):
        raise DimensionError(
            f"initial_std must be a pair (translation [m], rotation [rad]) or shape ({p},), "
            f"got shape {np.shape(initial_std)}"
        )
    if not (np.isfinite(v).all() and (v > 0).all()):
        raise ParameterError(f"initial_std must be finite and positive, got {initial_std!r:.80}")
    return v
