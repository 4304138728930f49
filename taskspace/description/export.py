"""Write an :class:`~taskspace.Arm` back to URDF: into its source text, or generated.

:func:`write_into_source` edits the arm's source URDF: for every joint of the model
whose placement changed since loading, M_j (source) → M'_j, the correction
C_j = M_j⁻¹ M'_j is expressed in the joint's own frame, so the URDF origin becomes
O'_j = O_j C_j whatever fixed or locked joints precede it (they are part of M_j,
to the left of O_j). The end-effector frame's change goes into the fixed joint
whose child it is. Everything else — meshes, materials, names, limits, dynamics,
comments, tags taskspace does not know — is left byte for byte.

:func:`write_urdf` generates the URDF from the Pinocchio model itself (joint
placements, axes, limits, inertias, frames) through yourdfpy, for arms without a
source (a D-H table, a hand-built model).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import yourdfpy
from lxml import etree

from .._files import write_text
from ..errors import UrdfError, UrdfWarning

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
    write_text(path, text)
    return path


def write_into_source(arm: Arm, path: Path) -> Path:
    """Write ``arm``'s source URDF with the placement changes since loading (module docstring)."""
    if not path.parent.is_dir():
        raise UrdfError(f"cannot write {path}: folder {path.parent} does not exist")
    src = arm.source_model
    assert src is not None and arm.source_urdf is not None
    model = arm.model
    if model.njoints != src.njoints or list(model.names) != list(src.names):
        raise UrdfError(
            f"to_urdf: the joints of {arm.name!r} no longer match its source URDF; pass "
            "keep_source=False to generate the file from the model"
        )
    root = etree.fromstring(arm.source_urdf.encode(), etree.XMLParser(remove_comments=False))
    joints = {j.get("name"): j for j in root.findall("joint")}
    for j in range(1, model.njoints):
        C = src.jointPlacements[j].inverse() * model.jointPlacements[j]
        if not np.array_equal(C.homogeneous, np.eye(4)):
            if model.names[j] not in joints:
                raise UrdfError(
                    f"to_urdf: joint {model.names[j]!r} of the model is not a joint of the "
                    "source URDF; pass keep_source=False"
                )
            _compose_origin(joints[model.names[j]], C)
    _write_ee(arm, root, joints)
    _write_gravity(root, arm.gravity_vector)
    _warn_unwritten(arm)
    text = etree.tostring(root, encoding="unicode")
    write_text(path, '<?xml version="1.0"?>\n' + text + "\n")
    return path


def _write_gravity(root: etree._Element, gravity: np.ndarray) -> None:
    """Keep the ``<gravity xyz>`` hint in step with the model's gravity [m/s²]."""
    hint = root.find("gravity")
    if hint is not None:
        try:
            current = np.array([float(v) for v in hint.get("xyz", "").split()])
        except ValueError:
            current = np.empty(0)
        if current.shape == (3,) and np.array_equal(current, gravity):
            return
    elif np.array_equal(gravity, (0.0, 0.0, -9.81)):
        return
    if hint is None:
        hint = etree.Element("gravity")
        root.insert(0, hint)
    hint.set("xyz", " ".join(format(float(g), ".17g") for g in gravity))


def _origin(element: etree._Element) -> pin.SE3:
    """The SE(3) of an element's ``<origin xyz rpy>`` (identity when absent)."""
    o = element.find("origin")
    xyz = [0.0, 0.0, 0.0] if o is None else [float(v) for v in o.get("xyz", "0 0 0").split()]
    rpy = [0.0, 0.0, 0.0] if o is None else [float(v) for v in o.get("rpy", "0 0 0").split()]
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))


def _set_origin(element: etree._Element, M: pin.SE3) -> None:
    o = element.find("origin")
    if o is None:
        o = etree.Element("origin")
        element.insert(0, o)
    rpy = pin.rpy.matrixToRpy(M.rotation)
    o.set("xyz", " ".join(format(float(v), ".17g") for v in M.translation))
    o.set("rpy", " ".join(format(float(v), ".17g") for v in rpy))


def _compose_origin(joint: etree._Element, C: pin.SE3) -> None:
    _set_origin(joint, _origin(joint) * C)


