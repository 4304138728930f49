"""Validation of URDF text before parsing and of the Pinocchio model after loading.

Three public checks guard :meth:`taskspace.Arm.from_urdf` (see
:mod:`taskspace.description.load`); each lives in the module named after what it checks:

1. :func:`check_urdf_text` (:mod:`.tree`) runs before Pinocchio sees the text. The raw
   text is guarded and parsed once by :mod:`.text` (no markup declarations, no binary
   data, bounded size and depth), then the tree is checked (:mod:`.tree`: cycles, two
   roots, missing or duplicate links and joints, unknown joint types) and every number
   urdfdom reads is checked against a strict grammar (:mod:`.values`). Several of those
   urdfdom does not report at all: an unparsable, NaN or padded (``" 1 "``) mass makes it
   *silently drop* the whole ``<inertial>``, leaving a massless link.
2. :func:`check_model` (:mod:`.model`) runs after ``pin.buildModelFromXML`` on what parses
   but is not physics (negative mass, inertia not positive semi-definite, zero axis,
   lower > upper limits, no movable joint; oddities are warnings).
3. :func:`check_mesh_paths` (:mod:`.mesh`) warns about mesh files that escape their package
   or do not exist. It only looks at paths; it opens nothing.

Each check collects every problem it finds and raises one
:class:`~taskspace.errors.UrdfError` (or issues one :class:`~taskspace.errors.UrdfWarning`)
listing them, each naming the link or joint, what was found and what is expected.
"""

from __future__ import annotations

from .gravity import MAX_GRAVITY, gravity_hint
from .mesh import check_mesh_paths
from .model import MAX_INERTIA, MAX_MASS, MIN_MASS, check_model, check_moving_mass
from .text import MAX_URDF_BYTES, MAX_XML_DEPTH, MAX_XML_ELEMENTS
from .tree import JOINT_TYPES, MAX_DOF, check_urdf_text

__all__ = [
    "JOINT_TYPES",
    "MAX_DOF",
    "MAX_GRAVITY",
    "MAX_INERTIA",
    "MAX_MASS",
    "MAX_URDF_BYTES",
    "MAX_XML_DEPTH",
    "MAX_XML_ELEMENTS",
    "MIN_MASS",
    "check_mesh_paths",
    "check_model",
    "check_moving_mass",
    "check_urdf_text",
    "gravity_hint",
]
