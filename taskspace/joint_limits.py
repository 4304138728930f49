"""The URDF's joint limits of an arm, per degree of freedom.

:class:`JointLimits` holds position, speed and effort limits in joint angles
(:mod:`taskspace.joints`), ``±inf`` where the URDF gives none, and their JSON form
(:class:`LimitsMeta`, kept in ``Result.meta``); :class:`taskspace.limits.LimitShaper`
applies them in the controller.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypedDict, cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .arm import Arm


def dof_limits(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """Per-DOF position limits ``(lower, upper)`` (nv,) in joint angles [rad or m].

    From the URDF (``model.lower/upperPositionLimit``); ``∓inf`` for a continuous joint
    or a joint without a usable range (lower ≥ upper, or not finite).
    """
    model = arm.model
    if model.nq == model.nv == arm.nv and _same_layout(model):
        # every coordinate is its own DOF (no continuous or spherical joint): the loop below
        # on the whole vector at once (the same elementwise values)
        a, b = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
        ok = np.isfinite(a) & np.isfinite(b) & (a < b)
        return np.where(ok, a, -np.inf), np.where(ok, b, np.inf)
    lo, hi = np.full(arm.nv, -np.inf), np.full(arm.nv, np.inf)
    for j in model.joints[1:]:
        if j.nq != j.nv:  # continuous joint: (cos θ, sin θ), any angle
            continue
        q_sl, v_sl = slice(j.idx_q, j.idx_q + j.nq), slice(j.idx_v, j.idx_v + j.nv)
        a, b = model.lowerPositionLimit[q_sl], model.upperPositionLimit[q_sl]
        ok = np.isfinite(a) & np.isfinite(b) & (a < b)
        lo[v_sl] = np.where(ok, a, -np.inf)
        hi[v_sl] = np.where(ok, b, np.inf)
    return lo, hi


def _same_layout(model: pin.Model) -> bool:
    """Does every joint have as many coordinates as DOFs, at the same indices?"""
    return bool(
        model.idx_qs.tolist() == model.idx_vs.tolist() and model.nqs.tolist() == model.nvs.tolist()
    )


def _positive_or_inf(values: ArrayLike, nv: int) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1)[:nv]
    return np.where(np.isfinite(arr) & (arr > 0), arr, np.inf)


class LimitsMeta(TypedDict):
    """The JSON form of :class:`JointLimits` (``None`` for a missing limit)."""

    lower: list[float | None]
    upper: list[float | None]
    velocity: list[float | None]
    effort: list[float | None]
    names: list[str]


@dataclass(frozen=True)
class JointLimits:
    """The limits of an arm per degree of freedom (nv,); ``±inf`` where there is none.

    Attributes
    ----------
    lower, upper :
        Position limits in joint angles [rad, m] (:func:`dof_limits`).
    velocity :
        Speed limits ``|q̇_i| ≤ velocity_i`` [rad/s, m/s] (URDF ``velocity``).
    effort :
        Torque limits ``|τ_i| ≤ effort_i`` [N·m, N] (URDF ``effort``).
    names :
        Joint names, in the order of q̇.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    names: tuple[str, ...]

    @classmethod
    def from_arm(cls, arm: Arm) -> JointLimits:
        """The URDF limits of ``arm`` (``model.effortLimit``, ``velocityLimit``, …)."""
        lo, hi = dof_limits(arm)
        nv = arm.nv
        return cls(
            lo,
            hi,
            _positive_or_inf(arm.model.velocityLimit, nv),
            _positive_or_inf(arm.model.effortLimit, nv),
            tuple(_dof_names(arm)),
        )

    def to_meta(self) -> LimitsMeta:
        """JSON-able form (``None`` for a missing limit), as kept in ``Result.meta``."""

        def plain(a: np.ndarray) -> list[float | None]:
            return [float(v) if math.isfinite(v) else None for v in a]

        return {
            "lower": plain(self.lower),
            "upper": plain(self.upper),
            "velocity": plain(self.velocity),
            "effort": plain(self.effort),
            "names": list(self.names),
        }

    @classmethod
    def from_meta(cls, meta: Mapping[str, object]) -> JointLimits:
        """Inverse of :meth:`to_meta` (``meta`` as read back from JSON: a :class:`LimitsMeta`)."""
        d = cast(LimitsMeta, meta)

        def arr(values: list[float | None], missing: float) -> np.ndarray:
            return np.array([missing if v is None else float(v) for v in values])

        return cls(
            arr(d["lower"], -np.inf),
            arr(d["upper"], np.inf),
            arr(d["velocity"], np.inf),
            arr(d["effort"], np.inf),
            tuple(d.get("names", ())),
        )


def _dof_names(arm: Arm) -> list[str]:
    names = []
    for jid in range(1, arm.model.njoints):
        nv = arm.model.joints[jid].nv
        name = str(arm.model.names[jid])
        names += [name] if nv == 1 else [f"{name}[{k}]" for k in range(nv)]
    return names


__all__ = ["JointLimits", "LimitsMeta", "dof_limits"]
