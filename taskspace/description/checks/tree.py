"""Checks on the parsed URDF tree, before Pinocchio sees it.

:func:`check_urdf_text` refuses (:class:`~taskspace.errors.UrdfError`) what the text
module refuses (see :mod:`.text`), a broken tree (cycles, two roots, missing or duplicate
links and joints, unknown joint types) and numbers urdfdom cannot read (:mod:`.values`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from ._problems import Problems, names
from .mimic import check_mimics
from .text import Urdf, parse
from .values import JOINT_NUMBERS, LINK_NUMBERS, check_numbers, to_float

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
# Elements urdfdom reads once per owner: a second one is silently ignored (the first wins).
_SINGLE_IN_JOINT = (
    "origin", "axis", "limit", "parent", "child", "dynamics", "mimic", "calibration",
    "safety_controller",
)  # fmt: skip
_SINGLE_IN_LINK = ("inertial",)
_DOF = {"revolute": 1, "continuous": 1, "prismatic": 1, "planar": 3, "floating": 6}
MAX_DOF = 100
"""Most degrees of freedom accepted (overridable). Pinocchio's data for one model grows
as nv³: about 70 MB at nv = 100, 0.5 GB at 200 and 4 GB at 400; a real arm has 6 or 7."""
_SINGLE_IN_INERTIAL = ("origin", "mass", "inertia")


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
        On an empty, binary, oversized (> :data:`~.text.MAX_URDF_BYTES`), too deep
        (> :data:`~.text.MAX_XML_DEPTH`) or malformed document; on any
        ``<!DOCTYPE``/``<!ENTITY`` declaration (refused before parsing, so entities are never
        expanded or fetched); on a root other than ``<robot>``, no link, unnamed or
        duplicate links and joints, unknown joint types, joints naming missing links,
        cycles or several roots; and on numbers urdfdom cannot read (NaN, Inf, ``"abc"``,
        wrong count, missing mass).
    """
    urdf = parse(text, source)
    problems = Problems(source)
    if _check_tree(urdf, problems):
        _check_dof(urdf, problems)
        _check_duplicates(urdf, problems)
        check_mimics(urdf.joints, problems)
        for link in urdf.links:
            check_numbers(link, f"link {link.get('name')!r}", LINK_NUMBERS, problems)
            _check_inertial_parts(link, problems)
        for joint in urdf.joints:
            check_numbers(joint, f"joint {joint.get('name')!r}", JOINT_NUMBERS, problems)
            _check_limit_element(joint, problems)
    problems.finish()


def _check_tree(urdf: Urdf, problems: Problems) -> bool:
    """Names, types and links of every joint, and a single tree; True if sound."""
    if not urdf.links:
        problems.errors.append("no <link> element; a robot needs at least one link")
        return False
    links = _unique_names(urdf.links, "link", problems)
    _unique_names(urdf.joints, "joint", problems)
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {}
    known = set(links)
    for joint in urdf.joints:
        ends = _joint_ends(joint, links, known, problems)
        if ends is None:
            continue
        parent, child = ends
        if child in parent_of:
            problems.errors.append(
                f"link {child!r} is the child of two joints ({parent_of[child]!r} and "
                f"{joint.get('name')!r}); a URDF is a tree: closed chains are not supported"
            )
        parent_of[child] = str(joint.get("name"))
        children.setdefault(parent, []).append(child)
    if not problems.errors:
        _check_single_root(links, parent_of, children, problems)
    return not problems.errors


def _joint_ends(
    joint: ET.Element, links: list[str], known: set[str], problems: Problems
) -> tuple[str, str] | None:
    """(parent, child) link names of a joint with a known type, or None (reported)."""
    name, kind = joint.get("name"), joint.get("type")
    if kind not in JOINT_TYPES:
        found = "no type=" if kind is None else f"unknown type {kind!r}"
        problems.errors.append(f"joint {name!r} has {found}; expected one of {JOINT_TYPES}")
    ends = []
    for end in ("parent", "child"):
        elem = joint.find(end)
        link = elem.get("link") if elem is not None else None
        if link is None:
            problems.errors.append(f"joint {name!r} has no <{end} link=...>")
        elif link not in known:
            problems.errors.append(
                f"joint {name!r}: {end} link {link!r} is not defined; links: {names(links)}"
            )
        ends.append(link)
    parent, child = ends
    if parent is None or child is None:
        return None
    if parent == child:
        problems.errors.append(f"joint {name!r} connects link {child!r} to itself (a cycle)")
        return None
    return parent, child


