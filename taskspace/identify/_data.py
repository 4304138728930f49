"""Validated calibration samples and the stacked residual of position (+ orientation) data.

Per sample k the residual block is r_k = [p(q_k) − x_k ; w log₃(E_k)], E_k = R(q_k) R_kᵀ
(3 + 3 rows, or only the task's linear rows). A world-frame rotation δϑ of the end
effector gives E' = exp₃(δϑ) E = E exp₃(Eᵀ δϑ), so ∂log₃(E)/∂ϑ = J_log(E) Eᵀ.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import as_matrix
from ..errors import DimensionError, NonFiniteError


class Samples:
    """q (N, nq), positions x (N, k) in rows ``rows`` of p, rotations R (N, 3, 3) or None."""

    def __init__(
        self,
        q: ArrayLike,
        x: ArrayLike,
        orientation: ArrayLike | None,
        nq: int,
        linear: Sequence[int],
        label: str,
    ) -> None:
        self.q = as_matrix("q", q, cols=nq)
        N = self.q.shape[0]
        x = as_matrix("x", x)
        linear = [int(r) for r in linear]
        if x.shape[1] == 3:
            self.rows = [0, 1, 2]
        elif x.shape[1] == len(linear) and linear:
            self.rows = linear
        else:
            raise DimensionError(
                f"x must hold end-effector positions [m] of shape (N, 3) (or (N, {len(linear)}) "
                f"for the task rows {linear} of {label!r}), got shape {x.shape}"
            )
        if x.shape[0] != N:
            raise DimensionError(
                f"q and x must hold the same number of samples, got {N} rows of q and "
                f"{x.shape[0]} rows of x"
            )
        self.x = x
        self.R = None if orientation is None else _rotations(orientation, N)
        self.rows_per_sample = len(self.rows) + (3 if self.R is not None else 0)
        self.m = N * self.rows_per_sample
        self.n = N

    def residual(
        self, P: np.ndarray, R: np.ndarray, Jp: np.ndarray, Jo: np.ndarray, w: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Stacked residual (m,) and Jacobian (m, p) from FK positions P (N, 3), rotations R.

        ``Jp`` (N, 3, p) is ∂p/∂θ and ``Jo`` (N, 3, p) the world-frame rotation ∂ϑ/∂θ;
        the orientation rows w log₃(E) get w J_log(E) Eᵀ ∂ϑ/∂θ (module docstring).
        """
        res = [P[:, self.rows] - self.x]
        jac = [Jp[:, self.rows]]
        if self.R is not None:
            eo = np.empty((len(R), 3))
            Jl = np.empty((len(R), 3, 3))
            for k in range(len(R)):
                E = R[k] @ self.R[k].T
                eo[k] = pin.log3(E)
                Jl[k] = pin.Jlog3(E) @ E.T
            res.append(w * eo)
            jac.append(w * (Jl @ Jo))
        r = np.concatenate(res, axis=1).reshape(-1)
        return r, np.concatenate(jac, axis=1).reshape(r.size, -1)

    def split(self, r: np.ndarray, w: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Position errors (N, k) and orientation errors [rad] (N, 3) or None of a residual."""
        blocks = r.reshape(self.n, self.rows_per_sample)
        k = len(self.rows)
        return blocks[:, :k], (blocks[:, k:] / w if self.R is not None else None)


def _rotations(orientation: ArrayLike, N: int) -> np.ndarray:
    try:
        o = np.asarray(orientation, dtype=float)
    except (TypeError, ValueError) as err:
        raise DimensionError(
            f"orientation must be (N, 3, 3) rotation matrices or (N, 3) rotation "
            f"vectors [rad], got {type(orientation).__name__}"
        ) from err
    if o.shape == (N, 3):
        o = np.array([pin.exp3(v) for v in as_matrix("orientation", o, 3, N)])
    elif o.shape != (N, 3, 3):
        raise DimensionError(
            f"orientation must be (N, 3, 3) rotation matrices or (N, 3) rotation "
            f"vectors [rad] with N = {N}, got shape {o.shape}"
        )
    if not np.isfinite(o).all():
        raise NonFiniteError("orientation contains NaN or Inf")
    return o
