"""From a URDF file or string to a validated, reduced Pinocchio model.

The pipeline is: read (with a size limit) → :func:`~taskspace.description.checks.check_urdf_text`
(no DOCTYPE, no entities: nothing is expanded or fetched) → Pinocchio's parser →
:func:`~taskspace.description.checks.check_model` (Pinocchio loads a zero joint axis, a
negative mass or a NaN inertia silently) → end-effector frame resolution →
locking of the joints that do not move the end effector (fingers, other branches).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import FrameNotFoundError, UrdfError
from . import checks as urdf_checks

MAX_URDF_BYTES = getattr(urdf_checks, "MAX_URDF_BYTES", 50 * 1024 * 1024)
_GRAVITY_HINT = re.compile(r"<gravity\s+xyz\s*=\s*\"([^\"]*)\"\s*/>")


class LoadedUrdf(NamedTuple):
    """What :func:`load_urdf` returns."""

    model: pin.Model
    text: str
    source: str
    gravity: np.ndarray | None


def read_urdf_text(path_or_text: str | Path) -> tuple[str, str]:
    """Return (text, source name) from a path or from URDF text itself."""
    if isinstance(path_or_text, str) and path_or_text.lstrip().startswith("<"):
        return path_or_text, "<URDF string>"
    if not isinstance(path_or_text, (str, Path)):
        raise UrdfError(
            f"expected a URDF file path or URDF text, got {type(path_or_text).__name__}"
        )
    path = Path(path_or_text)
    if path.is_dir():
        raise UrdfError(f"URDF path {str(path)!r} is a directory; pass the .urdf file inside it")
    if not path.is_file():
        raise UrdfError(
            f"URDF file {str(path)!r} does not exist (text not starting with '<' is read as a "
            "file path); check the path, or pass the URDF XML itself"
        )
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise UrdfError(
            f"{path}: {size / 1e6:.1f} MB is larger than the {MAX_URDF_BYTES / 1e6:.0f} MB "
            "limit for a URDF; is this the right file?"
        )
    raw = path.read_bytes()
    if b"\x00" in raw[:8192]:
        raise UrdfError(f"{path}: binary data, not a URDF (XML text) file")
    try:
        return raw.decode("utf-8"), str(path)
    except UnicodeDecodeError as err:
        raise UrdfError(f"{path}: not UTF-8 text ({err}); a URDF must be an XML text file") from err


def gravity_hint(text: str, source: str) -> np.ndarray | None:
    """The ``<gravity xyz="..."/>`` hint of taskspace URDFs (e.g. the two-link arm), or None."""
    match = _GRAVITY_HINT.search(text)
    if match is None:
        return None
    try:
        g = np.array([float(v) for v in match.group(1).split()])
    except ValueError as err:
        raise UrdfError(f"{source}: <gravity xyz={match.group(1)!r}> is not 3 numbers") from err
    if g.shape != (3,) or not np.isfinite(g).all():
        raise UrdfError(f"{source}: <gravity xyz={match.group(1)!r}> must be 3 finite numbers")
    return g


def load_urdf(path_or_text: str | Path, package_dirs: Sequence[str] = ()) -> LoadedUrdf:
    """Read, check and parse a URDF into a full (unreduced) Pinocchio model."""
    text, source = read_urdf_text(path_or_text)
    if not text.strip():
        raise UrdfError(f"{source}: empty file; a URDF needs a <robot> element")
    urdf_checks.check_urdf_text(text, source)
    try:
        model = pin.buildModelFromXML(text)
    except Exception as err:  # Pinocchio/urdfdom raise bare ValueError/RuntimeError
        raise UrdfError(f"{source}: Pinocchio could not parse this URDF: {err}") from err
    urdf_checks.check_model(model, text, source)
    urdf_checks.check_mesh_paths(text, package_dirs, source)
    return LoadedUrdf(model, text, source, gravity_hint(text, source))


def resolve_frame(model: pin.Model, name: str | None) -> int:
    """Frame id of ``name``; a link (BODY frame) wins over a joint of the same name.

    ``None`` picks the last link of the model (the deepest body frame).
    """
    bodies = [i for i, f in enumerate(model.frames) if f.type == pin.BODY]
    if name is None:
        if len(bodies) < 2:
            raise FrameNotFoundError("the model has no link to use as end effector; pass ee=")
        return bodies[-1]
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if not matches:
        links = [model.frames[i].name for i in bodies]
        others = sorted({f.name for f in model.frames} - set(links))
        raise FrameNotFoundError(
            f"no frame named {name!r}; links: {', '.join(links)}"
            + (f"; other frames: {', '.join(others)}" if others else "")
        )
    body_matches = [i for i in matches if model.frames[i].type == pin.BODY]
    return body_matches[0] if body_matches else matches[-1]


def support_joints(model: pin.Model, frame_id: int) -> list[int]:
    """Joint ids (excluding the universe) on the path from the base to a frame."""
    joint = model.frames[frame_id].parentJoint
    chain = []
    while joint > 0:
        chain.append(joint)
        joint = model.parents[joint]
    return chain[::-1]


def reduce_model(
    model: pin.Model,
    ee_id: int,
    lock_joints: Iterable[str] | Mapping[str, float] | None,
) -> pin.Model:
    """Lock the joints that do not move the end effector, and those the user names.

    Locked joints are held at the value given in ``lock_joints`` (a mapping) or at
    their neutral value.
    """
    keep = set(support_joints(model, ee_id))
    q_ref = pin.neutral(model)
    to_lock = {j for j in range(1, model.njoints) if j not in keep}
    named: Mapping[str, float | None] = (
        lock_joints if isinstance(lock_joints, Mapping) else dict.fromkeys(lock_joints or [])
    )
    for name, value in named.items():
        if not model.existJointName(name):
            joints = ", ".join(list(model.names)[1:])
            raise FrameNotFoundError(f"cannot lock joint {name!r}: no such joint; joints: {joints}")
        jid = model.getJointId(name)
        to_lock.add(jid)
        if value is not None:
            if model.joints[jid].nq != 1:
                raise UrdfError(
                    f"joint {name!r} has nq = {model.joints[jid].nq}; lock it at neutral"
                )
            q_ref[model.joints[jid].idx_q] = float(value)
    if not to_lock:
        return model
    if len(to_lock) == model.njoints - 1:
        raise UrdfError("every joint would be locked: the end effector is not moved by any joint")
    try:
        return pin.buildReducedModel(model, sorted(to_lock), q_ref)
    except Exception as err:  # e.g. a link and a joint of the same name confuse the reduction
        locked = ", ".join(model.names[j] for j in sorted(to_lock))
        raise UrdfError(
            f"could not lock the joints that do not move the end effector ({locked}): {err}; "
            "rename the clashing link or joint in the URDF"
        ) from err
