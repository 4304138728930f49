"""Kinematic calibration of any serial URDF arm by nonlinear least squares.

Unknowns are the deviations δ of every joint placement (and of the end-effector
frame) from the nominal arm, six per placement (see :mod:`._chain`). Data are N
joint configurations (encoders) with the measured end-effector position
(camera) and optionally orientation. The fit solves

.. math:: \\min_δ \\sum_k ‖p(q_k; δ) − p_k‖² + w² ‖\\log_3(R(q_k; δ) R_kᵀ)‖²

by Levenberg–Marquardt with the analytic identification Jacobian. Many of the
6(n + 1) placement parameters cannot be seen in end-effector data (position
only: at most 4 per revolute joint + 3 remain, Everett & Hollerbach); the
column-scaled Jacobian at the nominal arm is factorised by QR with column
pivoting, the r = rank pivot columns are estimated and the others are held at
their nominal values, which makes the solution unique. ``Fit.unidentifiable``
says, for each held parameter, which combination of estimated ones has the
same effect on the data.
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
            o = np.asarray(orientation, dtype=float)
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
        r identified ones; ``arm`` is ``model_arm`` with the identified placements.

    Raises
    ------
    IdentificationError
        Too few samples (m ≤ r measurement rows), no identifiable parameter, or
        a solver that did not converge.
    DimensionError, NonFiniteError
        On a shape mismatch or NaN / Inf in the data.
    """
    w = positive("orientation_weight", orientation_weight)
    positive("rcond", rcond)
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
    _, _, piv = scipy.linalg.qr(J0 / info.scale, mode="economic", pivoting=True)
    free = np.zeros(p, dtype=bool)
    free[piv[:rank]] = True
    theta, r, J, ep, iterations = _levenberg_marquardt(
        chain, data, w, free, r0, J0, max_iterations, tolerance
    )
    Jf = J[:, free]
    final = analyse(Jf, rcond)
    dof = data.m - rank
    sigma2 = float(r @ r) / dof
    cov = np.zeros((p, p))
    cov[np.ix_(free, free)] = sigma2 * np.linalg.pinv(Jf.T @ Jf)
    std = np.full(p, np.nan)
    std[free] = np.sqrt(np.clip(np.diag(cov)[free], 0.0, None))
    rms = float(np.sqrt(np.mean(np.sum(ep**2, axis=1))))
    orms = float("nan")
    if data.R is not None:
        eo = r.reshape(data.q.shape[0], -1)[:, len(data.rows) :] / w
        orms = float(np.sqrt(np.mean(np.sum(eo**2, axis=1))))
    return Fit(
        parameters=theta,
        std_errors=std,
        names=names,
        rank=rank,
        condition_number=final.condition_number,
        observability_index=final.observability_index,
        residual_rms=rms,
        arm=chain.identified_arm(),
        covariance=cov,
        estimated=free,
        unidentifiable=_explain(J0, info.scale, free, names),
        n_samples=data.q.shape[0],
        orientation_rms=orms,
        extra={"iterations": iterations, "singular_values": info.singular_values},
    )


def _levenberg_marquardt(
    chain: Chain,
    data: _Data,
    w: float,
    free: np.ndarray,
    r: np.ndarray,
    J: np.ndarray,
    max_iterations: int,
    tolerance: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Marquardt-scaled LM on the free parameters; returns θ, r, J, position errors, iterations."""
    theta = np.zeros(chain.n_params)
    cost = float(r @ r)
    ep = np.empty(0)
    mu = 1e-8
    for it in range(1, max_iterations + 1):
        Jf = J[:, free]
        D = np.linalg.norm(Jf, axis=0)
        D[D == 0] = 1.0
        As = Jf / D
        g = As.T @ r
        H = As.T @ As
        while True:
            step_s = -np.linalg.solve(H + mu * np.eye(H.shape[0]), g)
            trial = theta.copy()
            trial[free] += step_s / D
            chain.set(trial)
            r_new, J_new, ep = _residual(chain, data, w)
            cost_new = float(r_new @ r_new)
            if cost_new <= cost or cost_new < 1e-300:
                break
            mu *= 10.0
            if mu > 1e12:
                chain.set(theta)
                raise IdentificationError(
                    f"kinematics: Levenberg-Marquardt could not reduce the residual after "
                    f"{it} iterations (RMS {np.sqrt(cost / r.size):.3g}); the nominal arm may be "
                    "too far from the data (wrong end-effector frame or units?)"
                )
        small = np.linalg.norm(step_s) <= tolerance * (np.linalg.norm(trial[free] * D) + tolerance)
        print(it, cost, cost_new, mu, np.linalg.norm(step_s))
        converged = small or cost - cost_new <= 1e-10 * cost
        theta, r, J, cost = trial, r_new, J_new, cost_new
        mu = max(mu / 10.0, 1e-12)
        if converged:
            return theta, r, J, ep, it
    raise IdentificationError(
        f"kinematics: no convergence in {max_iterations} iterations (residual RMS "
        f"{np.sqrt(cost / r.size):.3g}); raise max_iterations or check the data"
    )


def _explain(J: np.ndarray, scale: np.ndarray, free: np.ndarray, names: tuple[str, ...]) -> tuple[str, ...]:
    """For each held parameter j: the estimated combination with the same data effect."""
    As = J / scale
    coef, *_ = np.linalg.lstsq(As[:, free], As[:, ~free], rcond=None)
    free_names = tuple(n for n, f in zip(names, free, strict=True) if f)
    out = []
    for col, j in enumerate(np.flatnonzero(~free)):
        if np.linalg.norm(J[:, j]) == 0.0:
            out.append(f"{names[j]}: no effect on the measurements")
            continue
        c = coef[:, col] * scale[j] / scale[free]
        out.append(f"{names[j]} acts like {describe_direction(c, free_names, 1e-3, False)}")
    return tuple(out)


def check_positive_int(name: str, value: Any) -> int:
    """``value`` as an int ≥ 1 (ParameterError otherwise)."""
    if not isinstance(value, (int, np.integer)) or value < 1:
        raise ParameterError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)
