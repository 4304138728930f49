"""From a residual function to a :class:`~.fit.Fit`: solve, then the statistics of the estimate.

Shared by :func:`~taskspace.identify.kinematics` and :func:`~taskspace.identify.dh`.
With a robust loss and no ``loss_scale`` the scale is estimated: a least-squares
fit first, then c = χ_k,0.95 σ̂ with σ̂ = median_k ‖r_k‖ / median(χ_k) (the median
of the per-sample residual norm of k Gaussian rows of standard deviation σ), two
robust passes re-estimating σ̂. Samples whose residual norm exceeds
χ_k,1−10⁻⁴ σ̂ after the robust fit are reported as outliers (about one false
alarm per 10⁴ clean samples).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import TypedDict

import numpy as np
import scipy.linalg
import scipy.special

from .._validation import positive
from ..errors import IdentificationError, IdentificationWarning, ParameterError
from . import _advice
from ._data import Samples
from ._solver import LOSSES, Evaluate, Loss, Solution, Stall, right_svd, solve
from .fit import analyse, describe_direction


class SolverOptions(TypedDict):
    """The solver settings of a fit, checked by :func:`validate_options`."""

    rcond: float
    max_iterations: int
    tolerance: float
    loss: str
    loss_scale: float | None


class _Statistics(TypedDict):
    parameters: np.ndarray
    std_errors: np.ndarray
    names: tuple[str, ...]
    rank: int
    condition_number: float
    observability_index: float
    residual_rms: float
    covariance: np.ndarray
    estimated: np.ndarray
    unidentifiable: tuple[str, ...]
    n_samples: int
    orientation_rms: float
    extra: dict[str, object]


class FitFields(_Statistics, total=False):
    """The :class:`~.fit.Fit` fields but ``arm`` (and ``dh``) that :func:`estimate` returns."""

    converged: bool
    outliers: tuple[int, ...]


LARGE_RESIDUAL = 5e-3
"""[m] residual RMS after the fit beyond which the data or the model are suspect."""
ILL_CONDITIONED = 1e5
"""Condition number of the column-scaled Jacobian beyond which the poses are called poor."""
OUTLIER_TAIL = 1e-4
"""Tail probability of a clean sample's residual norm beyond the outlier threshold."""


def estimate(
    label: str,
    evaluate: Evaluate,
    names: tuple[str, ...],
    data: Samples,
    w: float,
    options: SolverOptions,
    advise: Callable[[], list[str]],
) -> FitFields:
    """Solve and return the :class:`~.fit.Fit` fields except ``arm`` (module docstring).

    ``options``: rcond, max_iterations, tolerance, loss, loss_scale (validated).
    ``advise()`` lists reasons the data may not fit the model (for error messages).
    """
    p = len(names)
    rcond = options["rcond"]
    r0, J0 = evaluate(np.zeros(p))
    ep0, _ = data.split(r0, w)
    wrong_units = _advice.units(ep0 + data.x, data.x)
    if wrong_units:
        raise IdentificationError(f"{label}: {wrong_units[0]}")
    info = analyse(J0, rcond)
    _check_rows(label, info.rank, data, p)
    k = data.rows_per_sample
    run = _runner(label, evaluate, k, info.scale, options, advise)
    loss = options["loss"]
    sol, sigma = _passes(run, p, k, loss, options["loss_scale"])
    if not sol.converged:
        _warn_not_converged(label, sol, options["max_iterations"], advise)
    fields = _statistics(label, sol, info.scale, names, data, w, rcond)
    _warn_quality(label, fields, info.scale, names, advise)
    _mark_outliers(sol, fields, data, w, k, sigma, robust=loss != "linear")
    return fields


def _warn_not_converged(
    label: str, sol: Solution, max_iterations: int, advise: Callable[[], list[str]]
) -> None:
    """IdentificationWarning: the solver stopped at ``max_iterations`` (stack level: the
    caller of the fit)."""
    warnings.warn(
        f"{label}: no convergence in {max_iterations} iterations; returning the "
        f"best fit so far (residual RMS {np.sqrt(np.mean(sol.r**2)):.3g}); raise "
        "max_iterations, or check the data: " + "; ".join(advise() or ["no anomaly found"]),
        IdentificationWarning,
        stacklevel=4,
    )


