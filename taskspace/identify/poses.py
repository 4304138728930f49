"""Choosing measurement configurations that make the identification well conditioned.

Greedy D-optimal design: starting from an empty set, repeatedly add the
candidate configuration that most increases log det(A_sᵀ A_s + ε I) of the
column-scaled identification Jacobian (:mod:`._chain`) restricted to its
determined directions. For a fixed number of poses this maximises the
observability index O₁ = (σ₁⋯σ_r)^(1/r)/√m. The gain of a candidate with rows B
is log det(I + B M⁻¹ Bᵀ) (matrix determinant lemma), evaluated for all
candidates at once.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_matrix
from ..errors import IdentificationError, ParameterError
from ._chain import Chain
from .fit import analyse

if TYPE_CHECKING:
    from ..arm import Arm


def identification_jacobian(arm: Arm, q: ArrayLike, orientation: bool = False) -> np.ndarray:
    """∂(measurements)/∂(placement deviations) at the nominal arm, shape (N·k, 6(n + 1)).

    Rows per sample: the 3 position rows (and 3 orientation rows with
    ``orientation``); columns as ``Fit.names`` of :func:`~taskspace.identify.kinematics`.
    """
    Q = as_matrix("q", q, cols=arm.nq)
    _, _, Jp, Jo = Chain(arm).evaluate(Q)
    assert Jp is not None and Jo is not None
    J = np.concatenate([Jp, Jo], axis=1) if orientation else Jp
    return J.reshape(-1, J.shape[2])


def observability_index(
    arm: Arm, q: ArrayLike, orientation: bool = False, rcond: float = 1e-7
) -> float:
    """O₁ = (σ₁⋯σ_r)^(1/r)/√m of the column-scaled identification Jacobian at ``q`` (N, nq)."""
    return analyse(identification_jacobian(arm, q, orientation), rcond).observability_index


def select_poses(
    arm: Arm,
    n: int,
    candidates: int | ArrayLike = 1000,
    seed: int | np.random.Generator | None = None,
    *,
    orientation: bool = False,
    rcond: float = 1e-7,
) -> np.ndarray:
    """Pick ``n`` measurement configurations that maximise the observability index.

    Parameters
    ----------
    arm :
        The nominal arm.
    n :
        Number of configurations to return.
    candidates :
        Number of random candidates (``arm.random_configuration``, within the
        joint limits) or an explicit (C, nq) array of candidate configurations.
    seed :
        Seed or generator for the random candidates.
    orientation :
        Design for position + orientation data instead of position only.

    Returns
    -------
    numpy.ndarray
        The selected configurations, shape (n, nq), in the order chosen.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(f"n must be an integer >= 1, got {n!r}")
    if isinstance(candidates, (int, np.integer)):
        rng = np.random.default_rng(seed)
        C = np.array([arm.random_configuration(rng) for _ in range(int(candidates))])
    else:
        C = as_matrix("candidates", candidates, cols=arm.nq)
    if C.shape[0] < n:
        raise IdentificationError(
            f"select_poses: {C.shape[0]} candidates cannot supply {n} poses; pass more candidates"
        )
    rows = 6 if orientation else 3
    J = identification_jacobian(arm, C, orientation)
    info = analyse(J, rcond)
    basis = _row_space(J / info.scale, info.rank)
    B = (J / info.scale @ basis).reshape(C.shape[0], rows, -1)
    r = B.shape[2]
    M = 1e-6 * np.eye(r)
    chosen: list[int] = []
    available = np.ones(C.shape[0], dtype=bool)
    for _ in range(n):
        Minv = np.linalg.inv(M)
        S = np.eye(rows) + np.einsum("cip,pq,cjq->cij", B, Minv, B)
        gain = np.linalg.slogdet(S)[1]
        gain[~available] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        available[best] = False
        M = M + B[best].T @ B[best]
    return C[chosen]


def _row_space(As: np.ndarray, rank: int) -> np.ndarray:
    """Orthonormal basis (p, r) of the determined parameter directions (scaled)."""
    _, _, Vt = np.linalg.svd(As, full_matrices=False)
    return Vt[:rank].T
