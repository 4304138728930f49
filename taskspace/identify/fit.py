"""The result of an identification, and the identifiability analysis behind it.

Every estimator in :mod:`taskspace.identify` linearises the measurement model
around its solution, x̂ = x(θ) + A δθ, and analyses the *identification
Jacobian* A (m measurement rows × p parameters) after scaling each column to
unit 2-norm, A_s = A D⁻¹ with D = diag(‖a_j‖): the scaling makes metres and
radians comparable. From the singular values σ₁ ≥ … ≥ σ_p of A_s:

* rank r = #{σ_i > rcond · σ₁}: the number of parameter combinations the data
  determine;
* condition number κ = σ₁ / σ_r of the estimated (free) columns;
* observability index O₁ = (σ₁ σ₂ ⋯ σ_r)^(1/r) / √m (Borm & Menq, 1991), the
  geometric mean of the scaled singular values per measurement row; larger is
  better, and maximising it is D-optimal experiment design.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from ..arm import Arm
    from ..description.dh import DH


_NEGLIGIBLE = 1e-9


@dataclass(frozen=True, repr=False)
class Fit:
    """An identified parameter set with its statistics and the identified arm.

    Attributes
    ----------
    parameters :
        Estimated parameters, shape (p,), units per ``names`` ([m] or [rad]).
        For :func:`~taskspace.identify.link_lengths` the link lengths (then the
        base offset); for :func:`~taskspace.identify.kinematics` the deviations of
        every joint placement from the nominal arm.
    std_errors :
        One-sigma standard errors, shape (p,): √diag(σ̂² (AᵀA)⁻¹) with
        σ̂² = RSS / (m − r), of the minimum-norm estimate for parameters determined
        only in a combination. NaN for parameters held fixed because they have no
        effect on the data (``estimated`` is False there).
    names :
        Parameter names, e.g. ``"L1"`` or ``"panda_joint3.y"``.
    rank :
        Number of parameter combinations the data determine (rank of the
        column-scaled identification Jacobian).
    condition_number :
        2-norm condition number of the column-scaled Jacobian of the estimated
        parameters.
    observability_index :
        O₁ = (σ₁⋯σ_r)^(1/r)/√m of the column-scaled Jacobian (dimensionless).
    residual_rms :
        RMS over the samples of the Euclidean position residual ‖x − x̂‖ [m].
    arm :
        The identified :class:`~taskspace.Arm`, usable by a controller and
        writable with ``arm.to_urdf``.
    covariance :
        Covariance of ``parameters``, shape (p, p); zero rows/columns for fixed
        parameters.
    estimated :
        Boolean mask, shape (p,): True where the parameter was estimated.
    unidentifiable :
        One line per fixed parameter saying which combination of estimated
        parameters has the same effect on the data (or that it has none).
    n_samples :
        Number of samples N used.
    orientation_rms :
        RMS of the orientation residual angle [rad], NaN without orientation data.
    converged :
        True when the solver met its stopping rule; False when it ran out of
        iterations (the best fit so far is returned, with a warning).
    outliers :
        Indices of the samples that a robust loss rejected (their residual norm is
        beyond ``extra["outlier_threshold"]`` [m]); empty for least squares.
    dh :
        The fitted :class:`~taskspace.DH` table (from :func:`~taskspace.identify.dh`),
        else None.
    extra :
        Solver details: ``iterations``, ``singular_values``, ``weights`` (robust
        weight per sample), ``inlier_rms`` [m], ``noise_sigma`` [m] (robust fits).
    """

    parameters: np.ndarray
    std_errors: np.ndarray
    names: tuple[str, ...]
    rank: int
    condition_number: float
    observability_index: float
    residual_rms: float
    arm: Arm
    covariance: np.ndarray
    estimated: np.ndarray
    unidentifiable: tuple[str, ...] = ()
    n_samples: int = 0
    orientation_rms: float = float("nan")
    extra: dict[str, object] = field(default_factory=dict)
    converged: bool = True
    outliers: tuple[int, ...] = ()
    dh: DH | None = None

    def __getitem__(self, name: str) -> float:
        """Value of the parameter called ``name``."""
        try:
            return float(self.parameters[self.names.index(name)])
        except ValueError:
            raise KeyError(f"no parameter {name!r}; parameters are {list(self.names)}") from None

    def summary(self) -> str:
        """A human-readable table of the estimate, its standard errors and diagnostics."""
        lines = [
            f"identification from {self.n_samples} samples: rank {self.rank} of "
            f"{len(self.names)}, condition number {self.condition_number:.3g}, "
            f"observability index {self.observability_index:.3g}, "
            f"residual RMS {self.residual_rms:.3g} m"
            + ("" if self.converged else " (NOT converged: best fit so far)")
        ]
        if self.outliers:
            lines.append(
                f"  {len(self.outliers)} outlier sample(s) rejected by the robust loss: "
                f"{list(self.outliers)}"
            )
        alone = np.asarray(self.extra.get("determined", self.estimated), dtype=bool)
        if not alone.all():
            lines.append(
                "  (± one-sigma standard error; where the data determine only combinations of "
                "parameters (marked 'in a combination'; the undetermined combinations are "
                "listed as 'unidentifiable') the estimate is the one closest to the nominal "
                "arm; 'fixed' parameters have no effect on the data)"
            )
        for name, value, std, est, det in zip(
            self.names, self.parameters, self.std_errors, self.estimated, alone, strict=True
        ):
            tag = f"± {std:.3g}" if est else "(fixed: no effect on the data)"
            if est and not det:
                tag += " (in a combination)"
            lines.append(f"  {name:>24s} = {value: .9g} {tag}")
        lines.extend(f"  unidentifiable: {u}" for u in self.unidentifiable)
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"Fit(p={len(self.names)}, rank={self.rank}, "
            f"condition_number={self.condition_number:.3g}, "
            f"observability_index={self.observability_index:.3g}, "
            f"residual_rms={self.residual_rms:.3g}, n_samples={self.n_samples})"
        )


class Identifiability(NamedTuple):
    """Column-scaled SVD analysis of an identification Jacobian A (m × p).

    Attributes
    ----------
    rank :
        Number of scaled singular values above ``rcond · σ₁``.
    singular_values :
        Singular values of the column-scaled Jacobian, descending, shape (min(m, p),).
    scale :
        Column norms D, shape (p,) (zero columns get scale 1).
    condition_number :
        σ₁ / σ_r (inf when r = 0).
    observability_index :
        (σ₁⋯σ_r)^(1/r) / √m.
    nullspace :
        Unobservable directions in *unscaled* parameter units, shape (p, p − r),
        columns of unit norm.
    """

    rank: int
    singular_values: np.ndarray
    scale: np.ndarray
    condition_number: float
    observability_index: float
    nullspace: np.ndarray


def analyse(A: np.ndarray, rcond: float) -> Identifiability:
    """Column-scaled SVD of the identification Jacobian ``A`` (see module docstring).

    Columns whose norm is below 1e-9 of the largest (rounding noise, e.g. a rotation
    about an axis through the measured point) count as zero instead of being
    scaled up to unit norm.
    """
    m, p = A.shape
    scale = np.linalg.norm(A, axis=0)
    negligible = scale <= _NEGLIGIBLE * max(float(scale.max(initial=0.0)), 1e-300)
    scale[negligible] = 1.0
    As = A / scale
    As[:, negligible] = 0.0
    if m > p:  # same singular values and right vectors as A_s, cheaper: A_s = Q R
        As = np.linalg.qr(As, mode="r")
    _, s, Vt = np.linalg.svd(As, full_matrices=m < p)
    return _from_svd(s, Vt, scale, m, rcond)


def analyse_normal(G: np.ndarray, m: int, rcond: float) -> Identifiability:
    """The same analysis from the normal matrix G = AᵀA (cheap when m ≫ p).

    Accurate for condition numbers up to about 1e6 (the eigenvalues of G carry
    κ²); callers re-run :func:`analyse` on A itself when κ is larger.
    """
    p = G.shape[0]
    scale = np.sqrt(np.clip(np.diag(G), 0.0, None))
    scale[scale == 0.0] = 1.0
    Gs = G / np.outer(scale, scale)
    lam, V = np.linalg.eigh(Gs)
    order = np.argsort(lam)[::-1]
    s = np.sqrt(np.clip(lam[order], 0.0, None))
    return _from_svd(s, V[:, order].T, scale, max(m, p), rcond)


def _from_svd(
    s: np.ndarray, Vt: np.ndarray, scale: np.ndarray, m: int, rcond: float
) -> Identifiability:
    p = Vt.shape[0]
    smax = s[0] if s.size else 0.0
    r = int(np.count_nonzero(s > rcond * smax)) if smax > 0 else 0
    cond = float(s[0] / s[r - 1]) if r > 0 else float("inf")
    obs = float(np.exp(np.mean(np.log(s[:r]))) / np.sqrt(m)) if r > 0 else 0.0
    null = Vt[r:].T / scale[:, None] if r < p else np.zeros((p, 0))
    if null.size:
        null = null / np.linalg.norm(null, axis=0)
    return Identifiability(r, s, scale, cond, obs, null)


def describe_direction(
    v: np.ndarray, names: tuple[str, ...], tol: float = 1e-3, normalize: bool = True
) -> str:
    """Format a parameter direction ``v`` as ``0.707·L1 − 0.707·L2`` (small terms dropped)."""
    big = np.max(np.abs(v))
    v = v / big if normalize else v
    tol = tol if normalize else tol * big
    terms = [
        f"{'−' if c < 0 else '+'}{abs(c):.3g}·{n}"
        for c, n in zip(v, names, strict=True)
        if abs(c) > tol
    ]
    return " ".join(terms).lstrip("+")
