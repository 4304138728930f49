"""MJCF (MuJoCo XML) and xacro inputs: read by Pinocchio, or named as what they are.

:func:`load_mjcf` builds the Pinocchio model of an MJCF file with
``pin.buildModelFromMJCF`` (bodies, joints with their axes and ranges, inertias,
``armature``, ``damping`` and ``frictionloss``) and reads the world's gravity from
``<option gravity="…">`` (MuJoCo's default ``0 0 -9.81`` when absent). A floating base
(``<freejoint/>``) is refused: an :class:`~taskspace.Arm` is fixed to the world.

:func:`looks_like_xacro` recognises a xacro file: a ``.xacro`` suffix, or ``<xacro:…>``
elements in the text (a bare ``xmlns:xacro`` declaration, common in generated URDFs, is
not enough). :func:`xacro_source` expands it with ``xacrodoc`` when that package is
installed, and otherwise refuses it with the command that expands it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import UrdfError

_XACRO = re.compile(r"<\s*xacro:\w")  # a xacro element (a bare xmlns:xacro is common in URDFs)
_HEAD = 1 << 16  # bytes of a file searched for xacro markers
_COMMENT = re.compile(r"<!--.*?(?:-->|\Z)", re.S)  # xacro tags in comments do not count


def _gravity(path: Path) -> np.ndarray | None:
    from defusedxml import ElementTree as SafeTree

    try:
        root = SafeTree.parse(path).getroot()
    except Exception as err:  # defusedxml / expat errors: not well-formed or forbidden
        raise UrdfError(f"{path}: not a readable MJCF file ({type(err).__name__}: {err})") from err
    if root.tag != "mujoco":
        raise UrdfError(f"{path}: the root element is <{root.tag}>, not <mujoco>: not an MJCF file")
    values = [opt.get("gravity") for opt in root.iter("option") if opt.get("gravity")]
    if not values:
        return None
    try:
        g = np.array([float(v) for v in values[-1].split()])
    except ValueError as err:
        raise UrdfError(f"{path}: <option gravity={values[-1]!r}> is not 3 numbers") from err
    if g.shape != (3,) or not np.isfinite(g).all():
        raise UrdfError(f"{path}: <option gravity={values[-1]!r}> is not 3 finite numbers")
    return g


def load_mjcf(path: str | Path) -> tuple[pin.Model, np.ndarray | None]:
    """The Pinocchio model of the MJCF file ``path`` and its gravity (or ``None``)."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise UrdfError(f"{str(path)!r} is not an MJCF file (no such file)")
    gravity = _gravity(path)
    try:
        model = pin.buildModelFromMJCF(str(path))
    except Exception as err:  # Pinocchio raises bare ValueError/RuntimeError
        raise UrdfError(f"{path}: Pinocchio could not parse this MJCF: {err}") from err
    floating = [
        model.names[j]
        for j in range(1, model.njoints)
        if model.joints[j].shortname() in ("JointModelFreeFlyer", "JointModelSpherical")
    ]
    if floating:
        raise UrdfError(
            f"{path}: joint {floating[0]!r} is a free or ball joint; an Arm is a fixed-base "
            f"chain of revolute/prismatic joints: remove the <freejoint/> or lock it"
        )
    if model.nv == 0:
        raise UrdfError(f"{path}: the MJCF has no movable joint")
    return model, gravity


def looks_like_xacro(path_or_text: str | Path) -> bool:
    """True for a ``.xacro`` path, or a file or text with xacro markers."""
    if isinstance(path_or_text, Path) or not str(path_or_text).lstrip().startswith("<"):
        path = Path(path_or_text)
        if path.suffix.lower() == ".xacro":
            return True
        try:
            if not path.is_file():  # never open a FIFO or a device (it could block)
                return False
            with path.open("rb") as f:
                head = f.read(_HEAD).decode("utf-8", "replace")
        except (OSError, ValueError, RuntimeError):  # too long, NUL, symlink loop
            return False
        return bool(_XACRO.search(_COMMENT.sub("", head)))
    return bool(_XACRO.search(_COMMENT.sub("", str(path_or_text)[:_HEAD])))


def xacro_source(path_or_text: str | Path) -> str:
    """The URDF text of a xacro file, expanded by ``xacrodoc`` (or a clear refusal)."""
    is_text = isinstance(path_or_text, str) and path_or_text.lstrip().startswith("<")
    try:
        from xacrodoc import XacroDoc
    except ImportError:
        where = "this text" if is_text else repr(str(path_or_text))
        raise UrdfError(
            f"{where} is a xacro file (URDF with xacro macros), not plain URDF: expand it "
            f"first, e.g. `xacro arm.urdf.xacro > arm.urdf` (ROS) or `pip install xacrodoc` "
            f"and taskspace expands it when loading"
        ) from None
    if is_text:
        raise UrdfError(
            "xacro given as text: pass the path of the .xacro file so that its includes "
            "and $(find ...) packages resolve"
        )
    try:
        doc = XacroDoc.from_file(str(path_or_text))
        return str(doc.to_urdf_string())
    except Exception as err:  # xacro errors: undefined macro, missing include, ...
        raise UrdfError(f"{path_or_text}: xacrodoc could not expand it: {err}") from err


__all__ = ["load_mjcf", "looks_like_xacro", "xacro_source"]