def _warn_quality(
    label: str,
    fields: FitFields,
    scale: np.ndarray,
    names: tuple[str, ...],
    advise: Callable[[], list[str]],
) -> None:
    """IdentificationWarning for a condition number above ILL_CONDITIONED or a residual
    RMS above LARGE_RESIDUAL [m] (stack level: the caller of the fit)."""
    if fields["condition_number"] > ILL_CONDITIONED:
        worst = np.nanargmax(fields["std_errors"] * scale)
        warnings.warn(
            f"{label}: the poses barely determine some parameter combinations (condition "
            f"number {fields['condition_number']:.3g}; largest scaled standard error on "
            f"{names[worst]!r}): spread the poses over the joint ranges (select_poses) or "
            "add orientation data",
            IdentificationWarning,
            stacklevel=4,
        )
    if fields["residual_rms"] > LARGE_RESIDUAL:
        warnings.warn(
            f"{label}: the fit leaves {fields['residual_rms']:.3g} m RMS, more than "
            "measurement noise usually is: "
            + "; ".join(advise() or ["check the data and the nominal model"]),
            IdentificationWarning,
            stacklevel=4,
        )


def _mark_outliers(
    sol: Solution,
    fields: FitFields,
    data: Samples,
    w: float,
    k: int,
    sigma: float,
    *,
    robust: bool,
) -> None:
    """Record the outliers (residual norm above χ_k,1−10⁻⁴ σ̂, robust fits only) and the
    inlier RMS [m] in ``fields``."""
    norms = np.linalg.norm(sol.r.reshape(-1, k), axis=1)
    outliers: tuple[int, ...] = ()
    if robust:
        threshold = chi_quantile(1.0 - OUTLIER_TAIL, k) * sigma
        outliers = tuple(int(i) for i in np.flatnonzero(norms > threshold))
        fields["extra"]["noise_sigma"] = sigma
        fields["extra"]["outlier_threshold"] = threshold
    inlier = np.setdiff1d(np.arange(data.n), outliers)
    ep, _ = data.split(sol.r, w)
    fields["extra"]["inlier_rms"] = float(np.sqrt(np.mean(np.sum(ep[inlier] ** 2, axis=1))))
    fields["converged"], fields["outliers"] = sol.converged, outliers


def _passes(
    run: Callable[[np.ndarray, Loss], Solution], p: int, k: int, loss: str, scale: float | None
) -> tuple[Solution, float]:
    """Least squares, or the robust passes of the module docstring; (solution, σ̂ or NaN)."""
    if loss == "linear":
        return run(np.zeros(p), Loss()), float("nan")
    if scale is not None:
        sol = run(np.zeros(p), Loss(loss, scale))
        return sol, _robust_sigma(sol.r, k)
    sol = run(np.zeros(p), Loss())
    for _ in range(2):
        sigma = _robust_sigma(sol.r, k)
        sol = run(sol.theta, Loss(loss, chi_quantile(0.95, k) * sigma))
    return sol, _robust_sigma(sol.r, k)


def _check_rows(label: str, rank: int, data: Samples, p: int) -> None:
    if rank == 0:
        raise IdentificationError(f"{label}: the measurements do not depend on any parameter")
    if data.m <= rank:
        need = rank // data.rows_per_sample + 1
        raise IdentificationError(
            f"{label}: {data.n} sample(s) give {data.m} measurement rows, but the "
            f"data determine {rank} parameter combinations; need more rows than parameters to "
            f"estimate them and the noise: provide at least {need} well-spread samples "
            f"(typically ≥ {3 * (p // data.rows_per_sample + 1)})"
        )


def _runner(
    label: str,
    evaluate: Evaluate,
    k: int,
    scale: np.ndarray,
    options: SolverOptions,
    advise: Callable[[], list[str]],
) -> Callable[[np.ndarray, Loss], Solution]:
    def run(theta0: np.ndarray, loss: Loss) -> Solution:
        try:
            return solve(
                evaluate,
                theta0,
                k,
                scale,
                options["rcond"],
                options["max_iterations"],
                options["tolerance"],
                loss,
            )
        except Stall as stall:
            reasons = advise() or ["the nominal model may be too far from the data for a local fit"]
            raise IdentificationError(
                f"{label}: Levenberg-Marquardt could not lower the residual (RMS "
                f"{stall.rms:.3g}) after {stall.iterations} iterations although its model "
                "predicts a decrease: " + "; ".join(reasons)
            ) from None

    return run


