"""Numerical guards: a non-finite result from finite inputs becomes a clear error.

Pinocchio computes in float64 without checks: ``rnea`` with v = 1e200 rad/s squares it
(1e400 overflows to Inf, then Inf - Inf = NaN) and ``aba`` with τ = 1e308 N·m divides it
by an inertia below 1. The guards cost one finite-sum test on the result; only a
non-finite result pays for the diagnosis.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from .errors import NumericalError, NumericalOverflowError

HUGE = 1e100
"""Input magnitude beyond which a non-finite result is blamed on overflow (its square,
1e200, is still finite; no physical joint quantity comes within 90 orders of it)."""


def finite_result(
    what: str, out: np.ndarray, inputs: Mapping[str, np.ndarray], model: pin.Model
) -> np.ndarray:
    """Return ``out`` if it is finite, else raise the error that explains why it is not.

    Raises
    ------
    NumericalOverflowError
        An input has entries beyond :data:`HUGE` (the computation overflowed float64).
    NumericalError
        The mass matrix M(q) is singular (a joint moves no mass or inertia), or another
        non-finite result from moderate inputs.
    """
    if np.isfinite(out).all():
        return out
    largest = {name: float(np.abs(x).max(initial=0.0)) for name, x in inputs.items()}
    name, size = max(largest.items(), key=lambda item: item[1])
    if size > HUGE:
        raise NumericalOverflowError(
            f"{what}: the result overflowed float64 (Inf/NaN) because {name} has entries up "
            f"to {size:.3g}; physical joint velocities, accelerations and torques are many "
            "orders of magnitude smaller: check the units and the source of these values"
        )
    dead = _singular_joints(model, inputs.get("q"))
    if dead:
        raise NumericalError(
            f"{what}: the mass matrix M(q) is singular: joint {', '.join(map(repr, dead))} "
            "moves links with zero total mass and inertia (see the UrdfWarning at load); "
            "give those links an <inertial>"
        )
    shown = ", ".join(f"|{k}| <= {v:.3g}" for k, v in largest.items())
    raise NumericalError(f"{what}: non-finite result from finite inputs ({shown})")


def _singular_joints(model: pin.Model, q: np.ndarray | None) -> list[str]:
    """Names of the joints whose diagonal entry of M(q) is not positive."""
    if q is None or model.nv == 0:
        return []
    with np.errstate(all="ignore"):
        diagonal = np.diag(pin.crba(model, model.createData(), q))
    dead = []
    for j in range(1, model.njoints):
        v = slice(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])
        if model.nvs[j] and not (diagonal[v] > 0).all():
            dead.append(str(model.names[j]))
    return dead


_UPPER: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def symmetric_from_upper(M: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle is that of ``M`` (n, n), e.g. CRBA's M(q).

    Bit for bit ``np.triu(M) + np.triu(M, 1).T`` (lower entries mirrored, ``+ 0.0`` turns
    a −0.0 into 0.0 as that sum does) in two array operations: the mask and a zero matrix
    are made once per size.
    """
    n = M.shape[0]
    if n not in _UPPER:
        _UPPER[n] = (np.triu(np.ones((n, n), dtype=bool)), np.zeros((n, n)))
    upper, zero = _UPPER[n]
    out = np.where(upper, M, M.T)
    return np.add(out, zero, out=out)
