"""Validation of URDF text before parsing and of the Pinocchio model after loading.

Three checks guard :meth:`taskspace.Arm.from_urdf` (see :mod:`taskspace.description.load`):

1. :func:`check_urdf_text` runs on the raw text before any parser sees it. It refuses
   (:class:`~taskspace.errors.UrdfError`) markup declarations (``<!DOCTYPE``, ``<!ENTITY``:
   nothing is ever expanded or fetched, so no "billion laughs" and no external entities),
   binary data, oversized or too deeply nested documents, malformed XML, a broken tree
   (cycles, two roots, missing or duplicate links and joints, unknown joint types) and
   numbers urdfdom cannot read. Several of those urdfdom does not report at all: an
   unparsable, NaN or padded (``" 1 "``) mass makes it *silently drop* the whole
   ``<inertial>``, leaving a massless link.
2. :func:`check_model` runs after ``pin.buildModelFromXML`` on what parses but is not
   physics: a negative mass, an inertia that is not positive semi-definite, a zero joint
   axis, lower > upper limits, no movable joint (errors); a non-normalised axis, an
   inertia that violates the triangle inequality, a joint that cannot move (warnings).
3. :func:`check_mesh_paths` warns (:class:`~taskspace.errors.UrdfWarning`) about mesh files
   that escape their package or do not exist. It only looks at paths; it opens nothing.

The document is read with :mod:`xml.etree.ElementTree` only after the declaration check,
in 64 kB chunks, with a depth and an element-count limit, so memory stays bounded. Each
check collects every problem it finds and raises one error (or issues one warning)
listing them, each naming the link or joint, what was found and what is expected.
"""

from __future__ import annotations

import functools
import os
import posixpath
import re
import sys
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import UrdfError, UrdfWarning

MAX_URDF_BYTES = 16 * 1024 * 1024
"""Largest URDF accepted [bytes] (text: characters). Real arms are < 1 MB."""
MAX_XML_DEPTH = 64
"""Deepest element nesting accepted (a URDF needs about 6 levels)."""
MAX_XML_ELEMENTS = 100_000
"""Most XML elements accepted (a Panda has about 300), bounding parser memory."""

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_MOVABLE = ("revolute", "continuous", "prismatic")
_CHUNK = 1 << 16
_MAX_LISTED = 10
_AXIS_TOL = 1e-4  # |‖axis‖ - 1| above this is reported; below it is print rounding
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_DECLARATION = re.compile(r"<!(?!--|\[CDATA\[)")
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f]")
_URI_SCHEME = re.compile(r"[A-Za-z][A-Za-z0-9+.-]*://")

# (element path, ((attribute, number count, required), ...)) read by urdfdom.
_POSE = (("xyz", 3, False), ("rpy", 3, False))
_LIMIT = (("lower", 1, False), ("upper", 1, False), ("effort", 1, True), ("velocity", 1, True))
_SAFETY = ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")
_JOINT_NUMBERS = (
    ("origin", _POSE),
    ("axis", (("xyz", 3, False),)),
    ("limit", _LIMIT),
    ("dynamics", (("damping", 1, False), ("friction", 1, False))),
    ("mimic", (("multiplier", 1, False), ("offset", 1, False))),
    ("calibration", (("rising", 1, False), ("falling", 1, False))),
    ("safety_controller", tuple((a, 1, False) for a in _SAFETY)),
)
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_GEOMETRY = (
    ("origin", _POSE),
    ("geometry/box", (("size", 3, True),)),
    ("geometry/cylinder", (("radius", 1, True), ("length", 1, True))),
    ("geometry/sphere", (("radius", 1, True),)),
    ("geometry/mesh", (("scale", 3, False),)),
    ("material/color", (("rgba", 4, True),)),
)
_LINK_NUMBERS = (
    ("inertial/origin", _POSE),
    ("inertial/mass", (("value", 1, True),)),
    ("inertial/inertia", tuple((a, 1, True) for a in _INERTIA)),
    *((f"{kind}/{path}", spec) for kind in ("visual", "collision") for path, spec in _GEOMETRY),
)


class _Urdf(NamedTuple):
    """The parts of a parsed URDF the checks look at."""

    root: ET.Element
    links: list[ET.Element]
    joints: list[ET.Element]


