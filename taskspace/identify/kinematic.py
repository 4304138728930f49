"""Kinematic calibration of any serial URDF arm by nonlinear least squares.

Unknowns are the deviations δ of every joint placement (and of the end-effector
frame) from the nominal arm, six per placement (see :mod:`._chain`). Data are N
joint configurations (encoders) with the measured end-effector position
(camera) and optionally orientation. The fit solves

.. math:: \\min_δ \\sum_k ‖p(q_k; δ) − p_k‖² + w² ‖\\log_3(R(q_k; δ) R_kᵀ)‖²

(or a robust version of it, see :mod:`._solver`) by Levenberg–Marquardt with the
analytic identification Jacobian, stopping at the noise floor. Many of the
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

import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike
from threadpoolctl import threadpool_limits

from .._validation import positive
from ..errors import IdentificationWarning, ParameterError
from . import _advice
from ._chain import Chain
from ._data import Samples
from ._estimate import estimate, explain, validate_options
from .fit import Fit

if TYPE_CHECKING:
    from ..arm import Arm

__all__ = ["explain", "kinematics"]


def kinematics(
    model_arm: Arm,
    q: ArrayLike,
    x: ArrayLike,
    orientation: ArrayLike | None = None,
    *,
    orientation_weight: float = 1.0,
    rcond: float = 1e-7,
    max_iterations: int = 50,
    tolerance: float = 1e-10,
    loss: str = "linear",
    loss_scale: float | None = None,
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
        below it count as undetermined and are held at the nominal arm.
    max_iterations :
        Levenberg–Marquardt iteration limit. When reached, the best fit so far is
        returned with ``converged`` False and an :class:`~taskspace.IdentificationWarning`.
    tolerance :
        Stop when a step lowers the cost by less than this fraction, or the scaled
        step is below √tolerance of the scaled parameters (see :mod:`._solver`).
    loss :
        ``"linear"`` (least squares), ``"huber"`` or ``"soft_l1"``: robust losses on
        each sample's residual norm that bound the pull of gross outliers.
    loss_scale :
        The robust loss's scale c [m] (residual norm where it departs from least
        squares); default: estimated from the data (about 2.8 σ for position data).

    Returns
    -------
    Fit
        ``parameters`` are the deviations δ (p = 6(n + 1)) named
        ``"<joint>.x|y|z|rx|ry|rz"`` and ``"<ee>.…"``; ``estimated`` marks the
        parameters the data move (alone or in a combination; ``extra["determined"]``
        those determined alone), ``std_errors`` the standard errors of this
        minimum-norm estimate (NaN for parameters without effect on the data);
        ``arm`` is ``model_arm`` with the identified placements; ``outliers`` the
        indices of samples a robust loss rejected.

    Raises
    ------
    IdentificationError
        Too few samples (m ≤ r measurement rows), no identifiable parameter, or
        a solver that cannot lower the residual (with the likely reason: units,
        end-effector frame, a nominal arm far from the data).
    DimensionError, NonFiniteError
        On a shape mismatch or NaN / Inf in the data.
    """
    from ..arm import Arm as _Arm  # runtime import (the module imports Arm for typing only)

    if not isinstance(model_arm, _Arm):
        raise ParameterError(f"model_arm must be a taskspace.Arm, got {type(model_arm).__name__}")
    w = positive("orientation_weight", orientation_weight)
    options = validate_options(rcond, max_iterations, tolerance, loss, loss_scale)
    linear = [int(r) for r in model_arm.task_rows if r < 3]
    data = Samples(q, x, orientation, model_arm.nq, linear, model_arm.name)
    chain = Chain(model_arm)

    def evaluate(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        chain.set(theta)
        P, R, Jp, Jo = chain.evaluate(data.q)
        assert Jp is not None and Jo is not None
        return data.residual(P, R, Jp, Jo, w)

    def advise() -> list[str]:
        return _advice.for_arm(model_arm, data.q, data.x, data.rows)

    with threadpool_limits(1, user_api="blas"):  # small matrices: threads only contend
        fields = estimate("kinematics", evaluate, chain.names, data, w, options, advise)
        chain.set(fields["parameters"])
        _warn_large_change(fields["parameters"], chain.names, advise)
        fields["extra"]["nominal"] = model_arm
        return Fit(arm=chain.identified_arm(), **fields)


LARGE_CHANGE = (0.05, 0.2)
"""[m], [rad]: a placement change beyond these is a different arm, not a calibration."""


def _warn_large_change(
    theta: np.ndarray, names: tuple[str, ...], advise: Callable[[], list[str]]
) -> None:
    """Warn when the fit moves a placement by more than ``LARGE_CHANGE`` (with the advice)."""
    d = theta.reshape(-1, 6)
    shift, turn = np.linalg.norm(d[:, :3], axis=1), np.linalg.norm(d[:, 3:], axis=1)
    k = int(np.argmax(np.maximum(shift / LARGE_CHANGE[0], turn / LARGE_CHANGE[1])))
    if shift[k] > LARGE_CHANGE[0] or turn[k] > LARGE_CHANGE[1]:
        where = names[6 * k].rsplit(".", 1)[0]
        warnings.warn(
            f"kinematics: the fit moves the placement of {where!r} by {shift[k]:.3g} m and "
            f"{turn[k]:.3g} rad, far beyond manufacturing tolerances: "
            + "; ".join(advise() or ["check that the data and the nominal arm match"]),
            IdentificationWarning,
            stacklevel=3,
        )