def _write_ee(arm: Arm, root: etree._Element, joints: dict[str, etree._Element]) -> None:
    """Put the end-effector frame's change into its fixed joint, or add a frame the source lacks."""
    src = arm.source_model
    assert src is not None
    frame = arm.model.frames[arm.ee_id]
    if not src.existFrame(frame.name):  # e.g. Arm.with_tool: a new link on a fixed joint
        parent = arm.model.frames[frame.parentFrame]
        if root.find(f"link[@name='{parent.name}']") is None:
            raise UrdfError(
                f"to_urdf: frame {frame.name!r} hangs from {parent.name!r}, which is not a link "
                "of the source URDF; pass keep_source=False"
            )
        joint = etree.SubElement(root, "joint", name=f"{frame.name}_joint", type="fixed")
        etree.SubElement(joint, "parent", link=parent.name)
        etree.SubElement(joint, "child", link=frame.name)
        _set_origin(joint, parent.placement.inverse() * frame.placement)
        etree.SubElement(root, "link", name=frame.name)
        return
    old = src.frames[src.getFrameId(frame.name)]
    C = old.placement.inverse() * frame.placement
    if np.array_equal(C.homogeneous, np.eye(4)):
        return
    owner = _fixed_joint_of(frame.name, root, joints, old.type)
    if owner is None:
        raise UrdfError(
            f"to_urdf: the end effector {frame.name!r} is not the child of a fixed joint, so its "
            "fitted offset cannot be written into the source URDF; identify with an ee frame "
            "fixed to the last link (Arm.with_tool), or pass keep_source=False"
        )
    _compose_origin(owner, C)
    child = owner.find("child")
    assert child is not None
    _hold_in_place(root, str(child.get("link")), C.inverse())


def _hold_in_place(root: etree._Element, link: str, C_inv: pin.SE3) -> None:
    """Keep a link's inertia, visuals, collisions and child joints where they were.

    Its frame moved by C (the end effector's correction); whatever is expressed in
    it gets the origin C⁻¹ · origin, so only the frame moves, not the body: the
    Pinocchio model, whose frame change moves no inertia, is what gets written.
    """
    element = root.find(f"link[@name='{link}']")
    if element is not None:
        for part in ("inertial", "visual", "collision"):
            for item in element.findall(part):
                _set_origin(item, C_inv * _origin(item))
    for joint in root.findall("joint"):
        parent = joint.find("parent")
        if parent is not None and parent.get("link") == link:
            _set_origin(joint, C_inv * _origin(joint))


def _fixed_joint_of(
    name: str, root: etree._Element, joints: dict[str, etree._Element], kind: pin.FrameType
) -> etree._Element | None:
    if kind == pin.FIXED_JOINT and name in joints:
        return joints[name]
    for joint in root.findall("joint"):
        child = joint.find("child")
        if child is not None and child.get("link") == name and joint.get("type") == "fixed":
            return joint
    return None


def _warn_unwritten(arm: Arm) -> None:
    """Warn when the model differs from its source in more than the placements."""
    src, model = arm.source_model, arm.model
    assert src is not None
    changed = [
        label
        for label, a, b in (
            ("position limits", model.lowerPositionLimit, src.lowerPositionLimit),
            ("position limits", model.upperPositionLimit, src.upperPositionLimit),
            ("velocity limits", model.velocityLimit, src.velocityLimit),
            ("effort limits", model.effortLimit, src.effortLimit),
            ("damping", model.damping, src.damping),
            ("friction", model.friction, src.friction),
        )
        if not np.array_equal(a, b)
    ]
    changed += [
        "inertias"
        for j in range(model.njoints)
        if not np.array_equal(
            model.inertias[j].toDynamicParameters(), src.inertias[j].toDynamicParameters()
        )
    ][:1]
    if changed:
        warnings.warn(
            f"to_urdf: {', '.join(dict.fromkeys(changed))} of {arm.name!r} differ from its "
            "source URDF but only joint placements are written into it; pass "
            "keep_source=False to write the whole model (without meshes)",
            UrdfWarning,
            stacklevel=3,
        )