class _Problems:
    """Problems found by one check: raised together as one error, or warned once."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.errors: list[str] = []
        self.warnings: list[str] = []

    def finish(self) -> None:
        if self.errors:
            raise UrdfError(self._format(self.errors))
        if self.warnings:
            warnings.warn(self._format(self.warnings), UrdfWarning, stacklevel=_user_stacklevel())

    def _format(self, items: list[str]) -> str:
        if len(items) == 1:
            return f"{self.source}: {items[0]}"
        shown = "\n  - ".join(items[:_MAX_LISTED])
        more = f"\n  ... and {len(items) - _MAX_LISTED} more" if len(items) > _MAX_LISTED else ""
        return f"{self.source}: {len(items)} problems:\n  - {shown}{more}"


def _user_stacklevel() -> int:
    """Stack level of the first frame outside taskspace (where the warning points)."""
    package = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # taskspace/
    frame, level = sys._getframe(1), 1
    while frame.f_back is not None and frame.f_code.co_filename.startswith(package):
        frame, level = frame.f_back, level + 1
    return level


# ----------------------------------------------------------------------------- text
def check_urdf_text(text: str, source: str) -> None:
    """Refuse URDF text that must not reach the parser.

    Parameters
    ----------
    text :
        The URDF document.
    source :
        File path or label (e.g. ``"<URDF string>"``) used in messages.

    Raises
    ------
    UrdfError
        On an empty, binary, oversized (> :data:`MAX_URDF_BYTES`), too deep
        (> :data:`MAX_XML_DEPTH`) or malformed document; on any ``<!DOCTYPE``/``<!ENTITY``
        declaration (refused before parsing, so entities are never expanded or fetched);
        on a root other than ``<robot>``, no link, unnamed or duplicate links and joints,
        unknown joint types, joints naming missing links, cycles or several roots; and on
        numbers urdfdom cannot read (NaN, Inf, ``"abc"``, wrong count, missing mass).
    """
    urdf = _parse(text, source)
    problems = _Problems(source)
    if _check_tree(urdf, problems):
        for link in urdf.links:
            _check_numbers(link, f"link {link.get('name')!r}", _LINK_NUMBERS, problems)
            for inertial in link.findall("inertial"):
                for part in ("mass", "inertia"):
                    if inertial.find(part) is None:
                        problems.errors.append(
                            f"link {link.get('name')!r}: <inertial> has no <{part}>; urdfdom would"
                            " silently drop the inertial (a massless link); add it or remove"
                            " the <inertial>"
                        )
        for joint in urdf.joints:
            _check_numbers(joint, f"joint {joint.get('name')!r}", _JOINT_NUMBERS, problems)
            _check_limit_element(joint, problems)
    problems.finish()


@functools.lru_cache(maxsize=2)
def _parse(text: str, source: str) -> _Urdf:
    """Guard, then parse ``text`` (cached: the three checks share one parse)."""
    _guard(text, source)
    root = _xml_root(text, source)
    return _Urdf(root, root.findall("link"), root.findall("joint"))


def _guard(text: str, source: str) -> None:
    """Cheap refusals before any XML parser runs."""
    if not isinstance(text, str):
        raise UrdfError(f"{source}: URDF text must be str, got {type(text).__name__}")
    if len(text) > MAX_URDF_BYTES:
        raise UrdfError(
            f"{source}: {len(text) / 2**20:.1f} MiB of URDF text exceeds the limit of "
            f"{MAX_URDF_BYTES / 2**20:.0f} MiB (taskspace.description.checks.MAX_URDF_BYTES); "
            "is this the right file?"
        )
    if not text.strip():
        raise UrdfError(f"{source}: empty URDF; expected a <robot> element with links and joints")
    match = _CONTROL.search(text)
    if match is not None:
        raise UrdfError(
            f"{source}: binary data (control character U+{ord(match.group()):04X} at line "
            f"{_line(text, match.start())}); a URDF must be XML text"
        )
    match = _DECLARATION.search(text)
    if match is not None:
        word = re.match(r"<!\s*([A-Za-z\[]*)", text[match.start() : match.start() + 20])
        kind = word.group(1) if word else ""
        raise UrdfError(
            f"{source}: markup declaration <!{kind} at line {_line(text, match.start())} refused: "
            "taskspace never processes DOCTYPE or ENTITY declarations, so no entity is expanded "
            "and no external file or URL is read; remove the declaration (URDF does not use it)"
        )


def _line(text: str, index: int) -> int:
    return text.count("\n", 0, index) + 1


def _xml_root(text: str, source: str) -> ET.Element:
    """Parse in chunks, refusing excessive depth or size early; return the root element."""
    parser: ET.XMLPullParser = ET.XMLPullParser(events=("start", "end"))
    root: ET.Element | None = None
    depth = count = 0
    try:
        for start in range(0, len(text), _CHUNK):
            parser.feed(text[start : start + _CHUNK])
            for event, elem in parser.read_events():  # type: ignore[misc]
                if event == "end":
                    depth -= 1
                    continue
                depth, count = depth + 1, count + 1
                if root is None:
                    root = elem  # type: ignore[assignment]
                if depth > MAX_XML_DEPTH:
                    raise UrdfError(
                        f"{source}: XML nested deeper than {MAX_XML_DEPTH} levels (a URDF needs "
                        "about 6); refused"
                    )
                if count > MAX_XML_ELEMENTS:
                    raise UrdfError(
                        f"{source}: more than {MAX_XML_ELEMENTS} XML elements; refused as too "
                        "large for a robot description"
                    )
        parser.close()
    except ET.ParseError as err:
        hint = ""
        if "no element found" in str(err) or "unclosed token" in str(err):
            hint = "; the file looks truncated or is not XML"
        elif "junk after document element" in str(err):
            hint = "; a URDF has exactly one root element, <robot>"
        elif "undefined entity" in str(err):
            hint = "; URDF declares no entities: write &amp; for a literal '&'"
        elif "syntax error" in str(err) or "not well-formed" in str(err):
            hint = "; is this a URDF (XML) file?"
        raise UrdfError(f"{source}: not well-formed XML ({err}){hint}") from None
    assert root is not None  # close() raises "no element found" otherwise
    if root.tag != "robot":
        raise UrdfError(f"{source}: root element is <{root.tag}>, expected <robot>")
    return root


def _check_tree(urdf: _Urdf, problems: _Problems) -> bool:
    """Names, types and links of every joint, and a single tree; True if sound."""
    if not urdf.links:
        problems.errors.append("no <link> element; a robot needs at least one link")
        return False
    links = _unique_names(urdf.links, "link", problems)
    _unique_names(urdf.joints, "joint", problems)
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {}
    for joint in urdf.joints:
        name = joint.get("name")
        kind = joint.get("type")
        if kind not in JOINT_TYPES:
            found = "no type=" if kind is None else f"unknown type {kind!r}"
            problems.errors.append(f"joint {name!r} has {found}; expected one of {JOINT_TYPES}")
        ends = []
        for end in ("parent", "child"):
            elem = joint.find(end)
            link = elem.get("link") if elem is not None else None
            if link is None:
                problems.errors.append(f"joint {name!r} has no <{end} link=...>")
            elif link not in links:
                problems.errors.append(
                    f"joint {name!r}: {end} link {link!r} is not defined; links: {_names(links)}"
                )
            ends.append(link)
        parent, child = ends
        if parent is None or child is None:
            continue
        if parent == child:
            problems.errors.append(f"joint {name!r} connects link {child!r} to itself (a cycle)")
            continue
        if child in parent_of:
            problems.errors.append(
                f"link {child!r} is the child of two joints ({parent_of[child]!r} and {name!r}); "
                "a URDF is a tree: closed chains are not supported"
            )
        parent_of[child] = str(name)
        children.setdefault(parent, []).append(child)
    if problems.errors:
        return False
    roots = [link for link in links if link not in parent_of]
    if len(roots) > 1:
        problems.errors.append(
            f"{len(roots)} root links ({_names(roots)}); every link but one must be the child "
            "of a joint: connect the extra links or remove them"
        )
    elif not roots:
        problems.errors.append(
            "no root link: every link is the child of a joint, so the joints form a cycle"
        )
    else:
        reached, todo = {roots[0]}, [roots[0]]
        while todo:  # iterative: a long chain must not hit the recursion limit
            for child in children.get(todo.pop(), []):
                if child not in reached:
                    reached.add(child)
                    todo.append(child)
        lost = [link for link in links if link not in reached]
        if lost:
            problems.errors.append(
                f"links {_names(lost)} are not connected to the root {roots[0]!r}: "
                "their joints form a cycle"
            )
    return not problems.errors


def _unique_names(elems: list[ET.Element], what: str, problems: _Problems) -> list[str]:
    names: list[str] = []
    seen: set[str] = set()
    for index, elem in enumerate(elems):
        name = elem.get("name")
        if not name:
            problems.errors.append(f"<{what}> number {index + 1} has no name= attribute")
            continue
        if name in seen:
            count = sum(e.get("name") == name for e in elems)
            problems.errors.append(
                f"{what} name {name!r} is used {count} times; names must be unique"
            )
        seen.add(name)
        names.append(name)
    return names


def _names(names: Sequence[str], limit: int = 12) -> str:
    shown = ", ".join(repr(n) for n in names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def _check_numbers(
    owner: ET.Element,
    where: str,
    spec: tuple[tuple[str, tuple[tuple[str, int, bool], ...]], ...],
    problems: _Problems,
) -> None:
    """Every numeric attribute urdfdom reads must hold the right count of finite numbers."""
    for path, attributes in spec:
        for elem in owner.iterfind(path):
            for attr, count, required in attributes:
                raw = elem.get(attr)
                if raw is None:
                    if required:
                        problems.errors.append(f"{where}: <{path}> has no {attr}= attribute")
                    continue
                parts = raw.split() if count > 1 else [raw]
                bad = [s for s in parts if not _NUMBER.match(s)]
                tag = f"{where}: <{path} {attr}={raw!r}>"
                if len(parts) != count:
                    problems.errors.append(f"{tag} needs {count} numbers, found {len(parts)}")
                elif bad or not all(np.isfinite(float(s)) for s in parts):
                    word = bad[0] if bad else raw
                    drop = (
                        " (urdfdom would silently drop the <inertial>)"
                        if "inertial" in path
                        else ""
                    )
                    problems.errors.append(
                        f"{tag}: {word!r} is not a finite number{drop};"
                        " write plain decimal numbers without NaN, Inf or padding"
                    )


def _check_limit_element(joint: ET.Element, problems: _Problems) -> None:
    """Revolute and prismatic joints need <limit>; effort and velocity are bounds >= 0."""
    name, kind, limit = joint.get("name"), joint.get("type"), joint.find("limit")
    if limit is None:
        if kind in ("revolute", "prismatic"):
            problems.errors.append(
                f"joint {name!r} ({kind}) has no <limit lower= upper= effort= velocity=>; "
                "add one, or use type='continuous' for an unbounded revolute joint"
            )
        return
    for attr in ("effort", "velocity"):
        value = _float(limit.get(attr))
        if value < 0:  # NaN compares False: already reported as not finite
            problems.errors.append(
                f"joint {name!r}: <limit {attr}={limit.get(attr)!r}> is negative; it is a bound "
                "on |value| and must be >= 0"
            )


def _float(raw: str | None, default: float = float("nan")) -> float:
    if raw is None or not _NUMBER.match(raw.strip()):
        return default
    return float(raw)


def _vector(raw: str | None, default: tuple[float, ...]) -> np.ndarray:
    if raw is None:
        return np.array(default)
    values = [_float(s) for s in raw.split()]
    return np.array(values if len(values) == len(default) else [float("nan")] * len(default))


# ---------------------------------------------------------------------------- model
def check_model(model: pin.Model, text: str, source: str) -> None:
    """Refuse (UrdfError) or flag (UrdfWarning) a loaded model with invalid physics.

    Pinocchio loads a zero joint axis, a negative mass or lower > upper limits silently,
    and merges the inertias of links fixed to one another, so the links are checked on
    the URDF text (one link at a time) and the model on what it holds.

    Parameters
    ----------
    model :
        The model ``pin.buildModelFromXML(text)`` returned.
    text :
        The URDF it was built from (already passed by :func:`check_urdf_text`).
    source :
        File path or label used in messages.

    Raises
    ------
    UrdfError
        No movable joint; a mass m < 0 [kg]; an inertia tensor I (about the centre of mass)
        with an eigenvalue < 0 [kg·m²]; a zero axis on a movable joint; lower > upper;
        NaN or Inf anywhere in the model.

    Warns
    -----
    UrdfWarning
        An axis whose norm is not 1 (Pinocchio normalises it); principal moments violating
        the triangle inequality I₁ + I₂ ≥ I₃ (no rigid body has them); a revolute or
        prismatic joint with lower = upper (it cannot move); a floating or planar joint
        (taskspace would drive its degrees of freedom as if actuated); a mimic joint that
        names a missing joint.
    """
    urdf = _parse(text, source)
    problems = _Problems(source)
    if model.nv == 0:
        count = len(urdf.joints)
        found = (
            f"{count} joint{'s' if count > 1 else ''}, all fixed" if count else "no joint at all"
        )
        problems.errors.append(
            f"no movable joint ({found}); task-space control needs at least one revolute, "
            "continuous or prismatic joint"
        )
    for link in urdf.links:
        _check_inertial(link, problems)
    joint_names = {j.get("name") for j in urdf.joints}
    for joint in urdf.joints:
        _check_joint(joint, joint_names, problems)
    if not problems.errors:  # backstop: what reached the model must be finite and ordered
        _check_model_values(model, problems)
    problems.finish()


def _check_inertial(link: ET.Element, problems: _Problems) -> None:
    """m >= 0 and I positive semi-definite (error); I₁ + I₂ >= I₃ (warning)."""
    inertial = link.find("inertial")
    if inertial is None:
        return
    name = link.get("name")
    mass_elem, inertia = inertial.find("mass"), inertial.find("inertia")
    mass = _float(mass_elem.get("value") if mass_elem is not None else None, 0.0)
    if mass < 0:
        problems.errors.append(f"link {name!r}: mass {mass:g} kg is negative; a mass is >= 0 kg")
    if inertia is None:
        return
    xx, xy, xz, yy, yz, zz = (_float(inertia.get(a), 0.0) for a in _INERTIA)
    moments = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    if not np.isfinite(moments).all():
        return  # reported by check_urdf_text
    scale = float(np.abs(moments).max())
    shown = ", ".join(f"{m:.4g}" for m in moments)
    if moments[0] < -(1e-6 * scale + 1e-12):
        problems.errors.append(
            f"link {name!r}: inertia tensor is not positive semi-definite (principal moments "
            f"{shown} kg·m²); check the signs of ixx..izz and the size of ixy, ixz, iyz"
        )
    elif moments[0] + moments[1] < moments[2] - (1e-6 * moments.sum() + 1e-12):
        problems.warnings.append(
            f"link {name!r}: principal moments {shown} kg·m² violate the triangle inequality "
            "I1 + I2 >= I3, which every rigid body satisfies; the inertia is physically "
            "inconsistent"
        )


def _check_joint(joint: ET.Element, joint_names: set[str | None], problems: _Problems) -> None:
    """Axis of movable joints, limit order, unusual joint types, mimic targets."""
    name, kind = joint.get("name"), joint.get("type")
    if kind in ("floating", "planar"):
        problems.warnings.append(
            f"joint {name!r} is {kind} ({6 if kind == 'floating' else 3} degrees of freedom); "
            "taskspace drives every degree of freedom as if a motor acted on it"
        )
    mimic = joint.find("mimic")
    if mimic is not None and mimic.get("joint") not in joint_names:
        problems.warnings.append(
            f"joint {name!r} mimics {mimic.get('joint')!r}, which is not a joint of this robot"
        )
    if kind not in _MOVABLE:
        return
    axis_elem = joint.find("axis")
    axis = _vector(axis_elem.get("xyz") if axis_elem is not None else None, (1.0, 0.0, 0.0))
    norm = float(np.linalg.norm(axis))
    if norm < 1e-6:
        problems.errors.append(
            f"joint {name!r} ({kind}): axis {axis.tolist()} is zero; give the unit direction "
            "of the joint, e.g. xyz='0 0 1'"
        )
    elif abs(norm - 1.0) > _AXIS_TOL:
        problems.warnings.append(
            f"joint {name!r}: axis {axis.tolist()} has norm {norm:.6g}, not 1; Pinocchio "
            f"normalises it to {np.round(axis / norm, 6).tolist()}"
        )
    limit = joint.find("limit")
    if limit is None or kind == "continuous":
        return
    lower, upper = _float(limit.get("lower"), 0.0), _float(limit.get("upper"), 0.0)
    if lower > upper:
        problems.errors.append(
            f"joint {name!r}: lower limit {lower:g} > upper limit {upper:g}; swap them"
        )
    elif lower == upper:
        missing = [a for a in ("lower", "upper") if limit.get(a) is None]
        why = f" ({' and '.join(missing)}= missing: urdfdom defaults to 0)" if missing else ""
        problems.warnings.append(
            f"joint {name!r} ({kind}) has lower = upper = {lower:g}{why}, so its position limits "
            "leave it no range; give its range, or use type='continuous' or 'fixed'"
        )


def _check_model_values(model: pin.Model, problems: _Problems) -> None:
    """NaN/Inf in placements and inertias, lower > upper, negative effort or velocity."""
    names = list(model.names)
    for j in range(1, model.njoints):
        placement, inertia = model.jointPlacements[j], model.inertias[j]
        if not (
            np.isfinite(placement.homogeneous).all()
            and np.isfinite(inertia.toDynamicParameters()).all()
        ):
            problems.errors.append(f"joint {names[j]!r}: NaN or Inf in its placement or inertia")
        elif inertia.mass < 0:
            problems.errors.append(f"joint {names[j]!r}: total body mass {inertia.mass:g} kg < 0")
        q = slice(model.idx_qs[j], model.idx_qs[j] + model.nqs[j])
        v = slice(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])
        lower, upper = model.lowerPositionLimit[q], model.upperPositionLimit[q]
        if np.isnan(lower).any() or np.isnan(upper).any() or (lower > upper).any():
            problems.errors.append(f"joint {names[j]!r}: position limits {lower} > {upper} or NaN")
        for label, values in (
            ("effort", model.effortLimit[v]),
            ("velocity", model.velocityLimit[v]),
        ):
            if np.isnan(values).any() or (values < 0).any():
                problems.errors.append(f"joint {names[j]!r}: {label} limit {values} is NaN or < 0")
    for frame in model.frames:
        if not np.isfinite(frame.placement.homogeneous).all():
            problems.errors.append(f"frame {frame.name!r}: NaN or Inf in its placement")


# ---------------------------------------------------------------------------- meshes
def check_mesh_paths(text: str, package_dirs: Sequence[str], source: str) -> None:
    """Warn (UrdfWarning) about mesh paths that escape their package or do not exist.

    Only the paths are examined (nothing is opened, nothing is fetched); the kinematics
    and dynamics do not need the meshes, so a bad path is a warning, not an error.

    Parameters
    ----------
    text :
        The URDF document.
    package_dirs :
        Folders searched for ``package://<pkg>/<path>`` as ``<dir>/<pkg>/<path>`` (or
        ``<dir>/<path>`` when ``<dir>`` is the package folder itself), followed by the
        entries of ``ROS_PACKAGE_PATH``, as Pinocchio does.
    source :
        Path of the URDF file, or a label for text. Relative mesh paths are resolved
        against the file's folder and must stay inside its package (the nearest folder
        above it holding a ``package.xml``, else the folder above the file's); for text
        that is not a file they cannot be resolved and are not checked.
    """
    urdf = _parse(text, source)
    base = Path(source).resolve().parent if os.path.isfile(source) else None
    ros = [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    dirs = [str(d) for d in package_dirs] + ros
    problems, seen = _Problems(source), set()
    for link in urdf.links:
        for mesh in [
            *link.iterfind("visual/geometry/mesh"),
            *link.iterfind("collision/geometry/mesh"),
        ]:
            filename = mesh.get("filename", "")
            if filename in seen:
                continue
            seen.add(filename)
            issue = _mesh_issue(filename, dirs, base)
            if issue:
                problems.warnings.append(f"link {link.get('name')!r}: mesh {filename!r} {issue}")
    problems.finish()


def _mesh_issue(filename: str, dirs: list[str], base: Path | None) -> str | None:
    """Why a mesh path is suspicious, or None."""
    if not filename:
        return "has an empty filename"
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        package = rest.split("/", 1)[0]  # "" for package:///path (relative to the dirs)
        inner = posixpath.normpath(rest.lstrip("/")) if rest.strip("/") else ""
        crossed = bool(package) and inner.split("/", 1)[0] != package
        if not inner or inner.startswith("..") or crossed or inner == package:
            return (
                f"escapes its package {package!r}: a package:// path must name a file inside "
                "the package folder (no '..')"
            )
        if not dirs:
            return f"cannot be resolved: pass package_dirs=[folder containing {package!r}]"
        in_package = inner.split("/", 1)[-1]
        for d in map(Path, dirs):
            if (d / inner).is_file() or (d.name == package and (d / in_package).is_file()):
                return None
        return f"does not exist: no {inner} under the package dirs {_names(dirs, 4)}"
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    elif _URI_SCHEME.match(filename):
        return (
            "uses a URI scheme taskspace does not resolve (only package://, file:// and file "
            "paths); it is never fetched"
        )
    path = Path(filename)
    if not path.is_absolute():
        if base is None:
            return None
        root = _package_root(base)
        path = Path(os.path.normpath(base / path))
        if not path.is_relative_to(root):
            return f"escapes its package {str(root)!r}; keep meshes inside the package"
    return None if path.is_file() else f"does not exist ({str(path)!r})"


def _package_root(folder: Path) -> Path:
    """Nearest folder at or above ``folder`` holding package.xml, else its parent."""
    for candidate in [folder, *list(folder.parents)[:4]]:
        if (candidate / "package.xml").is_file():
            return candidate
    return folder.parent
