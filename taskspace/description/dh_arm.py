"""Between D-H tables and arms: a table's Pinocchio model, and the table of a serial arm.

:func:`to_model` builds the model of a :class:`~taskspace.description.dh.DH` table (one
z-axis joint per row), :func:`from_arm` extracts the table of a serial chain with the same
forward kinematics (joint axes from Pinocchio, common normals from
:mod:`~taskspace.description.dh_frames`), and :func:`source_arm` puts a (fitted) table's
kinematics back into the arm it came from, in that arm's own joint frames. The
:class:`~taskspace.description.dh.DH` methods of the same names call these.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import as_vector
from ..errors import ParameterError
from . import dh_frames

if TYPE_CHECKING:
    from ..arm import Arm
    from .dh import DH

_JOINTS = {
    "revolute": pin.JointModelRZ,
    "continuous": pin.JointModelRUBZ,
    "prismatic": pin.JointModelPZ,
}


def to_model(dh: DH) -> tuple[pin.Model, int]:
    """The Pinocchio model of ``dh`` and the id of its end-effector frame (:meth:`DH.to_model`)."""
    model = pin.Model()
    model.name = dh.name
    model.gravity.linear = dh.gravity
    parent_frame = 0
    prev_B = dh.base
    jid = 0
    for i in range(dh.n):
        A, B = dh._split(i)
        nq = 2 if dh.joint_types[i] == "continuous" else 1
        lo = np.full(nq, -1.01) if nq == 2 else dh.lower[i : i + 1]
        hi = np.full(nq, 1.01) if nq == 2 else dh.upper[i : i + 1]
        jid = model.addJoint(
            jid,
            _JOINTS[dh.joint_types[i]](),
            pin.SE3(prev_B @ A),
            dh.joint_names[i],
            dh.effort[i : i + 1],
            dh.velocity[i : i + 1],
            lo,
            hi,
        )
        inertia = dh.inertias[i] if dh.inertias is not None else _default_inertia(B)
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent_frame = model.addBodyFrame(f"link{i + 1}", jid, pin.SE3.Identity(), parent_frame)
        prev_B = B
    ee_id = model.addFrame(
        pin.Frame(dh.ee, jid, parent_frame, pin.SE3(prev_B @ dh.tool), pin.OP_FRAME)
    )
    return model, ee_id


def _default_inertia(B: np.ndarray) -> pin.Inertia:
    """1 kg, isotropic 1e-3 kg·m², at the middle of the link (half of B's translation)."""
    return pin.Inertia(1.0, B[:3, 3] / 2.0, np.eye(3) * 1e-3)


def to_arm(dh: DH, task: str | Sequence[int], gravity: ArrayLike | None, name: str | None) -> Arm:
    """The :class:`~taskspace.Arm` of :func:`to_model` (:meth:`DH.to_arm`)."""
    from ..arm import Arm

    model, _ = to_model(dh)
    if gravity is not None:
        model.gravity.linear = as_vector("gravity", gravity, 3)
    return Arm(model, dh.ee, task, name=name or dh.name)


def source_arm(dh: DH) -> Arm:
    """``dh``'s source arm with the table's kinematics, in its frames (:meth:`DH.source_arm`)."""
    if dh.source is None:
        raise ParameterError("DH.source_arm: this table was not made by DH.from_arm")
    frames = dh.joint_frames()
    world = [F @ K for F, K in zip(frames[:-1], dh.source_offsets, strict=True)]
    placements = [pin.SE3(world[0])]
    placements += [pin.SE3(np.linalg.solve(world[j - 1], world[j])) for j in range(1, dh.n)]
    return dh.source.with_placements(placements, pin.SE3(np.linalg.solve(world[-1], frames[-1])))


def from_arm(cls: type[DH], arm: Arm, convention: str, parallel_tol: float) -> DH:
    """The D-H table of a serial arm with the same forward kinematics (:meth:`DH.from_arm`)."""
    model = arm.model
    n = model.njoints - 1
    types = _serial_joint_types(arm)
    data = model.createData()
    points, axes = dh_frames.joint_axes(model, data, types)
    ee = data.oMf[arm.ee_id].homogeneous.copy()
    extract = dh_frames.standard if convention == "standard" else dh_frames.modified
    rows, frames = extract(points, axes, ee[:3, 3], dh_frames.parallel_pairs(axes, parallel_tol))
    idx_q = [model.joints[j].idx_q for j in range(1, n + 1)]
    dh = cls(
        *rows.T,
        joint_types=types,
        convention=convention,
        base=frames[0],
        tool=np.linalg.solve(frames[n], ee),
        joint_names=[model.names[j] for j in range(1, n + 1)],
        ee=arm.ee,
        lower=model.lowerPositionLimit[idx_q],
        upper=model.upperPositionLimit[idx_q],
        effort=model.effortLimit.copy(),
        velocity=model.velocityLimit.copy(),
        gravity=model.gravity.linear.copy(),
        name=arm.name,
    )
    _keep_source(dh, arm, data)
    return dh


def _keep_source(dh: DH, arm: Arm, data: pin.Data) -> None:
    """Carry the arm's inertias over into the D-H joint frames and record the offsets
    K_j = ᴰᴴF_j⁻¹ F_j of the arm's own joint frames (``data`` holds q = neutral)."""
    own = dh.joint_frames()
    offsets = [np.linalg.solve(own[j - 1], data.oMi[j].homogeneous) for j in range(1, dh.n + 1)]
    dh.inertias = [pin.SE3(K).act(arm.model.inertias[j]) for j, K in enumerate(offsets, start=1)]
    dh.source = arm
    dh.source_offsets = offsets


def _serial_joint_types(arm: Arm) -> list[str]:
    """The D-H joint type of every joint; ParameterError unless the arm is a serial chain
    of 1-DOF joints ending at its end effector."""
    model = arm.model
    n = model.njoints - 1
    types = [_joint_type(model, j) for j in range(1, n + 1)]
    if any(model.parents[j] != j - 1 for j in range(1, n + 1)) or (
        model.frames[arm.ee_id].parentJoint != n
    ):
        raise ParameterError(
            f"DH.from_arm: {arm.name!r} is not a serial chain ending at {arm.ee!r} "
            f"(joint parents {list(model.parents)[1:]}); D-H tables describe serial chains"
        )
    return types


def _joint_type(model: pin.Model, j: int) -> str:
    short = model.joints[j].shortname()
    if model.joints[j].nv == 1:
        if short.startswith("JointModelRUB") or short == "JointModelRevoluteUnboundedUnaligned":
            return "continuous"
        if short.startswith("JointModelR"):
            return "revolute"
        if short.startswith("JointModelP"):
            return "prismatic"
    raise ParameterError(
        f"DH.from_arm: joint {model.names[j]!r} is a {short}; D-H tables need 1-DOF revolute, "
        "continuous or prismatic joints"
    )


__all__ = ["from_arm", "source_arm", "to_arm", "to_model"]
