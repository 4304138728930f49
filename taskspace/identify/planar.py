"""Link lengths of a planar revolute chain by linear least squares, eq. (9)–(10).

The end point of a planar chain of n revolute joints is linear in its link
lengths L = [L₁ … L_n]ᵀ (eq. 6 and 9 for n = 2):

.. math::

    X = \\sum_i L_i \\begin{bmatrix}\\cos θ_i \\\\ \\sin θ_i\\end{bmatrix} + b,
    \\qquad θ_i = q_1 + \\dots + q_i,

with an optional unknown base offset b = [b_x, b_y]ᵀ. Stacking N samples gives
X = Φ(q) θ with Φ of shape (2N, n [+ 2]); eq. (10) is the case N = 1, n = 2
solved by inversion, here replaced by least squares over all samples.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_matrix, positive
from ..errors import DimensionError, IdentificationError
from .fit import Fit, Identifiability, analyse, analyse_normal, describe_direction

if TYPE_CHECKING:
    from ..arm import Arm

# Above this scaled condition number the normal equations lose too many digits;
# the SVD of the stacked regressor itself is used instead.
_NORMAL_EQUATIONS_MAX_COND = 1e3


def parameter_names(n_links: int, base_offset: bool) -> tuple[str, ...]:
    """Names of the planar parameters: ``L1 … Ln`` then ``base_x, base_y``."""
    names = tuple(f"L{i + 1}" for i in range(n_links))
    return (*names, "base_x", "base_y") if base_offset else names


def regressor(q: np.ndarray, base_offset: bool = False) -> np.ndarray:
    """The regressor Φ(q) of eq. (9): shape (N, 2, n [+ 2]) so that X_k = Φ_k θ.

    Parameters
    ----------
    q :
        Joint angles [rad], shape (N, n).
    base_offset :
        Append the two columns of an unknown base offset [m].
    """
    theta = np.cumsum(q, axis=1)
    N, n = q.shape
    Phi = np.zeros((N, 2, n + 2 * base_offset))
    Phi[:, 0, :n] = np.cos(theta)
    Phi[:, 1, :n] = np.sin(theta)
    if base_offset:
        Phi[:, 0, n] = 1.0
        Phi[:, 1, n + 1] = 1.0
    return Phi


def check_samples(
    q: ArrayLike, x: ArrayLike, n_links: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Validate planar samples: q (N, n) joint angles [rad], x (N, 2) end points [m]."""
    q = as_matrix("q", q, cols=n_links)
    x = as_matrix("x", x, cols=2)
    if q.shape[0] != x.shape[0]:
        raise DimensionError(
            f"q and x must hold the same number of samples, got {q.shape[0]} rows of q "
            f"and {x.shape[0]} rows of x"
        )
    if q.shape[1] < 1:
        raise DimensionError(f"q must have at least one column (one per joint), got {q.shape}")
    return q, x


