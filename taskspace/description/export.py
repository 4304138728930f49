"""Write an :class:`~taskspace.Arm` back to URDF, through yourdfpy.

The URDF is generated from the Pinocchio model itself (joint placements, axes,
limits, inertias, frames), so whatever changed the model — identification,
:meth:`~taskspace.Arm.with_link_errors`, a D-H table — is what gets written.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import yourdfpy
from lxml import etree

from ..errors import UrdfError

if TYPE_CHECKING:
    from ..arm import Arm

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_type_and_axis(jmodel: pin.JointModel, name: str) -> tuple[str, np.ndarray]:
    short = jmodel.shortname()
    if short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return "revolute", np.array(_AXES[short[-1]])
    if short in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return "continuous", np.array(_AXES[short[-1]])
    if short in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return "prismatic", np.array(_AXES[short[-1]])
    if short == "JointModelRevoluteUnaligned":
        return "revolute", np.array(jmodel.axis)
    if short == "JointModelRevoluteUnboundedUnaligned":
        return "continuous", np.array(jmodel.axis)
    if short == "JointModelPrismaticUnaligned":
        return "prismatic", np.array(jmodel.axis)
    raise UrdfError(
        f"to_urdf: joint {name!r} is a {short}; only revolute, continuous and prismatic joints "
        "can be written to URDF"
    )


def _inertial(inertia: pin.Inertia) -> yourdfpy.Inertial | None:
    if inertia.mass <= 0.0:
        return None
    origin = np.eye(4)
    origin[:3, 3] = inertia.lever
    return yourdfpy.Inertial(
        origin=origin, mass=float(inertia.mass), inertia=np.array(inertia.inertia)
    )


def _body_frames(model: pin.Model) -> dict[int, int]:
    """Joint id → id of the BODY frame that is that joint's child link."""
    bodies: dict[int, int] = {}
    for fid, frame in enumerate(model.frames):
        if frame.type == pin.BODY and frame.parentJoint not in bodies:
            if frame.parentJoint == 0 or np.allclose(frame.placement.homogeneous, np.eye(4)):
                bodies[frame.parentJoint] = fid
    return bodies


def build_robot(arm: Arm) -> yourdfpy.Robot:
    """The yourdfpy Robot of an arm's Pinocchio model."""
    model = arm.model
    bodies = _body_frames(model)
    root = model.frames[bodies[0]].name if 0 in bodies else "base_link"
    link_of_joint = {0: root}
    links = [yourdfpy.Link(name=root)]
    joints = []
    for j in range(1, model.njoints):
        jname = model.names[j]
        child = model.frames[bodies[j]].name if j in bodies else f"{jname}_link"
        link_of_joint[j] = child
        jtype, axis = _joint_type_and_axis(model.joints[j], jname)
        iq, iv = model.joints[j].idx_q, model.joints[j].idx_v
        limit = yourdfpy.Limit(
            effort=float(model.effortLimit[iv]),
            velocity=float(model.velocityLimit[iv]),
            lower=float(model.lowerPositionLimit[iq]) if jtype != "continuous" else None,
            upper=float(model.upperPositionLimit[iq]) if jtype != "continuous" else None,
        )
        dyn = None
        if model.damping[iv] != 0.0 or model.friction[iv] != 0.0:
            dyn = yourdfpy.Dynamics(
                damping=float(model.damping[iv]), friction=float(model.friction[iv])
            )
        joints.append(
            yourdfpy.Joint(
                name=jname,
                type=jtype,
                parent=link_of_joint[model.parents[j]],
                child=child,
                origin=model.jointPlacements[j].homogeneous.copy(),
                axis=axis,
                limit=limit,
                dynamics=dyn,
            )
        )
        links.append(yourdfpy.Link(name=child, inertial=_inertial(model.inertias[j])))
    known = {link.name for link in links} | {jt.name for jt in joints}
    for fid, frame in enumerate(model.frames):
        if frame.type not in (pin.BODY, pin.OP_FRAME) or frame.name in known:
            continue
        parent = link_of_joint[frame.parentJoint]
        links.append(yourdfpy.Link(name=frame.name))
        joints.append(
            yourdfpy.Joint(
                name=f"{frame.name}_fixed_joint"
                if f"{frame.name}_fixed_joint" not in known
                else f"frame{fid}_fixed_joint",
                type="fixed",
                parent=parent,
                child=frame.name,
                origin=frame.placement.homogeneous.copy(),
            )
        )
        known.add(frame.name)
    return yourdfpy.Robot(name=arm.name, links=links, joints=joints)


def write_urdf(arm: Arm, path: Path) -> Path:
    """Write ``arm`` to ``path`` (parent folders must exist); return the path."""
    if not path.parent.is_dir():
        raise UrdfError(f"cannot write {path}: folder {path.parent} does not exist")
    urdf = yourdfpy.URDF(robot=build_robot(arm), build_scene_graph=False, load_meshes=False)
    tree = urdf.write_xml()
    etree.indent(tree, space="  ")
    text = '<?xml version="1.0"?>\n' + etree.tostring(tree, encoding="unicode")
    gravity = arm.gravity_vector
    if not np.allclose(gravity, (0.0, 0.0, -9.81)):
        hint = '<gravity xyz="{}"/>'.format(" ".join(repr(float(g)) for g in gravity))
        start = text.index("<robot")
        close = text.index(">", start) + 1
        text = text[:close] + "\n  " + hint + text[close:]
    path.write_text(text)
    return path
