"""Joint angles ↔ configuration vectors, for arms whose q is not a list of angles.

Pinocchio stores a continuous (unbounded revolute) joint as ``(cos θ, sin θ)``: two
entries of ``q`` for one degree of freedom, so ``nq ≠ nv`` (Kinova Gen3: nq = 11, nv = 7).
The *joint angles* ``θ`` (nv,) are one number per degree of freedom, in the order of
``q̇`` and :attr:`~taskspace.Arm.joint_names`:

.. math:: θ = q \\ominus q_{neutral}, \\qquad q = q_{neutral} \\oplus θ

(``pin.difference`` / ``pin.integrate`` from the neutral configuration): the angle of a
revolute joint [rad], ``atan2(sin θ, cos θ) ∈ (−π, π]`` of a continuous one [rad], the
displacement of a prismatic one [m].

:func:`joint_layout` describes that map as plain data (JSON-able, stored in
``Result.meta["joints"]``) so a saved run can be shown in angles without the arm.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypedDict

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._validation import as_vector


class JointEntry(TypedDict):
    """One joint of :func:`joint_layout` (also stored in ``Result.meta["joint_layout"]``)."""

    name: str
    kind: str  #: "revolute", "continuous", "prismatic" or "other"
    unit: str  #: "rad", "m" or "" (other)
    idx_q: int
    idx_v: int
    nq: int
    nv: int


def joint_layout(model: pin.Model) -> list[JointEntry]:
    """One entry per joint: ``name``, ``kind`` (revolute/continuous/prismatic/other),
    ``idx_q``, ``idx_v``, ``nq``, ``nv`` and ``unit`` ("rad" or "m")."""
    out: list[JointEntry] = []
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        short = j.shortname()
        if (j.nq, j.nv) == (2, 1) and ("RUB" in short or "Unbounded" in short):
            kind, unit = "continuous", "rad"
        elif "Prismatic" in short:
            kind, unit = "prismatic", "m"
        elif "Revolute" in short:
            kind, unit = "revolute", "rad"
        else:
            kind, unit = "other", ""
        out.append({
            "name": str(model.names[jid]),
            "kind": kind,
            "unit": unit,
            "idx_q": int(j.idx_q),
            "idx_v": int(j.idx_v),
            "nq": int(j.nq),
            "nv": int(j.nv),
        })  # fmt: skip
    return out


def angles_from_layout(layout: Sequence[JointEntry], q: ArrayLike) -> np.ndarray:
    """Joint angles of configurations ``q`` ((nq,) or (K, nq)) → (nv,) or (K, nv).

    Continuous joints give ``atan2(sin, cos)``; one-DOF joints are copied; other joints
    (spherical, free) are not angles and give NaN.
    """
    q = np.asarray(q, dtype=float)
    nv = sum(int(e["nv"]) for e in layout)
    out = np.full((*q.shape[:-1], nv), np.nan)
    for e in layout:
        iq, iv = int(e["idx_q"]), int(e["idx_v"])
        if e["kind"] == "continuous":
            out[..., iv] = np.arctan2(q[..., iq + 1], q[..., iq])
        elif int(e["nq"]) == int(e["nv"]) == 1:
            out[..., iv] = q[..., iq]
    return out


def angles(model: pin.Model, q: ArrayLike) -> np.ndarray:
    """``θ = q ⊖ q_neutral`` (nv,) of one configuration (module docstring)."""
    q = as_vector("q", q, model.nq)
    return pin.difference(model, pin.neutral(model), q)


def q_from_angles(model: pin.Model, theta: ArrayLike) -> np.ndarray:
    """``q = q_neutral ⊕ θ`` (nq,) from joint angles θ (nv,) [rad, m]."""
    theta = as_vector(
        "joint angles (one per degree of freedom, Arm.joint_names order)", theta, model.nv
    )
    return pin.integrate(model, pin.neutral(model), theta)


__all__ = ["angles", "angles_from_layout", "joint_layout", "q_from_angles"]
