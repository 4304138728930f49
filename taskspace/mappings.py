"""Task-to-joint mappings: J⁻¹, pseudo-inverse, damped least squares and Jᵀ (section 4).

Each mapping turns a task-space vector ``f`` (the PID output, shape ``(m,)``) into a
joint-space vector ``u = T(J) f`` (shape ``(n,)``) for a task Jacobian ``J`` of shape
``(m, n)``:

=========================  ===========================================  ==================
mapping                    T(J)                                         paper
=========================  ===========================================  ==================
:class:`Inverse`           J⁻¹ (square J only)                          eq. (18)
:class:`PseudoInverse`     J⁺ = V Σ⁺ Uᵀ (SVD, small σ cut off)          section 1, [2]
:class:`DampedLeastSquares` Jᵀ (J Jᵀ + λ² I)⁻¹                          —
:class:`Transpose`         Jᵀ (force → torque, eq. (19))                eq. (20), (22)
=========================  ===========================================  ==================

J⁻¹, J⁺ and DLS treat ``f`` as a task displacement-like quantity (eq. (15):
δq = J⁻¹ δX) and return its joint-space image; Jᵀ treats ``f`` as a task force and
returns the work-conjugate joint torque (τᵀ q̇ = fᵀ ẋ). How the controller turns either
result into a torque is documented in :mod:`taskspace.controller`.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import scipy.linalg.lapack as lapack
from numpy.typing import ArrayLike

from ._mapping_base import Mapping
from ._validation import as_matrix, positive
from .errors import MappingError, ParameterError, SingularJacobianError
from .osc import OperationalSpace

Adaptive = Literal["manipulability", "sigma"]


class Transpose(Mapping):
    """Transposed Jacobian, eq. (19)-(20): ``τ = Jᵀ f``.

    Maps a task force/wrench ``f`` [N, N·m] to the joint torques [N·m] that do the same
    work (τᵀ q̇ = fᵀ J q̇). Defined for every J, singular or rectangular; costs one
    matrix-vector product (no factorisation).
    """

    name = "transpose"
    inverts = False

    def task_to_joint(self, J: np.ndarray, f: np.ndarray) -> np.ndarray:
        return np.dot(f, J)  # = f @ J, bit for bit; np.dot dispatches ~0.2 µs faster

    def matrix(self, J: ArrayLike) -> np.ndarray:
        return as_matrix("J", J).T.copy()


class Inverse(Mapping):
    """Inverse Jacobian, eq. (18): ``u = J⁻¹ f`` for a square J (LU solve, no explicit inverse).

    Parameters
    ----------
    max_condition :
        Largest accepted condition number of J. The check costs one LAPACK ``gecon``
        estimate of the 1-norm condition number κ₁ on the LU factors already computed
        for the solve; when ``κ₁ > max_condition / n`` the exact 2-norm κ₂ = σ_max/σ_min
        is computed (κ₁/n ≤ κ₂ ≤ n κ₁) and the Jacobian is rejected if
        ``κ₂ > max_condition``.
    fallback :
        Opt-in: a mapping (e.g. ``DampedLeastSquares(damping=0.01)``) used instead of
        raising when J is too ill-conditioned. ``None`` (default) raises.

    Raises
    ------
    MappingError
        If J is not square (J⁻¹ is undefined for a rectangular J; use ``"pinv"``,
        ``"dls"`` or ``"transpose"``).
    SingularJacobianError
        If J is (numerically) singular and no fallback is set; carries
        ``condition_number`` (2-norm).

    Attributes
    ----------
    used_fallback :
        True if the last call went through ``fallback``.
    """

    name = "inverse"

    def __init__(self, max_condition: float = 1e6, fallback: Mapping | None = None) -> None:
        if not np.isfinite(max_condition) or max_condition <= 1.0:
            raise ParameterError(f"max_condition must be finite and > 1, got {max_condition!r}")
        if fallback is not None and not isinstance(fallback, Mapping):
            raise ParameterError(f"fallback must be a Mapping or None, got {fallback!r}")
        self.max_condition = float(max_condition)
        self.fallback = fallback
        self.used_fallback = False

    def __repr__(self) -> str:
        return f"Inverse(max_condition={self.max_condition:g}, fallback={self.fallback!r})"

    def task_to_joint(self, J: np.ndarray, f: np.ndarray) -> np.ndarray:
        m, n = J.shape
        if m != n:
            raise MappingError(
                f"the inverse Jacobian needs a square J, got a {m}x{n} Jacobian "
                f"({m} task rows, {n} joints); use mapping='pinv', 'dls' or 'transpose' "
                "for a rectangular J, or choose a task with as many rows as joints"
            )
        self.used_fallback = False
        lu, piv, info = lapack.dgetrf(J)
        singular = info > 0
        if not singular:
            anorm = np.abs(J).sum(axis=0).max()
            rcond, _ = lapack.dgecon(lu, anorm, norm="1")
            singular = rcond * self.max_condition < n and self._condition(J) > self.max_condition
        if singular:
            if self.fallback is not None:
                self.used_fallback = True
                return self.fallback.task_to_joint(J, f)
            cond = self._condition(J)
            raise SingularJacobianError(
                f"the Jacobian is singular or ill-conditioned (condition number {cond:.3g} > "
                f"max_condition {self.max_condition:.3g}); the inverse mapping J⁻¹ is undefined "
                "here. Keep the trajectory away from singularities, or use mapping='dls' / "
                "'transpose', or Inverse(fallback=DampedLeastSquares(damping=...))",
                condition_number=cond,
            )
        u, _ = lapack.dgetrs(lu, piv, f)
        return u

    @staticmethod
    def _condition(J: np.ndarray) -> float:
        s = np.linalg.svd(J, compute_uv=False)
        return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


class PseudoInverse(Mapping):
    """Moore–Penrose pseudo-inverse: ``u = J⁺ f`` via the SVD ``J = U Σ Vᵀ``.

    ``J⁺ f = V Σ⁺ Uᵀ f`` with singular values ``σ_i < rcond · σ_max`` treated as zero,
    so a singular J does not explode along the lost direction but that direction is not
    controlled. Minimum-norm least-squares solution of ``J u = f`` for any shape of J.

    Parameters
    ----------
    rcond :
        Relative cut-off for small singular values (default 1e-6).
    """

    name = "pinv"

    def __init__(self, rcond: float = 1e-6) -> None:
        if not (0.0 <= rcond < 1.0):
            raise ParameterError(f"rcond must be in [0, 1), got {rcond!r}")
        self.rcond = float(rcond)

    def __repr__(self) -> str:
        return f"PseudoInverse(rcond={self.rcond:g})"

    def task_to_joint(self, J: np.ndarray, f: np.ndarray) -> np.ndarray:
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        keep = s > self.rcond * s[0]
        return Vt[keep].T @ ((U[:, keep].T @ f) / s[keep])


class DampedLeastSquares(Mapping):
    """Damped least squares (Levenberg–Marquardt) inverse: ``u = Jᵀ (J Jᵀ + λ² I)⁻¹ f``.

    Minimises ``‖J u − f‖² + λ² ‖u‖²``. Its singular values are ``σ/(σ² + λ²) ≤ 1/(2λ)``,
    so ``‖u‖ ≤ ‖f‖ / (2λ)`` at any configuration, singular or not. Solved by Cholesky on
    the smaller of ``J Jᵀ + λ² I`` (m × m) and ``Jᵀ J + λ² I`` (n × n).

    Parameters
    ----------
    damping :
        λ [m] for a fixed damping, or the maximum damping λ_max when ``adaptive`` is set.
    adaptive :
        ``None``: fixed λ. Otherwise λ grows only near singularities:

        ``"manipulability"`` (Nakamura & Hanafusa 1986), with w = sqrt(det(J Jᵀ))::

            λ² = λ_max² (1 − w / w₀)²   if w < w₀,   else 0

        ``"sigma"`` (Chiaverini 1997), with σ_min the smallest singular value of J::

            λ² = λ_max² (1 − (σ_min / ε)²)   if σ_min < ε,   else 0
    threshold :
        w₀ for ``"manipulability"`` [m^m], ε for ``"sigma"`` [m]. Required when adaptive.

    Attributes
    ----------
    last_damping :
        λ used by the last call.
    """

    name = "dls"

    def __init__(
        self,
        damping: float = 0.01,
        adaptive: Adaptive | None = None,
        threshold: float | None = None,
    ) -> None:
        damping = positive("damping", damping)
        if adaptive not in (None, "manipulability", "sigma"):
            raise ParameterError(
                f"adaptive must be None, 'manipulability' or 'sigma', got {adaptive!r}"
            )
        if adaptive is not None and (threshold is None or not threshold > 0):
            raise ParameterError(
                f"adaptive={adaptive!r} needs threshold > 0 (w₀ for 'manipulability', "
                f"ε for 'sigma'), got {threshold!r}"
            )
        self.damping = float(damping)
        self.adaptive = adaptive
        self.threshold = None if threshold is None else float(threshold)
        self.last_damping = self.damping

    def __repr__(self) -> str:
        extra = (
            ""
            if self.adaptive is None
            else f", adaptive={self.adaptive!r}, threshold={self.threshold:g}"
        )
        return f"DampedLeastSquares(damping={self.damping:g}{extra})"

    def damping_squared(self, JJt: np.ndarray) -> float:
        """λ² for the given Gram matrix according to the damping rule.

        ``JJt`` is the smaller of ``J Jᵀ`` (m × m, m ≤ n) and ``Jᵀ J`` (n × n, a tall J):
        both have the non-zero eigenvalues σ_i², so w = sqrt(det) and σ_min are those of
        the rank-min(m, n) Jacobian.
        """
        lam2 = self.damping**2
        if self.adaptive is None:
            return lam2
        assert self.threshold is not None
        if self.adaptive == "manipulability":
            w = float(np.sqrt(max(np.linalg.det(JJt), 0.0)))
            return lam2 * (1.0 - w / self.threshold) ** 2 if w < self.threshold else 0.0
        sigma_min = float(np.sqrt(max(np.linalg.eigvalsh(JJt)[0], 0.0)))
        if sigma_min < self.threshold:
            return lam2 * (1.0 - (sigma_min / self.threshold) ** 2)
        return 0.0

    def task_to_joint(self, J: np.ndarray, f: np.ndarray) -> np.ndarray:
        m, n = J.shape
        if m <= n:
            JJt = J @ J.T
            lam2 = self.damping_squared(JJt)
            self.last_damping = float(np.sqrt(lam2))
            JJt.flat[:: m + 1] += lam2
            c, info = lapack.dpotrf(JJt, lower=1)
            if info != 0:  # λ = 0 at a singular J (adaptive far from threshold): least squares
                return np.linalg.lstsq(J, f, rcond=None)[0]
            y, _ = lapack.dpotrs(c, f, lower=1)
            return y @ J  # Jᵀ y
        JtJ = J.T @ J  # tall J (more task rows than joints)
        lam2 = self.damping_squared(JtJ)
        self.last_damping = float(np.sqrt(lam2))
        JtJ.flat[:: n + 1] += lam2
        c, info = lapack.dpotrf(JtJ, lower=1)
        if info != 0:
            return np.linalg.lstsq(J, f, rcond=None)[0]
        u, _ = lapack.dpotrs(c, f @ J, lower=1)
        return u


_NAMES: dict[str, type[Mapping]] = {
    "inverse": Inverse,
    "pinv": PseudoInverse,
    "dls": DampedLeastSquares,
    "transpose": Transpose,
}
MAPPING_NAMES: tuple[str, ...] = (*_NAMES, "osc")
"""The mapping names :func:`make_mapping` accepts (the one list: CLI choices, compare)."""

_ALIASES = {
    "inv": "inverse",
    "pseudoinverse": "pinv",
    "pseudo_inverse": "pinv",
    "damped_least_squares": "dls",
    "jt": "transpose",
    "operational_space": "osc",
}


def make_mapping(spec: str | Mapping) -> Mapping:
    """Return a :class:`Mapping` from a name or pass a Mapping instance through.

    Parameters
    ----------
    spec :
        ``"inverse"`` (J⁻¹), ``"pinv"`` (J⁺), ``"dls"`` (damped least squares,
        λ = 0.01 m), ``"transpose"`` (Jᵀ), ``"osc"`` (operational space,
        :class:`~taskspace.osc.OperationalSpace`), or a :class:`Mapping` instance.

    Raises
    ------
    MappingError
        For an unknown name (the message lists the valid ones).
    """
    if isinstance(spec, Mapping):
        return spec
    if isinstance(spec, str):
        key = spec.strip().lower()
        key = _ALIASES.get(key, key)
        if key in _NAMES:
            return _NAMES[key]()
        if key == "osc":
            return OperationalSpace()
    raise MappingError(
        f"unknown mapping {spec!r}; valid names are {sorted(MAPPING_NAMES)} (aliases: "
        f"{', '.join(f'{k}={v}' for k, v in _ALIASES.items())}; "
        "or pass a Mapping instance such as DampedLeastSquares(damping=0.05))"
    )


__all__ = [
    "MAPPING_NAMES",
    "DampedLeastSquares",
    "Inverse",
    "Mapping",
    "OperationalSpace",
    "PseudoInverse",
    "Transpose",
    "make_mapping",
]