def _check_single_root(
    links: list[str],
    parent_of: dict[str, str],
    children: dict[str, list[str]],
    problems: Problems,
) -> None:
    """Exactly one root, from which every link is reached."""
    roots = [link for link in links if link not in parent_of]
    if len(roots) > 1:
        problems.errors.append(
            f"{len(roots)} root links ({names(roots)}); every link but one must be the child "
            "of a joint: connect the extra links or remove them"
        )
        return
    if not roots:
        problems.errors.append(
            "no root link: every link is the child of a joint, so the joints form a cycle"
        )
        return
    reached, todo = {roots[0]}, [roots[0]]
    while todo:  # iterative: a long chain must not hit the recursion limit
        for child in children.get(todo.pop(), []):
            if child not in reached:
                reached.add(child)
                todo.append(child)
    lost = [link for link in links if link not in reached]
    if lost:
        problems.errors.append(
            f"links {names(lost)} are not connected to the root {roots[0]!r}: "
            "their joints form a cycle"
        )


def _unique_names(elems: list[ET.Element], what: str, problems: Problems) -> list[str]:
    found: list[str] = []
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
        found.append(name)
    return found


def _check_inertial_parts(link: ET.Element, problems: Problems) -> None:
    """An <inertial> without <mass> or <inertia> is silently dropped by urdfdom."""
    for inertial in link.findall("inertial"):
        for part in ("mass", "inertia"):
            if inertial.find(part) is None:
                problems.errors.append(
                    f"link {link.get('name')!r}: <inertial> has no <{part}>; urdfdom would"
                    " silently drop the inertial (a massless link); add it or remove"
                    " the <inertial>"
                )


def _check_limit_element(joint: ET.Element, problems: Problems) -> None:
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
        value = to_float(limit.get(attr))
        if value < 0:  # NaN compares False: already reported as not finite
            problems.errors.append(
                f"joint {name!r}: <limit {attr}={limit.get(attr)!r}> is negative; it is a bound "
                "on |value| and must be >= 0"
            )


def _check_dof(urdf: Urdf, problems: Problems) -> None:
    """Bounded memory: at most MAX_DOF degrees of freedom (read at call time)."""
    limit = MAX_DOF
    nv = sum(_DOF.get(str(j.get("type")), 0) for j in urdf.joints)
    if nv > limit:
        problems.errors.append(
            f"{nv} degrees of freedom exceed the limit of {limit} "
            "(taskspace.description.checks.tree.MAX_DOF): Pinocchio's data would take about "
            f"{0.07 * (nv / 100) ** 3:.3g} GB per copy (it grows as nv³); raise the limit if "
            "you mean it"
        )


def _check_duplicates(urdf: Urdf, problems: Problems) -> None:
    """At most one <origin>, <axis>, <limit>... per joint, one <inertial> (and one <mass>,
    <inertia>, <origin> in it) per link: urdfdom silently keeps the first."""
    owners: list[tuple[str, ET.Element, tuple[str, ...]]] = [
        (f"joint {j.get('name')!r}", j, _SINGLE_IN_JOINT) for j in urdf.joints
    ]
    for link in urdf.links:
        where = f"link {link.get('name')!r}"
        owners.append((where, link, _SINGLE_IN_LINK))
        owners += [
            (f"{where} <inertial>", i, _SINGLE_IN_INERTIAL) for i in link.findall("inertial")
        ]
    for where, owner, tags in owners:
        for tag in tags:
            count = len(owner.findall(tag))
            if count > 1:
                problems.errors.append(
                    f"{where} has {count} <{tag}> elements; urdfdom would silently use the "
                    "first and ignore the others: keep one"
                )