def link_lengths(
    q: ArrayLike, x: ArrayLike, base_offset: bool = False, *, rcond: float = 1e-8
) -> Fit:
    """Identify the link lengths of a planar revolute chain from N samples, eq. (9)–(10).

    Solves min ‖X − Φ(q) θ‖² over θ = [L₁ … L_n (, b_x, b_y)] by linear least
    squares: eq. (10) generalised from one sample and two links to N samples
    and any number of links.

    Parameters
    ----------
    q :
        Measured joint angles [rad], shape (N, n) (encoders).
    x :
        Measured end-point positions [m] in the plane of motion, shape (N, 2)
        (camera; X₁, X₂ of eq. 6).
    base_offset :
        Also estimate an unknown position of joint 1 in the camera frame [m].
    rcond :
        Relative threshold on the column-scaled singular values below which a
        parameter direction counts as undetermined.

    Returns
    -------
    Fit
        ``parameters`` = [L₁ … L_n (, b_x, b_y)] [m] with standard errors
        σ̂ √diag((ΦᵀΦ)⁻¹), σ̂² = RSS/(2N − p); ``arm`` the identified planar arm
        (:meth:`Arm.two_link` for n = 2, a D-H built planar chain otherwise).

    Raises
    ------
    IdentificationError
        If there are too few samples, or the data cannot tell the lengths apart:
        the 2 × 2 matrix of eq. (11) is singular in every sample (q₂ = 0 or π
        throughout: the links stay aligned and only L₁ ± L₂ is seen).
    DimensionError, NonFiniteError
        On a shape mismatch or NaN / Inf in the data.
    """
    q, x = check_samples(q, x)
    rcond = positive("rcond", rcond)
    N, n = q.shape
    p = n + 2 * base_offset
    names = parameter_names(n, base_offset)
    m = 2 * N
    if m <= p:
        raise IdentificationError(
            f"link_lengths: {p} parameters ({', '.join(names)}) need more than {p} "
            f"measurement rows (2 per sample) to also estimate the noise; got N = {N} "
            f"sample(s). Provide at least {p // 2 + 1} samples."
        )
    Phi = regressor(q, base_offset)
    A = Phi.reshape(m, p)
    b = x.reshape(m)
    G = A.T @ A
    info = analyse_normal(G, m, rcond)
    if info.condition_number > _NORMAL_EQUATIONS_MAX_COND or info.rank < p:
        info = analyse(A, rcond)
    if info.rank < p:
        raise IdentificationError(_degenerate_message(q, names, info, base_offset))
    if info.condition_number > _NORMAL_EQUATIONS_MAX_COND:
        theta, *_ = np.linalg.lstsq(A, b, rcond=None)
        Ginv = np.linalg.pinv(G)
    else:
        Ginv = np.linalg.inv(G)
        theta = Ginv @ (A.T @ b)
    res = b - A @ theta
    sigma2 = float(res @ res) / (m - p)
    cov = sigma2 * Ginv
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    rms = float(np.sqrt(np.mean(np.sum(res.reshape(N, 2) ** 2, axis=1))))
    lengths = theta[:n]
    offset = theta[n:] if base_offset else np.zeros(2)
    return Fit(
        parameters=theta,
        std_errors=std,
        names=names,
        rank=info.rank,
        condition_number=info.condition_number,
        observability_index=info.observability_index,
        residual_rms=rms,
        arm=planar_arm(lengths, offset),
        covariance=cov,
        estimated=np.ones(p, dtype=bool),
        n_samples=N,
    )


def _degenerate_message(
    q: np.ndarray, names: tuple[str, ...], info: Identifiability, base: bool
) -> str:
    n = q.shape[1]
    combos = "; ".join(describe_direction(v, names) for v in info.nullspace.T)
    msg = (
        f"link_lengths: the data cannot tell the parameters apart: the regressor of eq. (9) "
        f"has rank {info.rank} < {len(names)} (column-scaled condition number "
        f"{info.singular_values[0] / max(info.singular_values[-1], 1e-300):.3g}). "
        f"Unobservable direction(s): {combos}."
    )
    if n >= 2:
        sines = np.abs(np.sin(q[:, 1:]))
        worst = [f"max |sin q{j + 2}| = {sines[:, j].max():.3g}" for j in range(n - 1)]
        msg += (
            " The determinant of eq. (11)-(12), cos θ_i sin θ_(i+1) − sin θ_i cos θ_(i+1) = "
            f"sin q_(i+1), vanishes in every sample ({', '.join(worst)}): adjacent links stay "
            "aligned (q = 0 or π), so only their summed or differenced lengths are seen."
        )
    elif base:
        msg += " With one link and a base offset, q1 must take at least two distinct values."
    return msg + " Add samples whose joint angles move away from 0 and π."


def planar_arm(lengths: ArrayLike, base_offset: ArrayLike = (0.0, 0.0)) -> Arm:
    """A planar revolute chain with the given link lengths [m] and base offset [m].

    For two links this is :meth:`Arm.two_link(l1, l2) <taskspace.Arm.two_link>`
    (the paper's arm, default masses); for other link counts a chain built from a
    D-H table (:class:`taskspace.DH`, uniform 1 kg links) with task ``"xy"`` and
    gravity (0, −9.81, 0) in the plane of motion, like the two-link arm.
    """
    from ..description.dh import DH

    L = np.asarray(lengths, dtype=float)
    b = np.asarray(base_offset, dtype=float)
    if np.any(L <= 0):
        raise IdentificationError(
            f"identified link lengths must be > 0 to build an arm, got {L.tolist()} [m]"
        )
    if L.size == 2:
        from ..arm import Arm

        arm = Arm.two_link(l1=float(L[0]), l2=float(L[1]))
        if np.any(b != 0.0):
            placements = arm.link_placements()
            first = placements[0].copy()
            first.translation = first.translation + np.array([b[0], b[1], 0.0])
            arm = arm.with_placements([first, *placements[1:-1]], placements[-1])
        return arm
    base = np.eye(4)
    base[:2, 3] = b
    return DH.planar(L, base=base).to_arm(task="xy", gravity=(0.0, -9.81, 0.0))
