"""Kinematic calibration of any serial URDF arm by nonlinear least squares.

Unknowns are the deviations δ of every joint placement (and of the end-effector
frame) from the nominal arm, six per placement (see :mod:`._chain`). Data are N
joint configurations (encoders) with the measured end-effector position
(camera) and optionally orientation. The fit solves

.. math:: \\min_δ \\sum_k ‖p(q_k; δ) − p_k‖² + w² ‖\\log_3(R(q_k; δ) R_kᵀ)‖²

by Levenberg–Marquardt with the analytic identification Jacobian. Many of the
6(n + 1) placement parameters cannot be seen in end-effector data (position
only: at most 4 per revolute joint + 3 combinations remain, Everett &
Hollerbach). The column-scaled Jacobian A_s = A D⁻¹ is factorised by SVD; the r
singular directions above ``rcond`` are estimated and the others are
regularised to zero deviation: of all least-squares solutions the fit returns
the one closest to the nominal arm in the scaled metric ‖D δ‖ (the λ → 0 limit
of Tikhonov regularisation), which is unique. Because the whole placement set
is free, the true arm is always reachable: noise-free data are fitted exactly.
``Fit.unidentifiable`` lists the undetermined directions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
import scipy.linalg

from .._validation import as_matrix, positive
from ..errors import DimensionError, IdentificationError, NonFiniteError, ParameterError
from ._chain import Chain
from .fit import Fit, analyse, describe_direction

if TYPE_CHECKING:
    from ..arm import Arm


_FLOOR = 1e-13  # [m] residual RMS treated as zero (rounding of the forward kinematics)


class _Data:
    """Validated samples: q (N, nq), positions (N, k) in rows ``rows``, rotations (N, 3, 3)."""

    def __init__(self, arm: Arm, q: Any, x: Any, orientation: Any) -> None:
        self.q = as_matrix("q", q, cols=arm.nq)
        N = self.q.shape[0]
        x = as_matrix("x", x)
        linear = [int(r) for r in arm.task_rows if r < 3]
        if x.shape[1] == 3:
            self.rows = [0, 1, 2]
        elif x.shape[1] == len(linear) and linear:
            self.rows = linear
        else:
            raise DimensionError(
                f"x must hold end-effector positions [m] of shape (N, 3) (or (N, {len(linear)}) "
                f"for the task rows {linear} of {arm.name!r}), got shape {x.shape}"
            )
        if x.shape[0] != N:
            raise DimensionError(
                f"q and x must hold the same number of samples, got {N} rows of q and "
                f"{x.shape[0]} rows of x"
            )
        self.x = x
        self.R: np.ndarray | None = None
        if orientation is not None:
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
            self.R = o
        self.rows_per_sample = len(self.rows) + (3 if self.R is not None else 0)
        self.m = N * self.rows_per_sample


def _residual(chain: Chain, data: _Data, w: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stacked residual (m,), Jacobian (m, p) and position errors (N, k) at chain.theta."""
    P, R, Jp, Jo = chain.evaluate(data.q)
    assert Jp is not None and Jo is not None
    ep = P[:, data.rows] - data.x
    res = [ep]
    jac = [Jp[:, data.rows]]
    if data.R is not None:
        eo = np.empty((len(R), 3))
        Jl = np.empty((len(R), 3, 3))
        for k in range(len(R)):
            E = R[k] @ data.R[k].T
            eo[k] = pin.log3(E)
            Jl[k] = pin.Jlog3(E) @ E.T
        res.append(w * eo)
        jac.append(w * (Jl @ Jo))
    r = np.concatenate(res, axis=1).reshape(-1)
    J = np.concatenate(jac, axis=1).reshape(r.size, -1)
    return r, J, ep


