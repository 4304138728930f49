"""What the meshcat viewer draws for an arm: its visual geometry, or simple shapes.

Simple shapes (for arms without visual geometry): a sphere at every joint origin
and a cylinder along every link, i.e. along the constant translation
``model.jointPlacements[j]`` from the parent joint's origin to joint j's, plus
one from the last joint to the end-effector frame. Each cylinder is attached to
its parent joint frame, so its world pose is ``oMi[parent] · T_local``.
"""

from __future__ import annotations

import warnings
from pathlib import PurePath
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import ViewerWarning

if TYPE_CHECKING:
    import meshcat

    from ..arm import Arm

LINK_COLOR = 0xF59E0B
"""Colour of the simple-shape links (amber)."""
JOINT_COLOR = 0x374151
"""Colour of the simple-shape joints (dark grey)."""


def _has_mesh_file(geom: pin.GeometryModel) -> bool:
    """True if some geometry is a mesh file (primitives have meshPath "BOX", "CYLINDER", ...)."""
    return any(PurePath(obj.meshPath).suffix for obj in geom.geometryObjects)


def load_visual_model(arm: Arm, primitives: bool = False) -> pin.GeometryModel | None:
    """The arm's visual geometry: ``arm.visual_model``, else built from ``arm.source_urdf``.

    Returns None (simple shapes will be drawn) when the arm has no visual
    elements or, unless ``primitives``, only URDF primitives (boxes, cylinders,
    spheres: the two-link arm's thin rods read worse than the simple shapes).
    Warns (:class:`~taskspace.ViewerWarning`) and returns None when the meshes
    cannot be loaded (e.g. a ``package://`` path that no entry of
    ``arm.package_dirs`` resolves).
    """
    geom = getattr(arm, "visual_model", None)
    text = getattr(arm, "source_urdf", None)
    if geom is None and text:
        dirs = [str(d) for d in (getattr(arm, "package_dirs", None) or ())]
        try:
            geom = pin.buildGeomFromUrdfString(arm.model, text, pin.GeometryType.VISUAL, None, dirs)
        except Exception as err:
            warnings.warn(
                f"arm {getattr(arm, 'name', '?')!r}: visual meshes not loaded ({err}); drawing "
                "simple shapes instead. Pass package_dirs= to resolve package:// paths.",
                ViewerWarning,
                stacklevel=3,
            )
            return None
    if geom is None or geom.ngeoms == 0 or not (primitives or _has_mesh_file(geom)):
        return None
    return geom


class _Segment(NamedTuple):
    parent: int  # joint whose frame carries the cylinder (0: the fixed world)
    local: np.ndarray  # 4x4 pose of the cylinder (meshcat: axis y, centred) in that frame
    length: float


def _segment(parent: int, end: np.ndarray) -> _Segment | None:
    """Cylinder from the parent joint's origin to ``end`` (in the parent frame), or None."""
    length = float(np.linalg.norm(end))
    if length < 1e-9:
        return None
    T = np.eye(4)
    T[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), end / length).matrix()
    T[:3, 3] = end / 2.0
    return _Segment(parent, T, length)


class ArmShapes:
    """Spheres at the joints and cylinders along the links of ``model``.

    Parameters
    ----------
    model :
        The Pinocchio model.
    ee_id :
        Frame id of the end effector (the last cylinder ends there).
    """

    def __init__(self, model: pin.Model, ee_id: int) -> None:
        self.model = model
        segments = [
            _segment(model.parents[j], np.array(model.jointPlacements[j].translation))
            for j in range(1, model.njoints)
        ]
        frame = model.frames[ee_id]
        segments.append(_segment(frame.parentJoint, np.array(frame.placement.translation)))
        self.segments = [s for s in segments if s is not None]
        self.reach = max(0.1, sum(s.length for s in self.segments))
        """Sum of the link lengths [m] (at least 0.1 m): the scale of the drawing."""
        self.radius = 0.02 * self.reach

    def load(self, node: meshcat.Visualizer) -> None:
        """Create the meshcat objects under ``node`` (a ``meshcat.Visualizer``)."""
        import meshcat.geometry as mg

        link = mg.MeshLambertMaterial(color=LINK_COLOR)
        joint = mg.MeshLambertMaterial(color=JOINT_COLOR)
        for k, seg in enumerate(self.segments):
            node[f"link{k}"].set_object(mg.Mesh(mg.Cylinder(seg.length, self.radius), link))
        for j in range(1, self.model.njoints):
            node[f"joint{j}"].set_object(mg.Mesh(mg.Sphere(1.6 * self.radius), joint))
        self._node = node

    def display(self, data: pin.Data) -> None:
        """Move the shapes to the placements in ``data.oMi`` (after forward kinematics)."""
        for k, seg in enumerate(self.segments):
            self._node[f"link{k}"].set_transform(data.oMi[seg.parent].homogeneous @ seg.local)
        for j in range(1, self.model.njoints):
            self._node[f"joint{j}"].set_transform(data.oMi[j].homogeneous)


def camera_position(model: pin.Model, ee_id: int, data: pin.Data) -> np.ndarray:
    """A camera position [m] that frames the arm (the camera looks at the world origin).

    A planar arm (all joint axes parallel at the neutral configuration) is seen
    along its joint axis, tilted by about 15°, so its plane of motion faces the
    camera; any other arm from the (1, 1, 0.7) direction. The distance is 1.6 ×
    the sum of link lengths.
    """
    pin.computeJointJacobians(model, data, pin.neutral(model))
    J = data.J.reshape(6, model.nv)  # Pinocchio gives a one-joint J as (6,)
    axes = [a / np.linalg.norm(a) for a in J[3:].T if np.linalg.norm(a) > 1e-9]
    if axes and all(abs(float(a @ axes[0])) > 1.0 - 1e-6 for a in axes):
        axis = axes[0] if axes[0][2] >= 0 else -axes[0]
        tilt = np.array([0.0, -1.0, 0.0]) if abs(axis[2]) > 0.9 else np.array([0.0, 0.0, 1.0])
        direction = axis + 0.27 * tilt
    else:
        direction = np.array([1.0, 1.0, 0.7])
    reach = ArmShapes(model, ee_id).reach
    return np.asarray(1.6 * reach * direction / np.linalg.norm(direction))