def chi_quantile(probability: float, k: int) -> float:
    """Quantile of the χ distribution with k degrees of freedom: √(2 P⁻¹(k/2, probability))."""
    return float(np.sqrt(2.0 * scipy.special.gammaincinv(k / 2.0, probability)))


def _robust_sigma(r: np.ndarray, k: int) -> float:
    """σ̂ = median ‖r_k‖ / median(χ_k): per-row noise from the per-sample residual norms."""
    norms = np.linalg.norm(r.reshape(-1, k), axis=1)
    return max(float(np.median(norms)) / chi_quantile(0.5, k), 1e-15)


def _statistics(
    label: str,
    sol: Solution,
    scale: np.ndarray,
    names: tuple[str, ...],
    data: Samples,
    w: float,
    rcond: float,
) -> FitFields:
    """Rank, covariance, standard errors, conditioning and residual RMS at the solution."""
    sqrt_w = np.repeat(np.sqrt(sol.weights), data.rows_per_sample)
    s, V = right_svd(sqrt_w[:, None] * sol.J / scale)
    rank = int(np.count_nonzero(s > rcond * s[0]))  # at the solution (may exceed the nominal's)
    if data.m <= rank:
        raise IdentificationError(
            f"{label}: {data.m} measurement rows cannot estimate the {rank} parameter "
            "combinations the identified model exposes; need more rows: add samples"
        )
    rw = sqrt_w * sol.r
    sigma2 = float(rw @ rw) / (data.m - rank)
    V_row, V_null = V[:, :rank], V[:, rank:]
    cov = sigma2 * (V_row / s[:rank] ** 2) @ V_row.T / np.outer(scale, scale)
    # a parameter with a component in a determined direction is estimated (possibly only
    # in a combination with others); one with no component there has no effect: fixed
    estimated = np.linalg.norm(V_row, axis=1) > 1e-6
    ep, eo = data.split(sol.r, w)
    sv = s[:rank]
    return {
        "parameters": sol.theta,
        "std_errors": np.where(estimated, np.sqrt(np.clip(np.diag(cov), 0.0, None)), np.nan),
        "names": names,
        "rank": rank,
        "condition_number": float(sv[0] / sv[-1]),
        "observability_index": float(np.exp(np.mean(np.log(sv))) / np.sqrt(data.m)),
        "residual_rms": float(np.sqrt(np.mean(np.sum(ep**2, axis=1)))),
        "covariance": cov,
        "estimated": estimated,
        "unidentifiable": explain(V_null, scale, names),
        "n_samples": data.n,
        "orientation_rms": float("nan")
        if eo is None
        else float(np.sqrt(np.mean(np.sum(eo**2, axis=1)))),
        "extra": {
            "iterations": sol.iterations,
            "singular_values": s,
            "determined": np.linalg.norm(V_null, axis=1) < 1e-6,
            "weights": sol.weights,
        },
    }


def explain(V_null: np.ndarray, scale: np.ndarray, names: tuple[str, ...]) -> tuple[str, ...]:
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


def validate_options(
    rcond: float,
    max_iterations: int,
    tolerance: float,
    loss: str,
    loss_scale: float | None,
) -> SolverOptions:
    """The solver options, checked (positive numbers, an integer count, a known loss)."""
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)):
        raise ParameterError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    if max_iterations < 1:
        raise ParameterError(f"max_iterations must be >= 1, got {max_iterations!r}")
    if loss not in LOSSES:
        raise ParameterError(f"loss must be one of {LOSSES}, got {loss!r}")
    return {
        "rcond": positive("rcond", rcond),
        "max_iterations": int(max_iterations),
        "tolerance": positive("tolerance", tolerance),
        "loss": loss,
        "loss_scale": None if loss_scale is None else positive("loss_scale", loss_scale),
    }