def kinematics(
    model_arm: Arm,
    q: Any,
    x: Any,
    orientation: Any = None,
    *,
    orientation_weight: float = 1.0,
    rcond: float = 1e-7,
    max_iterations: int = 50,
    tolerance: float = 1e-12,
) -> Fit:
    """Identify the joint placements of a serial arm from joint angles and end-effector data.

    Parameters
    ----------
    model_arm :
        The nominal arm (its URDF). Only placements on the end effector's
        support chain are identified.
    q :
        Joint configurations, shape (N, nq) [rad or m].
    x :
        Measured end-effector positions [m] in the world frame, shape (N, 3)
        (or (N, 2) for an arm whose task has two linear rows, e.g. ``"xy"``).
    orientation :
        Optional measured orientations: (N, 3, 3) rotation matrices or (N, 3)
        rotation vectors log₃(R) [rad] (as ``arm.task_position`` returns for
        the task ``"pose"``).
    orientation_weight :
        w [m/rad] multiplying the orientation residual; choose σ_position /
        σ_orientation so every row has the same noise.
    rcond :
        Relative threshold on the column-scaled singular values: directions
        below it count as undetermined and are held fixed.
    max_iterations, tolerance :
        Levenberg–Marquardt limits: stop when the scaled step is below
        ``tolerance`` relative to the scaled parameters.

    Returns
    -------
    Fit
        ``parameters`` are the deviations δ (p = 6(n + 1)) named
        ``"<joint>.x|y|z|rx|ry|rz"`` and ``"<ee>.…"``; ``estimated`` marks the
        parameters the data move (alone or in a combination; ``extra["determined"]``
        those determined alone), ``std_errors`` the standard errors of this
        minimum-norm estimate (NaN for parameters without effect on the data);
        ``arm`` is ``model_arm`` with the identified placements.

    Raises
    ------
    IdentificationError
        Too few samples (m ≤ r measurement rows), no identifiable parameter, or
        a solver that did not converge.
    DimensionError, NonFiniteError
        On a shape mismatch or NaN / Inf in the data.
    """
    from ..arm import Arm as _Arm  # runtime import (the module imports Arm for typing only)

    if not isinstance(model_arm, _Arm):
        raise ParameterError(f"model_arm must be a taskspace.Arm, got {type(model_arm).__name__}")
    w = positive("orientation_weight", orientation_weight)
    positive("rcond", rcond)
    tolerance = positive("tolerance", tolerance)
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)):
        raise ParameterError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    if max_iterations < 1:
        raise ParameterError(f"max_iterations must be >= 1, got {max_iterations!r}")
    data = _Data(model_arm, q, x, orientation)
    chain = Chain(model_arm)
    names = chain.names
    p = chain.n_params
    r0, J0, _ = _residual(chain, data, w)
    info = analyse(J0, rcond)
    rank = info.rank
    if rank == 0:
        raise IdentificationError(
            "kinematics: the measurements do not depend on any placement parameter"
        )
    if data.m <= rank:
        need = rank // data.rows_per_sample + 1
        raise IdentificationError(
            f"kinematics: {data.q.shape[0]} sample(s) give {data.m} measurement rows, but the "
            f"data determine {rank} parameter combinations; need more rows than parameters to "
            f"estimate them and the noise: provide at least {need} well-spread samples "
            f"(typically ≥ {3 * (p // data.rows_per_sample + 1)})"
        )
    theta, r, J, ep, iterations = _levenberg_marquardt(
        chain, data, w, info.scale, rcond, r0, J0, max_iterations, tolerance
    )
    s, V = _right_svd(J / info.scale)
    rank = int(np.count_nonzero(s > rcond * s[0]))  # at the solution (may exceed the nominal's)
    if data.m <= rank:
        raise IdentificationError(
            f"kinematics: {data.m} measurement rows cannot estimate the {rank} parameter "
            "combinations the identified arm exposes; need more rows: add samples"
        )
    Vt = V.T
    sigma2 = float(r @ r) / (data.m - rank)
    V_row, V_null = Vt[:rank].T, Vt[rank:].T
    cov_s = sigma2 * (V_row / s[:rank] ** 2) @ V_row.T
    cov = cov_s / np.outer(info.scale, info.scale)
    # a parameter with a component in a determined direction is estimated (possibly only
    # in a combination with others); one with no component there has no effect: fixed
    determined = np.linalg.norm(V_null, axis=1) < 1e-6
    estimated = np.linalg.norm(V_row, axis=1) > 1e-6
    std = np.where(estimated, np.sqrt(np.clip(np.diag(cov), 0.0, None)), np.nan)
    rms = float(np.sqrt(np.mean(np.sum(ep**2, axis=1))))
    orms = float("nan")
    if data.R is not None:
        eo = r.reshape(data.q.shape[0], -1)[:, len(data.rows) :] / w
        orms = float(np.sqrt(np.mean(np.sum(eo**2, axis=1))))
    sv = s[:rank]
    return Fit(
        parameters=theta,
        std_errors=std,
        names=names,
        rank=rank,
        condition_number=float(sv[0] / sv[-1]),
        observability_index=float(np.exp(np.mean(np.log(sv))) / np.sqrt(data.m)),
        residual_rms=rms,
        arm=chain.identified_arm(),
        covariance=cov,
        estimated=estimated,
        unidentifiable=_explain(V_null, info.scale, names),
        n_samples=data.q.shape[0],
        orientation_rms=orms,
        extra={
            "iterations": iterations,
            "singular_values": s,
            "nominal": model_arm,
            "determined": determined,
        },
    )


def _levenberg_marquardt(
    chain: Chain,
    data: _Data,
    w: float,
    scale: np.ndarray,
    rcond: float,
    r: np.ndarray,
    J: np.ndarray,
    max_iterations: int,
    tolerance: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Truncated-SVD Levenberg–Marquardt towards the minimum-norm solution.

    In scaled coordinates θ_s = D θ, with A_s = U S Vᵀ, the step is
    Δ_s = −Σ_{i<r} v_i (v_iᵀ A_sᵀ r)/(s_i² + μ) − β Σ_{i≥r} v_i v_iᵀ θ_s: damped
    Gauss–Newton in the determined directions, and a projection that removes
    the undetermined components of θ_s. Its fixed point satisfies A_sᵀ r = 0 and
    V₀ᵀ θ_s = 0: the least-squares solution closest to the nominal arm.
    """
    theta = np.zeros(chain.n_params)
    cost = float(r @ r)
    ep = np.empty(0)
    mu = 0.0
    for it in range(1, max_iterations + 1):
        As = J / scale
        s, V = _right_svd(As)
        lam = s**2
        rank = int(np.count_nonzero(s > rcond * s[0]))
        V_row, V_null = V[:, :rank], V[:, rank:]
        gr = V_row.T @ (As.T @ r)
        null_part = V_null @ (V_null.T @ (theta * scale))
        beta = 1.0
        while True:
            step_s = -V_row @ (gr / (lam[:rank] + mu)) - beta * null_part
            trial = theta + step_s / scale
            chain.set(trial)
            r_new, J_new, ep = _residual(chain, data, w)
            cost_new = float(r_new @ r_new)
            if cost_new <= cost * (1.0 + 1e-12) or cost_new < 1e-300:
                break
            mu = max(mu * 10.0, 1e-6 * s[0] ** 2)
            beta *= 0.5
            predicted = float(gr @ (gr / lam[:rank]))  # Gauss-Newton cost decrease
            if cost <= _FLOOR**2 * r.size or predicted <= 1e-10 * cost:  # at the minimum
                chain.set(theta)
                r_new, J_new, ep = _residual(chain, data, w)
                return theta, r_new, J_new, ep, it
            if mu > 1e8 * s[0] ** 2:
                chain.set(theta)
                raise IdentificationError(
                    f"kinematics: Levenberg-Marquardt could not reduce the residual after "
                    f"{it} iterations (RMS {np.sqrt(cost / r.size):.3g}); the nominal arm may be "
                    "too far from the data (wrong end-effector frame or units?)"
                )
        size = np.linalg.norm(trial * scale)
        converged = np.linalg.norm(step_s) <= tolerance * (size + tolerance) or (
            cost - cost_new <= 1e-10 * cost
            and np.linalg.norm(null_part) <= tolerance * (size + 1.0)
        )
        theta, r, J, cost = trial, r_new, J_new, cost_new
        mu = mu / 10.0 if mu > 1e-9 * s[0] ** 2 else 0.0
        if converged:
            return theta, r, J, ep, it
    raise IdentificationError(
        f"kinematics: no convergence in {max_iterations} iterations (residual RMS "
        f"{np.sqrt(cost / r.size):.3g}); raise max_iterations or check the data"
    )


def _right_svd(As: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Singular values (descending, p of them, zero-padded) and right vectors V (p × p) of A_s.

    Through the R factor of A_s = Q R when A_s is tall: same s and V, and the
    LAPACK call stays p × p (fast, and immune to thread over-subscription).
    """
    m, p = As.shape
    R = np.linalg.qr(As, mode="r") if m > p else As
    _, s, Vt = np.linalg.svd(R, full_matrices=True)
    return np.concatenate([s, np.zeros(p - s.size)]), Vt.T


def _explain(V_null: np.ndarray, scale: np.ndarray, names: tuple[str, ...]) -> tuple[str, ...]:
    """The undetermined directions, one per line, in a sparse readable basis.

    The null-space basis (scaled) is rotated so that each direction has weight 1
    on one "pivot" parameter and 0 on the other pivots (QR with column pivoting),
    then mapped to physical units: moving the parameters along a listed
    direction leaves every measurement unchanged to first order.
    """
    k = V_null.shape[1]
    if k == 0:
        return ()
    _, _, piv = scipy.linalg.qr(V_null.T, mode="economic", pivoting=True)
    basis = V_null @ np.linalg.inv(V_null[piv[:k]])
    basis = basis / scale[:, None]
    return tuple(
        describe_direction(basis[:, i] / basis[piv[i], i], names, 1e-3, False) for i in range(k)
    )
